#pragma once
// Per-step wall-clock trace for performance work: with FFSR_TRACE=DIR set, each process keeps
// (steady-clock ns, step, mark) in memory and writes DIR/<who>.csv when it ends. The steady
// clock is shared by the processes of one host, so the files of one run line up.
#include <sched.h>

#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

namespace ffsr {

class StepTrace {
 public:
  explicit StepTrace(std::string who) : who_(std::move(who)) {
    if (const char* dir = std::getenv("FFSR_TRACE")) dir_ = dir;
    if (on()) marks_.reserve(1 << 16);
  }
  ~StepTrace() {
    if (!on()) return;
    std::ofstream out(dir_ + "/" + who_ + ".csv");
    out << "ns,step,mark,cpu\n";
    for (const auto& m : marks_) out << m.ns << ',' << m.step << ',' << m.what << ',' << m.cpu << '\n';
  }
  StepTrace(const StepTrace&) = delete;
  StepTrace& operator=(const StepTrace&) = delete;

  bool on() const { return !dir_.empty(); }
  void mark(int64_t step, const char* what) {
    if (!on()) return;
    marks_.push_back({std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count(),
                      step, what, sched_getcpu()});
  }

 private:
  struct Mark {
    int64_t ns, step;
    const char* what;
    int cpu;
  };
  std::string who_, dir_;
  std::vector<Mark> marks_;
};

}  // namespace ffsr

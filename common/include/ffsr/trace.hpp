#pragma once
// Per-step wall-clock trace for performance work: with FFSR_TRACE=DIR set, each process keeps
// (steady-clock ns, step, mark) in memory and writes DIR/<who>.csv when it ends. The steady
// clock is shared by the processes of one host, so the files of one run line up. Every 256th
// mark also samples the process's CPU time (user + system, all threads), written to
// DIR/<who>.cpu.csv, so that CPU per step can be read off the steps in between.
#include <sched.h>
#include <time.h>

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
    std::ofstream cpu(dir_ + "/" + who_ + ".cpu.csv");
    cpu << "ns,step,cpu_ns\n";
    for (const auto& c : cpu_) cpu << c.ns << ',' << c.step << ',' << c.cpu_ns << '\n';
  }
  StepTrace(const StepTrace&) = delete;
  StepTrace& operator=(const StepTrace&) = delete;

  bool on() const { return !dir_.empty(); }
  void mark(int64_t step, const char* what) {
    if (!on()) return;
    const int64_t ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
    if (marks_.size() % 256 == 0) {
      timespec ts{};
      clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
      cpu_.push_back({ns, step, static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec});
    }
    marks_.push_back({ns, step, what, sched_getcpu()});
  }

 private:
  struct Mark {
    int64_t ns, step;
    const char* what;
    int cpu;
  };
  struct CpuSample {
    int64_t ns, step, cpu_ns;
  };
  std::string who_, dir_;
  std::vector<Mark> marks_;
  std::vector<CpuSample> cpu_;
};

}  // namespace ffsr

#pragma once
// Per-step wall-clock trace for performance work: with FFSR_TRACE=DIR set, each process keeps
// (steady-clock ns, step, mark) in memory and writes DIR/<who>.csv when it ends. The steady
// clock is shared by the processes of one host, so the files of one run line up. Every 256th
// mark also samples the process's CPU time (user + system, all threads), written to
// DIR/<who>.cpu.csv, so that CPU per step can be read off the steps in between. A mark made
// with `thread_cpu` also records the calling thread's CPU time (column thread_cpu_ns; -1
// otherwise): a control law's CPU time between two such marks, whatever preempted it.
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
    out << "ns,step,mark,cpu,thread_cpu_ns\n";
    for (const auto& m : marks_)
      out << m.ns << ',' << m.step << ',' << m.what << ',' << m.cpu << ',' << m.thread_cpu_ns << '\n';
    std::ofstream cpu(dir_ + "/" + who_ + ".cpu.csv");
    cpu << "ns,step,cpu_ns\n";
    for (const auto& c : cpu_) cpu << c.ns << ',' << c.step << ',' << c.cpu_ns << '\n';
  }
  StepTrace(const StepTrace&) = delete;
  StepTrace& operator=(const StepTrace&) = delete;

  bool on() const { return !dir_.empty(); }
  void mark(int64_t step, const char* what, bool thread_cpu = false) {
    if (!on()) return;
    int64_t thread_cpu_ns = -1;
    if (thread_cpu) {
      timespec ts{};
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
      thread_cpu_ns = static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
    }
    const int64_t ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
    if (marks_.size() % 256 == 0) {
      timespec ts{};
      clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
      cpu_.push_back({ns, step, static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec});
    }
    marks_.push_back({ns, step, what, sched_getcpu(), thread_cpu_ns});
  }

 private:
  struct Mark {
    int64_t ns, step;
    const char* what;
    int cpu;
    int64_t thread_cpu_ns;
  };
  struct CpuSample {
    int64_t ns, step, cpu_ns;
  };
  std::string who_, dir_;
  std::vector<Mark> marks_;
  std::vector<CpuSample> cpu_;
};

}  // namespace ffsr

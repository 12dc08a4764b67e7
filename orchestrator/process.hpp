// The launcher's child processes: starting one (its CPUs, nice value and log), noting how it
// ended. Shared by `ffsr run` (a run's processes) and `ffsr sweep` (one `ffsr run` per variant).
#pragma once

#include <signal.h>
#include <sys/types.h>

#include <functional>
#include <string>
#include <vector>

namespace ffsr {

/// The folder of the running executable (where its sibling programs are).
std::string self_dir();

/// Local time as YYYYMMDD_HHMMSS, for default folder names and run ids.
std::string timestamp();

struct Child {
  std::string name;
  pid_t pid = -1;
  bool running = false;
  int status = 0;
  bool stopped = false;  // by a signal (SIGSTOP, SIGTSTP, ...), not continued since
  int stop_signal = 0;
};

/// Where a process runs: its CPUs (empty: wherever the launcher may) and its nice value.
struct Placement {
  std::vector<int> cpus;
  int nice = 0;
};

/// Starts `exe args...` in a process group of its own, with stdout and stderr to `log_path`.
/// It gets SIGTERM when the thread that started it dies (PR_SET_PDEATHSIG): start children
/// from the main thread. The launcher's signal handlers are reset in the child before that
/// (with every signal blocked from the fork), so the SIGTERM ends it even before its exec.
pid_t spawn(const std::string& exe, const std::vector<std::string>& args, const std::string& log_path,
            const Placement& placement);

/// Notes every child that exited, stopped or continued since the last call.
void reap(std::vector<Child>& children);

/// "exit status 1", "killed by signal 9 (SIGKILL)", for a waitpid status.
std::string describe_exit(int status);

/// Waits for child `pid` to end, looking every `poll_ms`; once `timeout_s` has passed, or as
/// soon as `give_up` (if given) says so, sends it `on_timeout` and waits for it without limit.
/// Its waitpid status goes to `*status` (if not null; 0 if it could not be waited for). True if
/// it ended by itself, false if it was sent `on_timeout`.
bool wait_for(pid_t pid, double timeout_s, int* status, int on_timeout = SIGKILL, int poll_ms = 50,
              const std::function<bool()>& give_up = nullptr);

/// How a helper program run by run_helper ended.
struct HelperRun {
  /// "PATH is missing (...)" when the helper or /usr/bin/python3 is not there; then nothing ran.
  std::string missing;
  int status = 0;  // its waitpid status
  bool ok() const;  // it ran and exited with status 0
};

/// Runs `exe args...` (a Python helper beside this program, such as ffsr-overview, that draws
/// pictures; `--no-plot` skips it) with its output to `log_path`, killing it (SIGKILL) after
/// `timeout_s` or as soon as `give_up` (if given) says so.
HelperRun run_helper(const std::string& exe, const std::vector<std::string>& args, const std::string& log_path,
                     double timeout_s, const std::function<bool()>& give_up = nullptr);

}  // namespace ffsr

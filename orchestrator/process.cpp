#include "process.hpp"

#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <stdexcept>
#include <thread>

#include "ffsr/cli.hpp"

namespace ffsr {

std::string self_dir() {
  char buf[4096];
  ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return ".";
  buf[n] = 0;
  std::string p(buf);
  return p.substr(0, p.rfind('/'));
}

std::string timestamp() {
  std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%d_%H%M%S", std::localtime(&t));
  return buf;
}



pid_t spawn(const std::string& exe, const std::vector<std::string>& args, const std::string& log_path,
            const Placement& placement) {
  const pid_t launcher = getpid();
  // No signal is handled from the fork until the child has dropped the launcher's handlers
  // (below); the parent's own mask is back as soon as fork returns.
  sigset_t all, old;
  sigfillset(&all);
  pthread_sigmask(SIG_SETMASK, &all, &old);
  pid_t pid = fork();
  if (pid < 0) {
    const int e = errno;
    pthread_sigmask(SIG_SETMASK, &old, nullptr);
    throw std::runtime_error(std::string("fork: ") + std::strerror(e));
  }
  if (pid == 0) {
    // The launcher catches SIGTERM and SIGINT to stop in order; until exec the child has those
    // handlers too, and a SIGTERM caught here would be lost: the child would exec its program
    // and outlive a killed launcher. Reset them now, as exec would.
    for (int sig = 1; sig < NSIG; ++sig) {
      struct sigaction sa {};
      if (sig == SIGKILL || sig == SIGSTOP || sigaction(sig, nullptr, &sa) != 0) continue;
      if (sa.sa_handler != SIG_DFL && sa.sa_handler != SIG_IGN) {
        sa = {};
        sa.sa_handler = SIG_DFL;
        sigaction(sig, &sa, nullptr);
      }
    }
    setpgid(0, 0);  // Ctrl-C on the terminal reaches the launcher only; it stops the rest in order
    // A launcher that is killed (SIGKILL, its terminal gone) takes its run with it: SIGTERM,
    // on which the orchestrator writes the summary and the others leave, instead of processes
    // left waiting on the domain for good.
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != launcher) _exit(1);  // it died before the line above
    sigprocmask(SIG_SETMASK, &old, nullptr);  // a SIGTERM already sent ends it here
    if (!placement.cpus.empty()) {  // inherited by every thread the process starts
      cpu_set_t set;
      CPU_ZERO(&set);
      for (int c : placement.cpus) CPU_SET(c, &set);
      if (sched_setaffinity(0, sizeof set, &set) != 0) std::perror("ffsr: sched_setaffinity");
    }
    if (placement.nice != 0 && setpriority(PRIO_PROCESS, 0, placement.nice) != 0) std::perror("ffsr: setpriority");
    int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, 1);
      dup2(fd, 2);
      close(fd);
    }
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(exe.c_str()));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(exe.c_str(), argv.data());
    std::fprintf(stderr, "exec %s: %s\n", exe.c_str(), std::strerror(errno));
    _exit(127);
  }
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  return pid;
}

/// Notes every child that exited, stopped or continued since the last call.
void reap(std::vector<Child>& children) {
  for (auto& c : children) {
    int status = 0;
    while (c.running && waitpid(c.pid, &status, WNOHANG | WUNTRACED | WCONTINUED) == c.pid) {
      if (WIFSTOPPED(status)) {
        c.stopped = true;
        c.stop_signal = WSTOPSIG(status);
      } else if (WIFCONTINUED(status)) {
        c.stopped = false;
      } else {
        c.running = false;
        c.stopped = false;
        c.status = status;
      }
    }
  }
}

std::string describe_exit(int status) {
  if (WIFEXITED(status)) return "exit status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    const char* name = sigabbrev_np(WTERMSIG(status));
    return "killed by signal " + std::to_string(WTERMSIG(status)) + (name ? std::string(" (SIG") + name + ")" : "");
  }
  return "unknown";
}

bool wait_for(pid_t pid, double timeout_s, int* status, int on_timeout, int poll_ms, const std::function<bool()>& give_up) {
  int st = 0;
  bool ended = true;
  const double until = wall_seconds() + timeout_s;
  while (waitpid(pid, &st, WNOHANG) == 0) {
    if (wall_seconds() > until || (give_up && give_up())) {
      kill(pid, on_timeout);
      waitpid(pid, &st, 0);
      ended = false;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(poll_ms));
  }
  if (status) *status = st;
  return ended;
}

bool HelperRun::ok() const { return missing.empty() && WIFEXITED(status) && WEXITSTATUS(status) == 0; }

HelperRun run_helper(const std::string& exe, const std::vector<std::string>& args, const std::string& log_path,
                     double timeout_s, const std::function<bool()>& give_up) {
  HelperRun r;
  if (access(exe.c_str(), X_OK) != 0 || access("/usr/bin/python3", X_OK) != 0) {
    r.missing = (access(exe.c_str(), X_OK) != 0 ? exe : std::string("/usr/bin/python3")) +
                " is missing (bash scripts/setup.sh installs python3-matplotlib; --no-plot skips this)";
    return r;
  }
  const pid_t pid = spawn(exe, args, log_path, Placement{});
  wait_for(pid, timeout_s, &r.status, SIGKILL, 50, give_up);
  return r;
}


}  // namespace ffsr

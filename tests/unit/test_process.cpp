// The launcher's children die with it. `ffsr run` and `ffsr sweep` catch SIGTERM and SIGINT (to
// stop in order); a child they start must not inherit that: the SIGTERM that PR_SET_PDEATHSIG
// sends when the launcher is killed has to end the child even before it has exec'd its program.
#include <dirent.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "process.hpp"

namespace {

volatile sig_atomic_t g_caught = 0;
void on_signal(int) { g_caught = 1; }

/// Pids whose command line contains `text`.
std::vector<pid_t> pids_with(const std::string& text) {
  std::vector<pid_t> out;
  DIR* d = opendir("/proc");
  if (!d) return out;
  while (dirent* e = readdir(d)) {
    const std::string name = e->d_name;
    if (name.empty() || name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream f("/proc/" + name + "/cmdline", std::ios::binary);
    std::string cmdline((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    for (char& c : cmdline)
      if (c == '\0') c = ' ';
    if (cmdline.find(text) != std::string::npos) out.push_back(std::stoi(name));
  }
  closedir(d);
  return out;
}

/// The pids among `pids_with(text)` still there after `wait_s` (a child that got its SIGTERM is
/// gone within milliseconds); those left are killed, so that a failure leaves nothing running.
std::vector<pid_t> left_after(const std::string& text, double wait_s) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s);
  std::vector<pid_t> left = pids_with(text);
  while (!left.empty() && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    left = pids_with(text);
  }
  for (pid_t p : left) kill(p, SIGKILL);
  return left;
}

/// Catches SIGTERM and SIGINT, as `ffsr run` and `ffsr sweep` do to stop in order.
void catch_stop_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
}

/// A launcher as `ffsr sweep` is one: it catches the stop signals, then starts children
/// (`sleep MARKER`) as fast as it can, killing each one once the next has been started, until
/// it is killed itself; each child spends a moment between fork and exec, where the handler it
/// inherited would still be in place.
[[noreturn]] void busy_launcher(const std::string& marker) {
  catch_stop_signals();
  pid_t previous = -1;
  for (;;) {
    const pid_t c = ffsr::spawn("/bin/sleep", {marker}, "/dev/null", {});
    if (previous > 0) {
      kill(previous, SIGKILL);
      waitpid(previous, nullptr, 0);
    }
    previous = c;
  }
}

std::string marker_for(int trial) {
  // sleep takes a fraction; this one names the test process and the trial, and is long enough
  // (over an hour) that a child left behind is still there when the test looks.
  return "4321." + std::to_string(getpid()) + std::to_string(1000 + trial);
}

}  // namespace

TEST(Spawn, ChildDiesWithAKilledLauncherThatCatchesSigterm) {
  const std::string marker = marker_for(0);
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  const pid_t launcher = fork();
  ASSERT_GE(launcher, 0);
  if (launcher == 0) {
    catch_stop_signals();
    ffsr::spawn("/bin/sleep", {marker}, "/dev/null", {});
    while (pids_with(marker).empty()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    (void)!write(ready[1], "x", 1);
    for (;;) pause();
  }
  char c;
  ASSERT_EQ(read(ready[0], &c, 1), 1);
  close(ready[0]);
  close(ready[1]);
  ASSERT_EQ(pids_with(marker).size(), 1u) << "the child runs sleep";
  kill(launcher, SIGKILL);
  waitpid(launcher, nullptr, 0);
  EXPECT_TRUE(left_after(marker, 5).empty()) << "the child outlived its launcher";
}

TEST(Spawn, NoChildOutlivesALauncherKilledBetweenItsForkAndItsExec) {
  // 200 launchers, each killed 0.1 to 3 ms into its loop: some are killed while a child is
  // between fork and exec. Before spawn reset the inherited handlers, 6, 7 and 10 of 200 left a
  // `sleep` behind in three runs of this test (the child caught its SIGTERM, then exec'd).
  std::mt19937 rng(20261224);
  std::uniform_int_distribution<int> delay_us(100, 3000);
  std::vector<int> outlived;
  for (int trial = 1; trial <= 200; ++trial) {
    const std::string marker = marker_for(trial);
    const pid_t launcher = fork();
    ASSERT_GE(launcher, 0);
    if (launcher == 0) busy_launcher(marker);
    std::this_thread::sleep_for(std::chrono::microseconds(delay_us(rng)));
    kill(launcher, SIGKILL);
    waitpid(launcher, nullptr, 0);
    if (!left_after(marker, 2).empty()) outlived.push_back(trial);
  }
  EXPECT_TRUE(outlived.empty()) << outlived.size() << " of 200 killed launchers left a child running (first: trial "
                                << (outlived.empty() ? 0 : outlived[0]) << ")";
}

// Small shared pieces of every process's main: argument parsing, stop signals, clocks.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace ffsr {

/// `--key value` and `--flag` arguments, plus positional ones.
class Args {
 public:
  Args(int argc, char** argv, const std::vector<std::string>& flags);
  bool has(const std::string& key) const { return values_.count(key) > 0; }
  std::string get(const std::string& key, const std::string& fallback) const;
  std::string required(const std::string& key) const;  // throws std::runtime_error
  double number(const std::string& key, double fallback) const;
  const std::vector<std::string>& positional() const { return positional_; }

 private:
  std::map<std::string, std::string> values_;
  std::vector<std::string> positional_;
};

/// spdlog's level from `--log-level LEVEL` (trace, debug, info, warn, error, critical, off), if
/// given; throws std::runtime_error naming the valid levels otherwise.
void apply_log_level(const Args& args);
/// The allocator keeps what the step loop frees: glibc's defaults give large buffers (a recorder
/// chunk, a queue of samples) back to the kernel with munmap or a heap trim and fault them in
/// again at the next use, a page fault per 4 KiB every step. Called first in every process's main.
void keep_freed_memory();
/// The levels --log-level accepts.
const std::vector<std::string>& log_levels();

/// Set by SIGINT / SIGTERM once install_stop_handlers() has run.
extern std::atomic<bool> g_stop_requested;
void install_stop_handlers();

/// Monotonic wall clock in seconds (timeouts only: nothing in the physics uses it).
double wall_seconds();
/// Seconds since the Unix epoch (system clock): when something happened, for people and tests
/// that compare with other processes' clocks.
double unix_seconds();
std::string hostname();

/// Fault injection for tests, `--inject drop-command:CONTROLLER@STEP`: the receiver drops that
/// command on arrival, as if lost in transit. Throws std::runtime_error naming the format.
struct DroppedCommand {
  std::string controller;
  int64_t step = -1;
};
DroppedCommand parse_drop_command(const std::string& inject);

}  // namespace ffsr

namespace ffsr {

/// The software version: `git describe --always --dirty --tags` of the source at build time.
const char* software_version();

}  // namespace ffsr

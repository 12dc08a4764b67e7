#include "ffsr/cli.hpp"

#include <spdlog/spdlog.h>
#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <stdexcept>

namespace ffsr {

std::atomic<bool> g_stop_requested{false};

Args::Args(int argc, char** argv, const std::vector<std::string>& flags) {
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a.rfind("--", 0) == 0 && a.size() > 2) {
      std::string key = a.substr(2);
      auto eq = key.find('=');
      if (eq != std::string::npos) {
        values_[key.substr(0, eq)] = key.substr(eq + 1);
      } else if (std::find(flags.begin(), flags.end(), key) != flags.end()) {
        values_[key] = "1";
      } else if (i + 1 < argc) {
        values_[key] = argv[++i];
      } else {
        throw std::runtime_error("option --" + key + " needs a value");
      }
    } else {
      positional_.push_back(a);
    }
  }
}

std::string Args::get(const std::string& key, const std::string& fallback) const {
  auto it = values_.find(key);
  return it == values_.end() ? fallback : it->second;
}

std::string Args::required(const std::string& key) const {
  auto it = values_.find(key);
  if (it == values_.end()) throw std::runtime_error("missing required option --" + key);
  return it->second;
}

double Args::number(const std::string& key, double fallback) const {
  auto it = values_.find(key);
  if (it == values_.end()) return fallback;
  try {
    size_t used = 0;
    double v = std::stod(it->second, &used);
    if (used != it->second.size()) throw std::invalid_argument("trailing");
    return v;
  } catch (const std::exception&) {
    throw std::runtime_error("option --" + key + ": expected a number, got \"" + it->second + "\"");
  }
}

namespace {
void on_stop_signal(int) { g_stop_requested = true; }
}  // namespace

void install_stop_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

double wall_seconds() {
  using namespace std::chrono;
  return duration<double>(steady_clock::now().time_since_epoch()).count();
}

double unix_seconds() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

std::string hostname() {
  char buf[256] = {0};
  gethostname(buf, sizeof buf - 1);
  return buf;
}

DroppedCommand parse_drop_command(const std::string& inject) {
  const auto colon = inject.find(':'), at = inject.find('@');
  if (inject.rfind("drop-command:", 0) != 0 || at == std::string::npos || at < colon || at + 1 == inject.size())
    throw std::runtime_error("--inject: expected drop-command:CONTROLLER@STEP, got " + inject);
  return DroppedCommand{inject.substr(colon + 1, at - colon - 1), std::stol(inject.substr(at + 1))};
}

const std::vector<std::string>& log_levels() {
  static const std::vector<std::string> levels = {"trace", "debug", "info", "warn", "error", "critical", "off"};
  return levels;
}

void keep_freed_memory() {
  mallopt(M_MMAP_THRESHOLD, 64 << 20);  // up to 64 MiB from the heap, reused, not mmap'd per use
  mallopt(M_TRIM_THRESHOLD, 256 << 20);  // no trim of the heap (or a thread's arena) below that
  mallopt(M_TOP_PAD, 4 << 20);           // grow in steps of 4 MiB, not of a page
}

void apply_log_level(const Args& args) {
  if (!args.has("log-level")) return;
  const std::string level = args.get("log-level", "");
  const auto& levels = log_levels();
  if (std::find(levels.begin(), levels.end(), level) == levels.end())
    throw std::runtime_error("--log-level: expected one of trace, debug, info, warn, error, critical, off, got " + level);
  spdlog::set_level(spdlog::level::from_str(level));
}

}  // namespace ffsr

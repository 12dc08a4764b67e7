#include "sweep_runner.hpp"

#include <sched.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "ffsr/cli.hpp"
#include "ffsr/controller.hpp"
#include "ffsr/results_io.hpp"
#include "ffsr/run_folder.hpp"
#include "ffsr/scenario.hpp"
#include "ffsr/sweep.hpp"
#include "process.hpp"

namespace ffsr {

using nlohmann::json;

namespace {

std::atomic<int> g_stop_signal{0};
void on_stop_signal(int sig) { g_stop_signal = sig; }

/// The folder's files, by variant.
struct SweepFolder {
  std::string dir;
  int64_t variants = 0;
  std::string fingerprint;  // the plan's
  std::string label(int64_t i) const { return sweep_label(i, variants); }
  std::string variant(int64_t i) const { return dir + "/variants/" + label(i) + ".json"; }
  std::string run(int64_t i) const { return dir + "/runs/" + label(i); }
  std::string log(int64_t i) const { return dir + "/logs/" + label(i) + ".log"; }
  std::string record(int64_t i) const { return dir + "/results/" + label(i) + ".json"; }
};

std::string utc_now() {
  std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

std::string host_name() {
  char buf[256] = {};
  gethostname(buf, sizeof buf - 1);
  return buf;
}

std::optional<json> read_json_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  try {
    return json::parse(in);
  } catch (const json::exception&) {
    return std::nullopt;
  }
}

std::string absolute(const std::string& path) { return std::filesystem::absolute(path).lexically_normal().string(); }

int cpus_available() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) != 0) return 1;
  return std::max(1, CPU_COUNT(&set));
}

std::string describe_values(const SweepPlan& plan, int64_t i) {
  const auto es = plan.entries();
  const auto vs = plan.values(i);
  std::string s;
  for (size_t k = 0; k < es.size(); ++k) s += (s.empty() ? "" : ", ") + es[k]->name + " = " + vs[k].dump();
  return s;
}

/// Writes every variant as a full scenario and checks it as `ffsr run` would (the scenario, then
/// its controllers), all before the first run: a variant's error names it, its values and the
/// entry that set the key the error is about.
void write_and_check_variants(const SweepPlan& plan, const SweepFolder& f) {
  make_dirs(f.dir + "/variants");
  for (int64_t i = 0; i < plan.size(); ++i) {
    const std::string path = f.variant(i);
    write_file_atomically(path, plan.variant(i).dump(2) + "\n");
    try {
      check_controllers(load_scenario(path));
    } catch (const std::exception& e) {
      const std::string what = e.what();
      std::string by;
      for (const SweepEntry* entry : plan.entries())
        for (const std::string& p : entry->pointers)
          if (what.find(pointer_key_name(p)) != std::string::npos && by.empty()) by = "; the key is set by " + entry->where + " \"" + entry->name + "\"";
      throw SweepError("sweep " + plan.file + ": variant " + std::to_string(i) + " (" + describe_values(plan, i) + ") is not a valid scenario: " +
                       what + by);
    }
  }
}

/// The last line of a log that says something (a process's last words).
std::string last_line(const std::string& path) {
  std::ifstream in(path);
  std::string line, last;
  while (std::getline(in, line))
    if (line.find_first_not_of(" \t\r") != std::string::npos) last = line;
  return last;
}

std::vector<std::string> run_args(const SweepFolder& f, int64_t i, const json& settings) {
  std::vector<std::string> a = {"run", f.variant(i), "--out", f.run(i), "--quiet", "--no-plot",
                                "--run-id", "sweep" + f.fingerprint.substr(0, 8) + "_" + f.label(i)};
  if (!settings.value("mcap", false)) a.push_back("--no-mcap");
  if (settings.value("mode", std::string("in-process")) == "in-process") a.push_back("--in-process");
  return a;
}

pid_t start_variant(const SweepFolder& f, int64_t i, const json& settings) {
  std::filesystem::remove_all(f.run(i));  // what a killed sweep left half-written
  std::filesystem::remove(f.record(i));
  return spawn(self_dir() + "/ffsr", run_args(f, i, settings), f.log(i), Placement{});
}

/// Variant i's record, from the run's summary.json, or from how its `ffsr run` ended when it left
/// none (it crashed, or an error stopped it before it could write one).
json record_variant(const SweepFolder& f, int64_t i, int status, double wall_s, const rusage& usage, bool timed_out,
                    double timeout_s) {
  const double cpu_s = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                       1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
  json r = {{"variant", i}, {"label", f.label(i)}, {"exit", describe_exit(status)}, {"wall_time_s", wall_s},
            {"cpu_time_s", cpu_s}, {"host", host_name()}};
  const auto summary = read_json_file(f.run(i) + "/summary.json");
  char limit[64];
  std::snprintf(limit, sizeof limit, "no end within --run-timeout %g s", timeout_s);
  if (summary && summary->contains("end_reason")) {
    r["end_reason"] = timed_out ? json("timeout") : (*summary)["end_reason"];
    r["end_detail"] = timed_out ? json(limit) : summary->value("end_detail", json(""));
    r["steps"] = summary->value("steps", json());
    r["state_log_sha256"] = summary->value("state_log_sha256", json(""));
    r["metrics"] = summary->value("metrics", json::object());
    r["real_time_factor"] = summary->value("real_time_factor", json());
  } else {
    r["end_reason"] = timed_out ? "timeout" : (WIFSIGNALED(status) ? "crashed" : "error");
    std::string said = last_line(f.log(i));
    if (said.size() > 300) said = said.substr(0, 300) + "...";
    r["end_detail"] = timed_out ? std::string(limit) : (said.empty() ? "" : said + "; ") + "ffsr run: " + describe_exit(status) + ", no summary.json";
    r["steps"] = nullptr;
    r["state_log_sha256"] = "";
    r["metrics"] = json::object();
  }
  make_dirs(f.dir + "/results");
  write_file_atomically(f.record(i), r.dump(2) + "\n");
  return r;
}

std::vector<std::optional<json>> read_records(const SweepFolder& f) {
  std::vector<std::optional<json>> records(static_cast<size_t>(f.variants));
  for (int64_t i = 0; i < f.variants; ++i) records[static_cast<size_t>(i)] = read_json_file(f.record(i));
  return records;
}

std::string minutes(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char buf[32];
  const long t = std::lround(s);
  std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  return buf;
}

/// The progress line: a bar, done / to run, failed, running, elapsed and ETA. On a terminal it is
/// redrawn in place; otherwise a line every 10 % (and at the end), for CI logs.
class Progress {
 public:
  Progress(int64_t total, bool quiet) : total_(total), quiet_(quiet), tty_(isatty(2) != 0), started_(wall_seconds()) {}
  void update(int64_t done, int64_t failed, int64_t running, bool final = false) {
    if (quiet_ || total_ == 0) return;
    const int decile = static_cast<int>(10 * done / total_);
    if (!tty_ && decile == last_decile_ && (!final || done == last_done_)) return;
    last_decile_ = decile;
    last_done_ = done;
    const double elapsed = wall_seconds() - started_;
    const double eta = done > 0 ? elapsed / static_cast<double>(done) * static_cast<double>(total_ - done) : NAN;
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(kWidth * done / total_);
    std::string bar = "[" + std::string(static_cast<size_t>(filled), '#') + std::string(static_cast<size_t>(kWidth - filled), '.') + "]";
    char line[200];
    std::snprintf(line, sizeof line, "sweep %s %lld/%lld done, %lld failed, %lld running, elapsed %s, ETA %s", bar.c_str(),
                  static_cast<long long>(done), static_cast<long long>(total_), static_cast<long long>(failed),
                  static_cast<long long>(running), minutes(elapsed).c_str(), done == total_ ? "0m00s" : minutes(eta).c_str());
    std::cerr << (tty_ ? "\r" : "") << line << (tty_ && !final ? "" : "\n") << std::flush;
  }

 private:
  int64_t total_;
  bool quiet_, tty_;
  double started_;
  int last_decile_ = -1;
  int64_t last_done_ = -1;
};

bool failed(const json& r) { return r.value("end_reason", std::string()) != "completed"; }

struct Session {
  int64_t ran = 0, failed = 0;
  double sum_run_wall_s = 0, sum_run_cpu_s = 0;
  bool interrupted = false;
  int64_t missing_after = 0;
};

/// Runs the variants in `todo`, `jobs` at a time, from this (the main) thread, so that each
/// `ffsr run` dies with the sweep (spawn's PR_SET_PDEATHSIG) and a killed sweep leaves no run
/// behind. Ctrl-C / SIGTERM: the running variants are stopped and not recorded (--resume reruns them).
Session run_local(const SweepPlan& plan, const SweepFolder& f, const std::vector<int64_t>& todo, int jobs, const json& settings,
                  bool quiet) {
  struct Running {
    int64_t index;
    double started_s;
  };
  std::map<pid_t, Running> running;
  Session s;
  Progress progress(static_cast<int64_t>(todo.size()), quiet);
  const double timeout_s = settings.value("run_timeout_s", 0.0);
  size_t next = 0;
  progress.update(0, 0, 0);
  while (next < todo.size() || !running.empty()) {
    if (g_stop_signal) {
      for (const auto& [pid, _] : running) kill(pid, SIGTERM);
      const double until = wall_seconds() + 30;
      while (!running.empty() && wall_seconds() < until) {
        for (auto it = running.begin(); it != running.end();) {
          int st = 0;
          it = waitpid(it->first, &st, WNOHANG) == it->first ? running.erase(it) : std::next(it);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      for (const auto& [pid, _] : running) {
        kill(pid, SIGKILL);
        waitpid(pid, nullptr, 0);
      }
      s.interrupted = true;
      break;
    }
    while (next < todo.size() && static_cast<int>(running.size()) < jobs) {
      const int64_t i = todo[next++];
      running[start_variant(f, i, settings)] = Running{i, wall_seconds()};
    }
    bool changed = false;
    for (auto it = running.begin(); it != running.end();) {
      int status = 0;
      rusage usage{};
      const double now = wall_seconds();
      bool timed_out = false;
      pid_t got = wait4(it->first, &status, WNOHANG, &usage);
      if (got == 0 && timeout_s > 0 && now - it->second.started_s > timeout_s) {
        kill(it->first, SIGTERM);  // `ffsr run` stops its run; the summary says stopped
        for (int k = 0; k < 500 && (got = wait4(it->first, &status, WNOHANG, &usage)) == 0; ++k)
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
        if (got == 0) {
          kill(it->first, SIGKILL);
          got = wait4(it->first, &status, 0, &usage);
        }
        timed_out = true;
      }
      if (got != it->first) {
        ++it;
        continue;
      }
      const double wall = wall_seconds() - it->second.started_s;
      const json r = record_variant(f, it->second.index, status, wall, usage, timed_out, timeout_s);
      ++s.ran;
      s.sum_run_wall_s += wall;
      s.sum_run_cpu_s += r["cpu_time_s"].get<double>();
      if (failed(r)) ++s.failed;
      it = running.erase(it);
      changed = true;
    }
    if (changed) {
      while (next < todo.size() && static_cast<int>(running.size()) < jobs && !g_stop_signal) {
        const int64_t i = todo[next++];
        running[start_variant(f, i, settings)] = Running{i, wall_seconds()};
      }
      progress.update(s.ran, s.failed, static_cast<int64_t>(running.size()));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (!s.interrupted) progress.update(s.ran, s.failed, 0, true);
  else if (!quiet) std::cerr << "\n";
  return s;
}

/// Slurm's --array indices for `n` tasks: "0-(n-1)", or "0" for one task. The tasks are always
/// numbered from 0 in slurm/tasks.txt (a resumed sweep writes only the variants still to run,
/// renumbered), so the list has no gaps.
std::string array_ranges(int64_t n) { return n == 1 ? "0" : "0-" + std::to_string(n - 1); }

/// Runs the variants in `todo` as one `sbatch --array` job whose task t runs line t of
/// slurm/tasks.txt (`ffsr sweep-task`), and waits for it (`sbatch --wait`). Progress is read
/// from the records the tasks write into the (shared) sweep folder.
Session run_slurm(const SweepPlan& plan, const SweepFolder& f, const std::vector<int64_t>& todo, const SweepOptions& o,
                  const json& settings) {
  if (system("command -v sbatch >/dev/null 2>&1") != 0)
    throw std::runtime_error("--slurm: sbatch is not on PATH (Debian 12: apt-get install slurm-client; see docs/deployment.md)");
  const int64_t per_task = o.block > 0 ? o.block : std::max<int64_t>(1, (static_cast<int64_t>(todo.size()) + 999) / 1000);
  const std::string slurm = f.dir + "/slurm";
  make_dirs(slurm);
  std::string lines;
  int64_t tasks = 0;
  for (size_t k = 0; k < todo.size(); k += static_cast<size_t>(per_task), ++tasks) {
    for (size_t j = k; j < std::min(todo.size(), k + static_cast<size_t>(per_task)); ++j) lines += (j == k ? "" : " ") + std::to_string(todo[j]);
    lines += "\n";
  }
  write_file_atomically(slurm + "/tasks.txt", lines);
  const std::string script = slurm + "/array.sbatch";
  std::ostringstream sb;
  sb << "#!/bin/sh\n"
     << "# ffsr sweep " << plan.file << ": " << todo.size() << " variants in " << tasks << " tasks (slurm/tasks.txt)\n"
     << "#SBATCH --job-name=ffsr_" << plan.name << "\n"
     << "#SBATCH --array=" << array_ranges(tasks) << (o.max_parallel > 0 ? "%" + std::to_string(o.max_parallel) : "") << "\n"
     << "#SBATCH --output=" << slurm << "/task_%a.out\n"
     << "#SBATCH --cpus-per-task=" << (settings.value("mode", std::string()) == "multi-process" ? 2 : 1) << "\n";
  if (!o.partition.empty()) sb << "#SBATCH --partition=" << o.partition << "\n";
  sb << "exec " << (o.task_prefix.empty() ? "" : o.task_prefix + " ") << self_dir() << "/ffsr sweep-task " << f.dir
     << " \"$SLURM_ARRAY_TASK_ID\"\n";
  write_file(script, sb.str(), 0755);

  const std::string log = slurm + "/sbatch.log";
  const pid_t pid = spawn("/bin/sh", {"-c", "exec sbatch --parsable --wait \"$0\"", script}, log, Placement{});
  Session s;
  Progress progress(static_cast<int64_t>(todo.size()), o.quiet);
  std::string job;
  int status = 0;
  bool cancelled = false;
  int64_t last_done = -1;
  for (;;) {
    if (waitpid(pid, &status, WNOHANG) == pid) break;
    if (job.empty()) {
      std::ifstream in(log);
      std::string first;
      if (std::getline(in, first) && !first.empty() && std::isdigit(static_cast<unsigned char>(first[0]))) job = first.substr(0, first.find(';'));
    }
    if (g_stop_signal && !cancelled && !job.empty()) {
      std::cerr << "\nffsr sweep: cancelling Slurm job " << job << "\n";
      (void)!system(("scancel " + job).c_str());
      cancelled = true;
    }
    int64_t done = 0, bad = 0;
    for (int64_t i : todo)
      if (auto r = read_json_file(f.record(i))) {
        ++done;
        if (failed(*r)) ++bad;
      }
    if (done != last_done) progress.update(done, bad, 0);
    last_done = done;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  std::ifstream in(log);
  std::string said((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (job.empty()) {
    std::istringstream ls(said);
    std::getline(ls, job);
    job = job.substr(0, job.find(';'));
  }
  if (!std::isdigit(static_cast<unsigned char>(job.empty() ? 'x' : job[0])))
    throw std::runtime_error("--slurm: sbatch did not submit the job (" + describe_exit(status) + "): " + said);
  for (int64_t i : todo)
    if (auto r = read_json_file(f.record(i))) {
      ++s.ran;
      s.sum_run_wall_s += r->value("wall_time_s", 0.0);
      s.sum_run_cpu_s += r->value("cpu_time_s", 0.0);
      if (failed(*r)) ++s.failed;
    }
  progress.update(s.ran, s.failed, 0, true);
  s.interrupted = cancelled;
  return s;
}

void plot_sweep(const std::string& dir, bool quiet) {
  const std::string exe = self_dir() + "/ffsr-sweep-plots", log = dir + "/logs/plots.log";
  const HelperRun r = run_helper(exe, {dir}, log, 600, [] { return g_stop_signal != 0; });
  if (!r.missing.empty()) {
    std::cerr << "ffsr sweep: no plots: " << r.missing << "\n";
    return;
  }
  if (r.ok()) {
    if (!quiet) std::cout << "  plots " << dir << "/plots/\n";
  } else {
    std::cerr << "ffsr sweep: no plots (" << last_line(log) << "; " << log << ")\n";
  }
}

}  // namespace

int cmd_sweep(const SweepOptions& o) {
  const SweepPlan plan = load_sweep(o.file);
  if (o.out.empty()) throw std::runtime_error("ffsr sweep: --out DIR is required");
  SweepFolder f{absolute(o.out), plan.size(), plan.fingerprint()};
  const std::string record_path = f.dir + "/sweep.json";
  json record;
  if (o.resume) {
    auto old = read_json_file(record_path);
    if (!old) throw std::runtime_error("--resume: " + record_path + " is missing or unreadable: not a sweep folder to resume");
    if (old->value("fingerprint", std::string()) != plan.fingerprint())
      throw std::runtime_error("--resume: " + f.dir + " holds another plan (its sweep file or base scenario differ from " + o.file +
                               "); start a new --out, or --force to replace it");
    record = *old;
  } else if (access(f.dir.c_str(), F_OK) == 0 && !folder_is_empty(f.dir)) {
    if (!o.force) throw std::runtime_error("--out " + f.dir + " exists and is not empty; --resume continues a sweep, --force replaces it");
    if (access(record_path.c_str(), F_OK) != 0) throw std::runtime_error("--out " + f.dir + ": not a sweep folder (no sweep.json); --force replaces only a sweep folder");
    clear_folder(f.dir);
  }
  const bool created = access(f.dir.c_str(), F_OK) != 0;
  make_dirs(f.dir + "/logs");
  try {
    write_and_check_variants(plan, f);
  } catch (const SweepError&) {
    if (created) std::filesystem::remove_all(f.dir);  // nothing ran: leave no folder behind
    throw;
  }

  const int jobs = o.jobs > 0 ? o.jobs : cpus_available();
  json settings = {{"mode", o.multi_process ? "multi-process" : "in-process"}, {"run_timeout_s", o.run_timeout_s}, {"mcap", o.mcap}};
  if (record.is_null()) {
    std::vector<std::string> columns;
    for (const SweepEntry* e : plan.entries()) columns.push_back(e->name);
    record = {{"format", "ffsr-sweep/1"}, {"name", plan.name}, {"sweep_file", o.file}, {"base_file", plan.base_file},
              {"seed", plan.seed}, {"draws", plan.draws}, {"variants", plan.size()}, {"columns", columns},
              {"fingerprint", plan.fingerprint()}, {"sweep", plan.sweep}, {"sessions", json::array()}};
  }
  record["software_version"] = software_version();
  record["settings"] = settings;  // what `ffsr sweep-task` runs with
  write_file_atomically(record_path, record.dump(2) + "\n");

  auto records = read_records(f);
  std::vector<int64_t> todo;
  for (int64_t i = 0; i < plan.size(); ++i)
    if (!records[static_cast<size_t>(i)]) todo.push_back(i);
  if (!o.quiet)
    std::cout << "ffsr sweep " << plan.name << ": " << plan.size() << " variants (" << todo.size() << " to run"
              << (o.resume ? ", the rest recorded" : "") << "), " << settings["mode"].get<std::string>() << ", "
              << (o.slurm ? std::string("Slurm") : std::to_string(jobs) + " at a time") << " -> " << f.dir << "\n";

  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  const std::string started = utc_now();
  const double t0 = wall_seconds();
  const Session s = o.slurm ? run_slurm(plan, f, todo, o, settings) : run_local(plan, f, todo, jobs, settings, o.quiet);
  const double wall = wall_seconds() - t0;

  records = read_records(f);
  std::map<std::string, int64_t> counts;
  int64_t missing = 0;
  for (const auto& r : records) {
    if (r) ++counts[r->value("end_reason", std::string("?"))];
    else ++missing;
  }
  json session = {{"started_utc", started}, {"finished_utc", utc_now()}, {"runner", o.slurm ? "slurm" : "local"},
                  {"mode", settings["mode"]}, {"jobs", o.slurm ? json(o.max_parallel) : json(jobs)}, {"variants_run", s.ran},
                  {"wall_time_s", wall}, {"sum_run_wall_time_s", s.sum_run_wall_s},
                  {"runs_in_parallel", wall > 0 ? s.sum_run_wall_s / wall : 0.0}, {"sum_run_cpu_time_s", s.sum_run_cpu_s},
                  {"cpus_busy", wall > 0 ? s.sum_run_cpu_s / wall : 0.0}, {"interrupted", s.interrupted}, {"host", host_name()}};
  if (o.slurm) session["partition"] = o.partition;
  record["sessions"].push_back(session);
  record["counts"] = counts;
  record["missing"] = missing;
  write_file_atomically(record_path, record.dump(2) + "\n");
  write_file_atomically(f.dir + "/sweep.csv", sweep_csv(plan, records));

  if (!o.no_plot && !g_stop_signal) plot_sweep(f.dir, o.quiet);
  if (!o.quiet) {
    std::cout << "ffsr sweep " << plan.name << ": " << plan.size() - missing << "/" << plan.size() << " variants recorded (";
    bool first = true;
    for (const auto& [reason, n] : counts) {
      std::cout << (first ? "" : ", ") << n << " " << reason;
      first = false;
    }
    char par[160];
    std::snprintf(par, sizeof par, "%.1f s wall, the runs' sum %.1f s (%.2f at once, %.2f CPUs busy)", wall, s.sum_run_wall_s,
                  wall > 0 ? s.sum_run_wall_s / wall : 0.0, wall > 0 ? s.sum_run_cpu_s / wall : 0.0);
    std::cout << "); this session ran " << s.ran << ": " << par << "\n  table " << f.dir << "/sweep.csv\n";
  }
  if (s.interrupted) {
    std::cerr << "ffsr sweep: interrupted; `ffsr sweep " << o.file << " --out " << o.out << " --resume` runs the " << missing
              << " missing variants\n";
    return 130;
  }
  if (missing > 0) {
    std::cerr << "ffsr sweep: " << missing << " variants have no record" << (o.slurm ? " (their Slurm tasks: " + f.dir + "/slurm/task_*.out)" : "")
              << "; --resume runs them\n";
    return 1;
  }
  return 0;
}

int cmd_sweep_task(const std::string& dir, int64_t task) {
  const auto record = read_json_file(absolute(dir) + "/sweep.json");
  if (!record) throw std::runtime_error("sweep-task: " + absolute(dir) + "/sweep.json is missing or unreadable");
  const SweepFolder f{absolute(dir), record->value("variants", int64_t{0}), record->value("fingerprint", std::string())};
  const json settings = record->value("settings", json::object());
  std::ifstream in(f.dir + "/slurm/tasks.txt");
  std::string line;
  for (int64_t t = 0; std::getline(in, line); ++t)
    if (t == task) break;
    else line.clear();
  if (line.empty()) throw std::runtime_error("sweep-task: no task " + std::to_string(task) + " in " + f.dir + "/slurm/tasks.txt");
  std::istringstream variants(line);
  const double timeout_s = settings.value("run_timeout_s", 0.0);
  int failures = 0;
  for (int64_t i; variants >> i;) {
    if (i < 0 || i >= f.variants) throw std::runtime_error("sweep-task: variant " + std::to_string(i) + " is not in the sweep");
    const double started = wall_seconds();
    const pid_t pid = start_variant(f, i, settings);
    int status = 0;
    rusage usage{};
    bool timed_out = false;
    while (wait4(pid, &status, WNOHANG, &usage) == 0) {
      if (timeout_s > 0 && wall_seconds() - started > timeout_s && !timed_out) {
        kill(pid, SIGTERM);
        timed_out = true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    const json r = record_variant(f, i, status, wall_seconds() - started, usage, timed_out, timeout_s);
    std::cout << "variant " << i << ": " << r["end_reason"].get<std::string>() << " on " << r["host"].get<std::string>() << "\n";
    if (failed(r)) ++failures;
  }
  return 0;  // a variant that failed is recorded: the task did its job
}

}  // namespace ffsr

// ffsr: the launcher and control tool (`ffsr --help`, and `ffsr VERB --help` for each verb).
//   ffsr run SCENARIO [--out DIR] [--force] [--run-id ID] [--secure KEYS_DIR] [--paused] [--debug] [--quiet]
//            [--no-mcap] [--no-plot] [--in-process] [--pin-cpus] [--log-level LEVEL]
//   ffsr ctl pause|resume|step N|run-to T|stop|status|assign CH ID [--at-step K]|shadow CH ID|unshadow CH ID [--run ID|DIR]
//   ffsr keys init KEYS_DIR --scenario SCENARIO
//   ffsr validate SCENARIO
//   ffsr bridge [--run ID|DIR] [--port P] ...   (ffsr-bridge)    ffsr echo TOPIC [--run ID|DIR] ...   (ffsr-echo)
//   ffsr --version
// The command line is CLI11's (Debian's libcli11-dev). Exit status: 0 completed, 1 error, 2 fault,
// 3 stopped, 64 a usage error (sysexits' EX_USAGE).
#include <fcntl.h>
#include <sched.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "ffsr/cli.hpp"
#include "ffsr/controller.hpp"
#include "ffsr/protocol.hpp"
#include "ffsr/metrics.hpp"
#include "ffsr/recovery.hpp"
#include "ffsr/results_io.hpp"
#include "ffsr/run_folder.hpp"
#include "ffsr/scenario.hpp"
#include "ffsr/wire.hpp"
#include "in_process.hpp"
#include "process.hpp"
#include "sweep_runner.hpp"
#include "security_keys.hpp"

namespace ffsr {
namespace {

/// `ffsr`'s exit status for a usage error (a bad option, argument or number): sysexits' EX_USAGE,
/// apart from a run's 0 completed, 1 error, 2 fault, 3 stopped.
constexpr int kUsageError = 64;

/// A usage error found after parsing (an option that does not go with another, a bad --run-id).
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// What `ffsr run` was asked.
struct RunOptions {
  std::string scenario, out, run_id, secure, log_level;
  bool paused = false, debug = false, quiet = false, no_mcap = false, no_plot = false, in_process = false, pin_cpus = false,
       force = false, foxglove = false;
  int foxglove_port = 8765;
};

/// What `ffsr ctl` was asked.
struct CtlOptions {
  std::string verb;
  std::vector<std::string> args;
  std::string run, secure;
  double timeout_s = 5;
};





/// --pin-cpus: the plant alone on the first CPU the launcher may use, the controllers spread
/// over the others, and the orchestrator on the others at nice 19. The plant's physics then
/// keeps its core (and cache) to itself, and the orchestrator, which the plant needs only by the
/// end of its integration, never preempts a control law. Measured on 2 cores: see
/// docs/performance.md.
std::map<std::string, Placement> pinned_placement(const Scenario& scenario) {
  cpu_set_t set;
  CPU_ZERO(&set);
  std::vector<int> cpus;
  if (sched_getaffinity(0, sizeof set, &set) == 0)
    for (int c = 0; c < CPU_SETSIZE; ++c)
      if (CPU_ISSET(c, &set)) cpus.push_back(c);
  if (cpus.size() < 2) {
    std::cerr << "ffsr: --pin-cpus needs 2 CPUs, this process may use " << cpus.size() << "; not pinning\n";
    return {};
  }
  const std::vector<int> rest(cpus.begin() + 1, cpus.end());
  std::map<std::string, Placement> p;
  p[kPlantId] = Placement{{cpus[0]}, 0};
  p[kOrchestratorId] = Placement{rest, 19};
  for (size_t i = 0; i < scenario.controllers.size(); ++i)
    p[scenario.controllers[i].id] = Placement{{rest[i % rest.size()]}, 0};
  return p;
}



/// Tells the orchestrator at once when a child of the run dies or stops: a ControlRequest
/// `lost PARTICIPANT KIND DETAIL` with the run's token. The orchestrator names it and applies
/// its policy within a launcher loop and a DDS hop of the signal, whatever the step timeout.
class ChildNotices {
 public:
  ChildNotices(wire::Domain& domain, std::string out) : domain_(domain), requests_(domain), out_(std::move(out)) {}

  void add(const std::string& participant, const std::string& kind, const std::string& detail) {
    pending_.push_back({participant, kind, detail});
    send();
  }

  /// Sends what is pending once the orchestrator's token is there and its reader matched.
  void send() {
    if (pending_.empty()) return;
    if (token_.empty()) {
      try {
        token_ = read_control_token(out_);
      } catch (const std::exception&) {
        return;  // not written yet
      }
    }
    const auto readers = requests_.matched_reader_ids();
    if (token_.empty() || std::find(readers.begin(), readers.end(), kOrchestratorId) == readers.end()) return;
    for (const auto& args : pending_)
      requests_.write(wire::ControlRequestMsg{domain_.run_id(), domain_.participant_id() + "_" + std::to_string(++sent_), "lost",
                                              args, token_});
    pending_.clear();
  }

 private:
  wire::Domain& domain_;
  wire::Writer<wire::ControlRequestMsg> requests_;
  std::string out_, token_;
  std::vector<std::vector<std::string>> pending_;
  long sent_ = 0;
};


/// `ffsr run`'s exit status for a summary's end_reason.
int exit_status_of(const std::string& end_reason) {
  if (end_reason == "completed") return 0;
  if (end_reason == "fault") return 2;
  if (end_reason == "stopped") return 3;
  return 1;
}

/// A process's own last words (its main's "ffsr-plant: what went wrong" line), if its log has them.
std::string last_error_of(const std::string& log_path) {
  std::ifstream in(log_path);
  std::string line, last;
  while (std::getline(in, line)) {
    const size_t colon = line.find(": ");
    if (line.rfind("ffsr-", 0) == 0 && colon != std::string::npos && line.find(' ') > colon) last = line.substr(colon + 2);
  }
  return last;
}

/// Sends `sig` to every running child, then waits up to `wait_s` for them to exit.
void signal_all(std::vector<Child>& children, int sig, double wait_s) {
  for (auto& c : children)
    if (c.running) kill(c.pid, sig);
  const double until = wall_seconds() + wait_s;
  while (wall_seconds() < until) {
    reap(children);
    bool any = false;
    for (auto& c : children) any = any || c.running;
    if (!any) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

/// One run per run id: a live run's participants have announced themselves (transient-local),
/// so a newcomer to its partition hears them within a discovery round trip. Listening this long
/// before starting anything leaves the live run undisturbed. Once one is heard, it listens on
/// until kLiveRunListen_s has passed with no new one (at most kLiveRunListenMax_s), so that the
/// refusal names them all also on a busy machine; with none heard it costs kLiveRunListen_s.
constexpr double kLiveRunListen_s = 0.5;
constexpr double kLiveRunListenMax_s = 3.0;

void refuse_if_live(wire::Domain& domain) {
  wire::Reader<wire::AnnouncementMsg> announcements(domain);
  wire::Reader<wire::RunStatusMsg> status(domain);
  std::map<std::string, std::string> live;  // participant id -> "pid P on HOST"
  bool ended = false;
  const double started = wall_seconds();
  double until = started + kLiveRunListen_s;
  while (wall_seconds() < until) {
    const size_t heard = live.size();
    for (const auto& a : announcements.take())
      if (a.run_id == domain.run_id()) live[a.participant_id] = "pid " + std::to_string(a.pid) + " on " + a.host;
    std::vector<wire::Sender> from;
    const auto statuses = status.take(&from);
    for (size_t i = 0; i < statuses.size(); ++i) {
      if (statuses[i].run_id != domain.run_id()) continue;
      ended = statuses[i].mode == "ended";
      live[kOrchestratorId] = "pid " + std::to_string(from[i].pid) + " on " + from[i].host;
    }
    if (live.size() > heard) until = std::min(started + kLiveRunListenMax_s, wall_seconds() + kLiveRunListen_s);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (live.empty() || ended) return;
  std::string who;
  for (const auto& [id, where] : live) who += (who.empty() ? "" : ", ") + id + " (" + where + ")";
  throw std::runtime_error("run " + domain.run_id() + " is already live: " + who +
                           "; not starting a second run with that id (pick another --run-id)");
}

int cmd_validate(const std::string& path) {
  const Scenario s = load_scenario(path);
  check_controllers(s);
  std::cout << "ok: " << path << ": scenario \"" << s.name << "\", " << s.robot.links.size() << " joints, "
            << s.robot.wheels.size() << " wheels, " << s.controllers.size() << " controllers, " << s.phases.size()
            << " phases\n";
  return 0;
}

// overview.png of a finished run, drawn by ffsr-overview (scripts/overview_plot.py, beside
// this program). A run never fails for want of a picture: a missing python3 or matplotlib, or
// a plot that fails, is said in one line (details in logs/overview.log) and the exit status
// stays the run's.
void plot_overview(const std::string& out, bool quiet) {
  const std::string exe = self_dir() + "/ffsr-overview", log = out + "/logs/overview.log";
  const HelperRun r = run_helper(exe, {out}, log, 120);
  if (!r.missing.empty()) {
    std::cerr << "ffsr: no overview.png: " << r.missing << "\n";
    return;
  }
  if (r.ok()) {
    if (!quiet) std::cout << "  overview " << out << "/overview.png\n";
    return;
  }
  std::string why = describe_exit(r.status);
  std::ifstream in(log);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) why = line;  // the last line says what went wrong
  std::cerr << "ffsr: no overview.png (" << why << "; " << log << ")\n";
}

// What a channel does, for people: the design card's roles.
std::string channel_role(const std::string& channel) {
  if (channel == "wheels") return "attitude (wheels)";
  if (channel == "joints") return "arm (joints)";
  if (channel == kJointForceChannel) return "force (joint_force)";
  if (channel == kMagnetorquerChannel) return "momentum unloading (magnetorquers)";
  return channel;
}

/// Prints the run's summary.json; returns the exit status its end_reason gives (`code`, or 1,
/// if there is no summary to read).
int print_summary(const std::string& out, int code, const std::string& why_missing) {
  const std::string path = out + "/summary.json";
  std::ifstream in(path);
  if (!in) {
    std::cerr << "ffsr: the orchestrator left no summary (" << why_missing << "); see " << out
              << "/logs/orchestrator.log\n";
    return code ? code : 1;
  }
  const nlohmann::json s = nlohmann::json::parse(in, nullptr, false);
  if (!s.is_object()) {
    std::cerr << "ffsr: " << path << " is not a JSON object (" << why_missing << "); see " << out << "/logs/orchestrator.log\n";
    return code ? code : 1;
  }
  char timing[160];
  std::snprintf(timing, sizeof timing, "  steps %lld, simulated %.6g s in %.2f s wall (real-time factor %.3g)\n",
                s["steps"].get<long long>(), s["sim_time_s"].get<double>(), s["wall_time_s"].get<double>(),
                s["real_time_factor"].get<double>());
  std::cout << "ffsr: " << s["end_reason"].get<std::string>() << " (" << s["end_detail"].get<std::string>() << ")\n"
            << timing;
  const double dt = s["dt_s"].get<double>();
  for (const auto& p : s["phases"]) {
    char span[96];
    std::snprintf(span, sizeof span, "steps %lld-%lld (t %.3f-%.3f s)", p["first_step"].get<long long>(),
                  p["last_step"].get<long long>(), p["first_step"].get<double>() * dt, p["last_step"].get<double>() * dt);
    std::cout << "  phase " << p["name"].get<std::string>() << ": " << span << ", ended by "
              << p.value("ended_by", std::string("?")) << "\n";
  }
  std::map<std::string, std::string> driven;  // channel -> "who steps a-b, ..."
  for (const auto& a : s["assignments"]) {
    std::string& line = driven[a["channel"].get<std::string>()];
    line += (line.empty() ? "" : ", ") + a["controller"].get<std::string>() + " " + std::to_string(a["first_step"].get<long long>()) +
            "-" + std::to_string(a["last_step"].get<long long>());
  }
  for (const auto& [channel, line] : driven) std::cout << "  " << channel_role(channel) << ": " << line << "\n";
  for (const auto& f : s["faults"])
    std::cout << "  fault: " << f["participant"].get<std::string>() << " " << f["kind"].get<std::string>() << " at step "
              << f["step"] << " -> " << f["policy"].get<std::string>() << "\n";
  std::cout << "  state_log_sha256 " << s["state_log_sha256"].get<std::string>() << "\n  results in " << out << "\n";
  return exit_status_of(s["end_reason"].get<std::string>());
}

/// The orchestrator ended without a summary (it died, or gave up before it could write one):
/// summary.json from what the results folder holds, in the space the orchestrator reserved.
void write_summary_of_dead_orchestrator(const std::string& out, const Scenario& scenario, const std::string& scenario_path,
                                        const std::string& run_id, const std::vector<Child>& children,
                                        const wire::RunStatusMsg& last, const std::string& how, bool killed, double noticed_unix_s) {
  RunSummary run;  // the end comes from the folder
  run.run_id = run_id;
  run.scenario_name = scenario.name;
  run.scenario_file = scenario_path;
  run.dt_s = scenario.dt_s;
  run.wall_time_s = last.wall_time_s;  // the orchestrator's last status
  for (const auto& c : children) {
    const ControllerSpec* spec = scenario.find_controller(c.name);
    run.participants[c.name] = {{"role", c.name == kOrchestratorId || c.name == kPlantId ? c.name : "controller"},
                                {"type", spec ? spec->type : ""}, {"pid", c.pid}, {"host", hostname()}};
  }
  nlohmann::json s = summary_of_dead_orchestrator(out, run, how, killed);
  s["metrics"] = evaluate_metrics(scenario.metrics, out + "/state.csv", scenario.dt_s);  // its rows cut to whole lines
  if (killed && s.contains("faults") && !s["faults"].empty())
    s["faults"].back()["unix_time_s"] = noticed_unix_s;  // when this launcher saw it end
  for (const auto& c : s["partial_lines_cut"])
    std::cerr << "ffsr: " << out << "/" << c["file"].get<std::string>() << " ended in a partial row: cut "
              << c["bytes"] << " bytes back to its last whole row\n";
  write_file_atomically(out + "/summary.json", s.dump(2) + "\n");
}

/// The results folder `out` for a new run: created, or, if it exists and is not empty, refused
/// unless `force`, which clears it first, and only if it is a results folder (it has run.json or
/// summary.json): --force never empties a folder that is not one.
void prepare_results_folder(const std::string& out, bool force) {
  if (folder_is_empty(out)) return make_dirs(out + "/logs");
  const bool results = access((out + "/run.json").c_str(), F_OK) == 0 || access((out + "/summary.json").c_str(), F_OK) == 0;
  if (!force)
    throw UsageError("--out " + out + ": the folder exists and is not empty" +
                     (results ? " (an earlier run's results); --force clears it first" : "; pick another --out"));
  if (!results) throw UsageError("--out " + out + ": not a results folder (no run.json or summary.json); --force clears only a results folder");
  clear_folder(out);
  make_dirs(out + "/logs");
}

int cmd_run(const RunOptions& o) {
  const std::string& scenario_path = o.scenario;
  // Everything is validated before any process starts.
  const Scenario scenario = load_scenario(scenario_path);
  check_controllers(scenario);

  const std::string run_id = o.run_id.empty() ? "r" + timestamp() + "_" + std::to_string(getpid()) : o.run_id;
  if (!valid_run_id(run_id)) throw UsageError("--run-id: expected [A-Za-z0-9_]+, got " + run_id);
  const std::string out = o.out.empty() ? "results/" + scenario.name + "_" + timestamp() : o.out;
  if (o.in_process && (o.paused || o.debug || o.pin_cpus || o.foxglove))
    throw UsageError("--in-process takes none of --paused, --debug, --pin-cpus, --foxglove");
  if (!std::getenv("CYCLONEDDS_URI")) setenv("CYCLONEDDS_URI", ("file://" + wire::default_dds_config_path()).c_str(), 1);
  if (!o.secure.empty()) {
    if (o.in_process) throw UsageError("--in-process uses no middleware: --secure does not apply");
    wire::use_security(o.secure, "launcher");
  }
  std::optional<wire::Domain> domain;  // the launcher's own participant: the check below, then the run's status
  if (!o.in_process) {
    domain.emplace(scenario.runtime.domain_id, run_id, "launcher_" + std::to_string(getpid()), scenario.runtime.liveliness_lease_s, wire::discovery_from_name(scenario.runtime.discovery));
    // An id this launcher made (its time and pid) cannot be live: only a given one is checked.
    if (!o.run_id.empty()) refuse_if_live(*domain);
  }
  prepare_results_folder(out, o.force);
  // The folder holds what it takes to understand and repeat the run: the scenario as run, the
  // software version and the DDS configuration (run.json).
  copy_file(scenario_path, out + "/scenario.json");
  write_run_json(out, run_id, scenario.runtime.domain_id, scenario_path, wire::security_dir(), scenario.runtime.discovery);
  if (!o.in_process) {  // the run `ffsr ctl` acts on, for this user
    remember_run(run_id, out);
    set_current_run(run_id);
  }
  const bool debug = o.debug, quiet = o.quiet;
  if (o.in_process) {  // one process, no middleware (sweeps)
    if (!quiet) std::cout << "ffsr: run " << run_id << " of " << scenario_path << " in one process -> " << out << "\n";
    const int code = print_summary(out, run_in_process(scenario, scenario_path, run_id, out, !o.no_mcap, quiet),
                                   "in-process run failed");
    if (!o.no_plot) plot_overview(out, quiet);
    return code;
  }
  const std::string bin = self_dir();
  const std::map<std::string, Placement> placement = o.pin_cpus ? pinned_placement(scenario) : std::map<std::string, Placement>{};
  std::vector<Child> children;
  auto start = [&](const std::string& name, const std::string& exe, std::vector<std::string> a) {
    if (debug) a.push_back("--debug");
    if (!o.log_level.empty()) a.insert(a.end(), {"--log-level", o.log_level});
    if (!wire::security_dir().empty()) a.insert(a.end(), {"--secure", wire::security_dir()});
    auto where = placement.find(name);
    children.push_back(Child{name, spawn(bin + "/" + exe, a, out + "/logs/" + name + ".log",
                                         where != placement.end() ? where->second : Placement{}),
                             true, 0});
  };
  std::vector<std::string> orch_args = {"--scenario", scenario_path, "--run-id", run_id, "--out", out};
  if (o.paused) orch_args.push_back("--paused");
  if (o.no_mcap) orch_args.push_back("--no-mcap");
  start("orchestrator", "ffsr-orchestrator", orch_args);
  start("plant", "ffsr-plant", {"--scenario", scenario_path, "--run-id", run_id});
  for (const auto& c : scenario.controllers)
    start(c.id, "ffsr-controller", {"--scenario", scenario_path, "--id", c.id, "--run-id", run_id});

  // --foxglove: the bridge, an observer beside the run (never one of its participants).
  pid_t bridge_pid = -1;
  if (o.foxglove) {
    bridge_pid = spawn(bin + "/ffsr-bridge", {"--run", out, "--port", std::to_string(o.foxglove_port)}, out + "/logs/bridge.log",
                       Placement{});
    if (!quiet) std::cout << "ffsr: Foxglove: open ws://127.0.0.1:" << o.foxglove_port << " (logs/bridge.log)\n";
  }

  install_stop_handlers();
  const bool tty = isatty(1);
  if (!quiet)
    std::cout << "ffsr: run " << run_id << " of " << scenario_path << " -> " << out << " (" << children.size()
              << " processes; ffsr ctl ... acts on it)\n" << std::flush;
  domain->trust_first_only({kOrchestratorId});
  wire::Reader<wire::RunStatusMsg> status(*domain, wire::Delivery::BestEffort);
  ChildNotices notices(*domain, out);
  std::map<std::string, bool> noticed_stopped;
  wire::RunStatusMsg last;
  double last_print = 0;
  std::string shown_phase;
  std::map<std::string, bool> reported;
  std::set<std::string> told;  // the reasons printed so far
  bool stopping = false;
  double orchestrator_ended_unix_s = 0;
  while (true) {
    reap(children);
    for (const auto& s : status.take()) last = s;
    for (const auto& c : children) {
      // The plant leaves on the stop grant, while a completed run may still be draining.
      if (c.name == kOrchestratorId || last.mode == "ended" || last.mode == "draining") continue;
      if (!c.running && !reported[c.name]) {
        reported[c.name] = true;
        // Its own last words, if it had any (a participant index it could not have, a bad argument).
        // Said once: processes that all fail alike (no participant index left) make one line.
        std::string how = describe_exit(c.status), why;
        if (WIFEXITED(c.status) && WEXITSTATUS(c.status) != 0) why = last_error_of(out + "/logs/" + c.name + ".log");
        if (!why.empty()) how += ": " + why;
        if (why.empty() || told.insert(why).second)
          std::cerr << "\nffsr: process " << c.name << " (pid " << c.pid << ") ended: " << how << "\n";
        notices.add(c.name, "died", "process " + std::to_string(c.pid) + " " + how);
      }
      if (c.running && c.stopped != noticed_stopped[c.name]) {
        noticed_stopped[c.name] = c.stopped;
        if (!c.stopped) continue;  // continued: the orchestrator has judged it already
        const char* sig = sigabbrev_np(c.stop_signal);
        const std::string how = "process " + std::to_string(c.pid) + " stopped by signal " + std::to_string(c.stop_signal) +
                                (sig ? std::string(" (SIG") + sig + ")" : "");
        std::cerr << "\nffsr: process " << c.name << " (pid " << c.pid << ") " << how.substr(how.find("stopped")) << "\n";
        notices.add(c.name, "stopped", how);
      }
    }
    notices.send();
    if (!children[0].running) {  // it has written the summary, or it died
      orchestrator_ended_unix_s = unix_seconds();
      break;
    }
    if (g_stop_requested && !stopping) {
      stopping = true;
      std::cerr << "\nffsr: stopping (Ctrl-C): the orchestrator writes the summary\n";
      kill(children[0].pid, SIGTERM);
    }
    const double now = wall_seconds();
    if (!quiet && !last.phase.empty() && last.phase != shown_phase) {
      // A new phase: one lasting line that names who drives each channel.
      shown_phase = last.phase;
      std::string who;
      for (const auto& a : last.assignment)
        if (channel_width(scenario.robot, a.channel) > 0)  // not a channel this spacecraft lacks
          who += (who.empty() ? "" : ", ") + channel_role(a.channel) + " <- " + a.active;
      std::cout << (tty ? "\r\033[K" : "") << "ffsr: phase " << last.phase << ": " << who << "\n" << std::flush;
    }
    if (!quiet && now - last_print > (tty ? 0.2 : 2.0) && !last.mode.empty()) {
      last_print = now;
      const double rtf = last.wall_time_s > 0 ? last.sim_time_s / last.wall_time_s : 0;
      char head[160];
      std::snprintf(head, sizeof head, "%s  step %lld  t %.3f s  %s  rtf %.2f", last.phase.c_str(),
                    static_cast<long long>(last.step), last.sim_time_s, last.mode.c_str(), rtf);
      std::string line = head;
      if (!last.guard.empty() && last.mode != "ended") line += "  " + last.guard;
      if (tty) {
        winsize ws{};
        const size_t width = ioctl(1, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 0 ? ws.ws_col : 120;
        if (line.size() >= width) line.resize(width - 1);  // one line, so that \r rewrites it
        std::cout << "\r\033[K" << line << std::flush;
      } else {
        std::cout << line << "\n" << std::flush;
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (tty && !quiet) std::cout << "\n";
  for (const auto& c : children)
    if (c.running && c.stopped) kill(c.pid, SIGCONT);  // a stopped process can neither leave nor end on SIGTERM
  struct stat summary_stat {};
  const bool no_summary = stat((out + "/summary.json").c_str(), &summary_stat) != 0;
  const bool killed = WIFSIGNALED(children[0].status);
  std::string how = describe_exit(children[0].status);
  if (no_summary) {
    const std::string why = killed ? "" : last_error_of(out + "/logs/orchestrator.log");
    if (!why.empty()) how += ": " + why;
    if (why.empty() || !told.count(why))
      std::cerr << "ffsr: the orchestrator (pid " << children[0].pid << ") " << (killed ? "died" : "ended") << " (" << how
                << ") without a summary; stopping the other processes\n";
  } else {
    std::vector<bool> was_running;
    for (const auto& c : children) was_running.push_back(c.running);
    signal_all(children, 0, 3.0);  // they leave by themselves on the stop grant
    // One that died by a signal meanwhile crashed on its own way out: the results are whole
    // (the orchestrator wrote them), but the crash is a bug to name.
    for (size_t i = 1; i < children.size(); ++i)
      if (const Child& c = children[i]; was_running[i] && !c.running && WIFSIGNALED(c.status))
        std::cerr << "ffsr: process " << c.name << " (pid " << c.pid << ") died at the end of the run (" << describe_exit(c.status)
                  << "); the results are complete, its log is " << out << "/logs/" << c.name << ".log\n";
  }
  signal_all(children, SIGTERM, 2.0);  // at once if no stop grant came
  signal_all(children, SIGKILL, 1.0);
  if (no_summary) {
    try {
      write_summary_of_dead_orchestrator(out, scenario, scenario_path, run_id, children, last, how, killed,
                                         orchestrator_ended_unix_s);
    } catch (const std::exception& e) {
      std::cerr << "ffsr: no summary written for the orchestrator: " << e.what() << "\n";
      return exit_status_of(killed ? "fault" : "error");
    }
  }
  if (bridge_pid > 0) {  // it leaves by itself at the run's end; a little grace, then SIGTERM
    wait_for(bridge_pid, 5, nullptr, SIGTERM, 20);
  }
  int code = WIFEXITED(children[0].status) ? WEXITSTATUS(children[0].status) : 1;
  code = print_summary(out, code, how);
  if (!o.no_plot && !g_stop_requested) plot_overview(out, quiet);
  return code;
}

int cmd_keys(const std::string& keys_dir, const std::string& scenario_path) {
  const Scenario scenario = load_scenario(scenario_path);
  make_security_keys(keys_dir, scenario);
  std::string who;
  for (const auto& g : security_grants(scenario)) who += (who.empty() ? "" : ", ") + g.identity;
  std::cout << "ffsr: keys for scenario \"" << scenario.name << "\" (domain " << scenario.runtime.domain_id << ") in " << keys_dir
            << ": CA ca.pem, identities " << who << ", governance.p7s, permissions.p7s\n"
            << "  run with: ffsr run " << scenario_path << " --secure " << keys_dir << "\n";
  return 0;
}

int cmd_ctl(const CtlOptions& o) {
  const std::string verb = o.verb == "run-to" ? "run_to" : o.verb;
  const std::vector<std::string>& rest = o.args;
  const double timeout = o.timeout_s;
  const double until = wall_seconds() + timeout;
  // The run, its domain and its DDS configuration come from its own folder; so does the token,
  // which only the user who started it can read.
  const std::string folder = find_run_folder(!o.run.empty() ? o.run : std::getenv("FFSR_RUN_ID") ? std::getenv("FFSR_RUN_ID") : "");
  nlohmann::json run = nlohmann::json::parse(std::ifstream(folder + "/run.json"), nullptr, false);
  if (run.is_discarded() || !run.contains("run_id") || !run.contains("domain_id"))
    throw std::runtime_error(folder + "/run.json: missing or unreadable (run_id, domain_id expected)");
  const std::string run_id = run["run_id"].get<std::string>();
  if (!std::getenv("CYCLONEDDS_URI")) setenv("CYCLONEDDS_URI", run_dds_uri(folder, run).c_str(), 1);
  while (access((folder + "/control_token").c_str(), F_OK) != 0 && wall_seconds() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the orchestrator writes it as it starts
  const std::string token = read_control_token(folder);
  const std::string secure = !o.secure.empty() ? o.secure : run.value("secure", "");  // a --secure run's keys
  if (!secure.empty()) wire::use_security(secure, "ctl");
  wire::Domain domain(run["domain_id"].get<int>(), run_id, "ctl_" + std::to_string(getpid()), 0.5,
                      wire::discovery_from_name(run.value("discovery", "run")));
  domain.trust_first_only({kOrchestratorId});
  wire::Writer<wire::ControlRequestMsg> requests(domain);
  wire::Reader<wire::ControlReplyMsg> replies(domain);
  auto has = [](const std::vector<std::string>& v, const std::string& x) { return std::find(v.begin(), v.end(), x) != v.end(); };
  while (!(has(requests.matched_reader_ids(), kOrchestratorId) && has(replies.matched_writer_ids(), kOrchestratorId))) {
    if (wall_seconds() > until) throw std::runtime_error("no orchestrator of run " + run_id + " answered within " + std::to_string(timeout) + " s");
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const std::string request_id = std::to_string(getpid()) + "_" + std::to_string(static_cast<long long>(wall_seconds() * 1e6));
  requests.write(wire::ControlRequestMsg{run_id, request_id, verb, rest, token});
  while (wall_seconds() < until + timeout) {
    for (const auto& r : replies.take())
      if (r.request_id == request_id && r.run_id == run_id) {
        (r.ok ? std::cout : std::cerr) << "run " << r.run_id << ": " << r.message << "\n";
        return r.ok ? 0 : 1;
      }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  throw std::runtime_error("the orchestrator of run " + run_id + " did not reply");
}

}  // namespace
}  // namespace ffsr

namespace ffsr {
namespace {

/// The edit distance of two words (for "did you mean").
size_t distance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

/// " (did you mean --out?)" for an unknown option close to one the verb has, else "".
std::string suggestion(const CLI::App& verb, const std::string& given) {
  std::string best;
  size_t best_d = 3;  // at most two edits away
  std::string word = given.substr(0, given.find('='));
  for (const CLI::Option* opt : verb.get_options()) {
    for (const std::string& name : opt->get_lnames()) {
      const size_t d = distance(word, "--" + name);
      if (d < best_d) best_d = d, best = "--" + name;
    }
  }
  return best.empty() ? "" : " (did you mean " + best + "?)";
}

/// A validator for a whole number >= lo: "expected a whole number >= 1, got 1.5".
CLI::Validator whole_at_least(long lo) {
  return CLI::Validator(
      [lo](std::string& v) -> std::string {
        char* end = nullptr;
        errno = 0;
        const long x = std::strtol(v.c_str(), &end, 10);
        if (v.empty() || *end != 0 || errno != 0 || x < lo) return "expected a whole number >= " + std::to_string(lo) + ", got " + v;
        return "";
      },
      "INT>=" + std::to_string(lo));
}

/// A validator for a finite number >= lo.
CLI::Validator number_at_least(double lo, const std::string& what) {
  return CLI::Validator(
      [lo, what](std::string& v) -> std::string {
        char* end = nullptr;
        const double x = std::strtod(v.c_str(), &end);
        if (v.empty() || *end != 0 || !std::isfinite(x) || x < lo) return "expected " + what + ", got " + v;
        return "";
      },
      what);
}

/// "ffsr ctl step" for a verb.
std::string verb_path(const CLI::App* at) {
  std::string path;
  for (; at; at = at->get_parent()) path = at->get_name() + (path.empty() ? "" : " " + path);
  return path;
}

/// The deepest verb the parse reached, for its help line and its options.
const CLI::App* deepest(const CLI::App& app) {
  const CLI::App* at = &app;
  for (bool deeper = true; deeper;) {
    deeper = false;
    for (const CLI::App* sub : at->get_subcommands()) {
      at = sub;
      deeper = true;
      break;
    }
  }
  return at;
}

/// Replaces this process by a tool beside it (ffsr-bridge, ffsr-echo), with these arguments.
int exec_tool(const std::string& tool, const std::vector<std::string>& args) {
  const std::string exe = self_dir() + "/" + tool;
  std::vector<char*> argv{const_cast<char*>(exe.c_str())};
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  execv(exe.c_str(), argv.data());
  throw std::runtime_error("cannot start " + exe + ": " + std::strerror(errno));
}

int main_(int argc, char** argv) {
  CLI::App app{"ffsr: run and control ffsr-cosim runs (a free-flying space robot: plant, controllers and\n"
               "orchestrator as separate processes over Cyclone DDS).\n"
               "Exit status: 0 completed, 1 error, 2 fault, 3 stopped, 64 a usage error.",
               "ffsr"};
  app.set_version_flag("--version", std::string("ffsr ") + software_version());
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "every verb's options");

  RunOptions ro;
  CLI::App* run = app.add_subcommand("run", "start every process of a scenario (localhost-only DDS), show progress, write the results folder");
  run->add_option("SCENARIO", ro.scenario, "the scenario file (configs/*.json)")->required();
  run->add_option("--out", ro.out, "the results folder (default results/NAME_TIME); an existing one is refused unless --force");
  run->add_flag("--force", ro.force, "clear an existing results folder given as --out first");
  run->add_option("--run-id", ro.run_id, "the run's id ([A-Za-z0-9_]+; default rTIME_PID)");
  run->add_option("--secure", ro.secure, "DDS Security with the keys of `ffsr keys init` (authenticated, encrypted, per-topic permissions)");
  run->add_flag("--paused", ro.paused, "start paused (ffsr ctl resume | step N | run-to T)");
  run->add_flag("--debug", ro.debug, "every process logs each step");
  run->add_flag("--quiet", ro.quiet, "no progress line");
  run->add_flag("--no-mcap", ro.no_mcap, "no run.mcap");
  run->add_flag("--no-plot", ro.no_plot, "no overview.png");
  run->add_flag("--in-process", ro.in_process, "plant, orchestrator and controllers in one process, no middleware (the same logs)");
  run->add_flag("--pin-cpus", ro.pin_cpus, "the plant alone on one CPU, the rest on the others (one run on a machine)");
  run->add_option("--log-level", ro.log_level, "spdlog's level in every process")->check(CLI::IsMember(log_levels()));
  run->add_flag("--foxglove", ro.foxglove, "serve the run live to Foxglove (ffsr bridge) on ws://127.0.0.1:PORT");
  run->add_option("--foxglove-port", ro.foxglove_port, "the port of --foxglove (default 8765)")->check(whole_at_least(1));

  CtlOptions co;
  CLI::App* ctl = app.add_subcommand("ctl", "act on a running run (default: the last one this user started)");
  ctl->require_subcommand(1);
  ctl->add_option("--run", co.run, "the run: its id or its results folder (default $FFSR_RUN_ID, else the last run)");
  ctl->add_option("--timeout", co.timeout_s, "seconds to wait for the orchestrator's answer")
      ->check(number_at_least(1e-3, "a number of seconds > 0"));
  ctl->add_option("--secure", co.secure, "keys folder (default: the run's, from its run.json)");
  long steps = 0;
  double until_s = 0;
  long at_step = -1;
  std::string channel, controller;
  for (const auto& [verb, what] : std::vector<std::pair<std::string, std::string>>{
           {"pause", "pause the run at the next step"}, {"resume", "resume a paused run"},
           {"stop", "end the run (the summary is written)"}, {"status", "the run's step, time, phase and assignment"}})
    ctl->add_subcommand(verb, what)->fallthrough();
  CLI::App* step = ctl->add_subcommand("step", "run N steps, then pause")->fallthrough();
  step->add_option("N", steps, "steps (a whole number >= 1)")->required()->check(whole_at_least(1));
  CLI::App* run_to = ctl->add_subcommand("run-to", "run until simulated time T, then pause")->fallthrough();
  run_to->add_option("T_S", until_s, "simulated time, s (>= 0)")->required()->check(number_at_least(0, "a time >= 0 s"));
  CLI::App* assign = ctl->add_subcommand("assign", "hand a channel to a controller (a live swap)")->fallthrough();
  assign->add_option("CHANNEL", channel, "wheels, joints, joint_force or magnetorquers")->required();
  assign->add_option("CONTROLLER_ID", controller, "a controller of the scenario")->required();
  assign->add_option("--at-step", at_step, "at this step (default: the next)")->check(whole_at_least(0));
  for (const char* verb : {"shadow", "unshadow"}) {
    CLI::App* v = ctl->add_subcommand(verb, std::string(verb == std::string("shadow") ? "run" : "stop running") +
                                                " a controller in shadow on a channel (its commands recorded, never applied)")
                      ->fallthrough();
    v->add_option("CHANNEL", channel, "the channel")->required();
    v->add_option("CONTROLLER_ID", controller, "a controller of the scenario")->required();
  }

  std::string keys_dir, keys_scenario;
  CLI::App* keys = app.add_subcommand("keys", "DDS Security keys for --secure runs");
  keys->require_subcommand(1);
  CLI::App* init = keys->add_subcommand("init", "a CA, an identity per participant (and launcher, ctl, observer), signed governance and permissions (needs openssl)");
  init->add_option("KEYS_DIR", keys_dir, "the folder to write")->required();
  init->add_option("--scenario", keys_scenario, "the scenario the keys are for")->required();

  // The observers: separate programs beside this one, run with what was given.
  std::vector<std::string> tool_args;
  std::string observe_run;
  CLI::App* bridge = app.add_subcommand("bridge", "serve a running run live over the Foxglove WebSocket protocol (an observer)");
  bridge->add_option("--run", observe_run, "the run: its id or its results folder (default: the last one)");
  bridge->add_option("--port", tool_args, "the WebSocket port (default 8765; 0: a free one)")->check(whole_at_least(0))->expected(1);
  bridge->allow_extras();  // --host, --queue-bytes, --viz-hz ...: ffsr-bridge --help
  std::string topic;
  CLI::App* echo = app.add_subcommand("echo", "print a running run's topic as JSON lines or a table, like ros2 topic echo (an observer)");
  echo->add_option("TOPIC", topic, "state, commands, diagnostics or events")
      ->required()
      ->check(CLI::IsMember({"state", "commands", "diagnostics", "events"}));
  echo->add_option("--run", observe_run, "the run: its id or its results folder (default: the last one)");
  echo->allow_extras();  // --fields, --format, --count, --controller: ffsr-echo --help

  SweepOptions so;
  CLI::App* sweep = app.add_subcommand("sweep", "run a sweep's variants (grids, seeded random draws) on local cores or Slurm; sweep.csv, sweep.json, plots");
  sweep->add_option("SWEEP", so.file, "the sweep file (configs/sweeps/*.json)")->required();
  sweep->add_option("--out", so.out, "the sweep folder")->required();
  sweep->add_option("--jobs", so.jobs, "variants at once (default: one per CPU)")->check(whole_at_least(1));
  sweep->add_flag("--resume", so.resume, "run only the variants the folder has no record of");
  sweep->add_flag("--force", so.force, "replace the sweep folder given as --out");
  sweep->add_flag("--multi-process", so.multi_process, "each variant as separate processes over DDS (default: --in-process)");
  sweep->add_option("--run-timeout", so.run_timeout_s, "stop a variant after this many seconds of wall time (recorded as timeout)")
      ->check(number_at_least(0, "a time >= 0 s"));
  sweep->add_flag("--mcap", so.mcap, "keep each variant's run.mcap (default: none, to save space)");
  sweep->add_flag("--quiet", so.quiet, "no progress line");
  sweep->add_flag("--no-plot", so.no_plot, "no plots/");
  sweep->add_flag("--slurm", so.slurm, "one sbatch --array job on a Slurm cluster (the sweep folder must be shared with the nodes)");
  sweep->add_option("--partition", so.partition, "--slurm: the partition");
  sweep->add_option("--max-parallel", so.max_parallel, "--slurm: at most K tasks at once")->check(whole_at_least(1));
  sweep->add_option("--block", so.block, "--slurm: variants per task (default: one, or as few as keep 1000 tasks)")->check(whole_at_least(1));
  sweep->add_option("--task-prefix", so.task_prefix, "--slurm: a command each task runs ffsr through (e.g. a container runner)");
  std::string task_dir;
  int64_t task_index = 0;
  CLI::App* sweep_task = app.add_subcommand("sweep-task", "one task of a --slurm sweep (run by sbatch)")->group("");
  sweep_task->add_option("DIR", task_dir, "the sweep folder")->required();
  sweep_task->add_option("TASK", task_index, "the array task id")->required()->check(whole_at_least(0));

  std::string validate_path;
  CLI::App* validate = app.add_subcommand("validate", "check a scenario file and its controllers");
  validate->add_option("SCENARIO", validate_path, "the scenario file")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    const CLI::App* at = deepest(app);
    std::string hint, what = e.what();
    if (dynamic_cast<const CLI::ExtrasError*>(&e))
      for (const std::string& extra : at->remaining())
        if (extra.rfind("--", 0) == 0) hint += suggestion(*at, extra);
    const std::vector<std::string> left = at->remaining();
    if (!at->get_subcommands({}).empty() && !left.empty() && left.front().rfind("-", 0) != 0) {
      std::string verbs;  // a word where a verb goes: name them
      for (const CLI::App* sub : at->get_subcommands({})) verbs += (verbs.empty() ? "" : ", ") + sub->get_name();
      what = "unknown verb " + left.front() + " (one of " + verbs + ")";
    }
    std::cerr << "ffsr: " << what << hint << "\n"
              << "  see: " << verb_path(at) << " --help\n";
    return kUsageError;
  }

  if (run->parsed()) {
    if (!ro.log_level.empty()) spdlog::set_level(spdlog::level::from_str(ro.log_level));
    return cmd_run(ro);
  }
  if (ctl->parsed()) {
    const CLI::App* verb = ctl->get_subcommands().front();
    co.verb = verb->get_name();
    if (verb == step) co.args = {std::to_string(steps)};
    if (verb == run_to) {
      char t[32];
      std::snprintf(t, sizeof t, "%.17g", until_s);
      co.args = {t};
    }
    if (verb == assign || verb->get_name() == "shadow" || verb->get_name() == "unshadow") co.args = {channel, controller};
    if (verb == assign && at_step >= 0) co.args.push_back(std::to_string(at_step));
    return cmd_ctl(co);
  }
  if (keys->parsed()) return cmd_keys(keys_dir, keys_scenario);
  if (sweep->parsed()) {
    if (!so.slurm && (!so.partition.empty() || so.max_parallel > 0 || so.block > 0 || !so.task_prefix.empty()))
      throw UsageError("--partition, --max-parallel, --block and --task-prefix go with --slurm");
    if (so.slurm && so.jobs > 0) throw UsageError("--jobs is for local sweeps; with --slurm, --max-parallel");
    return cmd_sweep(so);
  }
  if (sweep_task->parsed()) return cmd_sweep_task(task_dir, task_index);
  if (bridge->parsed() || echo->parsed()) {
    std::vector<std::string> a;
    if (echo->parsed()) a.push_back(topic);
    if (!observe_run.empty()) a.insert(a.end(), {"--run", observe_run});
    if (bridge->parsed() && !tool_args.empty()) a.insert(a.end(), {"--port", tool_args.front()});
    for (const std::string& x : (bridge->parsed() ? bridge : echo)->remaining()) a.push_back(x);
    return exec_tool(bridge->parsed() ? "ffsr-bridge" : "ffsr-echo", a);
  }
  return cmd_validate(validate_path);
}

}  // namespace
}  // namespace ffsr

int main(int argc, char** argv) {
  ffsr::keep_freed_memory();
  try {
    return ffsr::main_(argc, argv);
  } catch (const ffsr::UsageError& e) {
    std::cerr << "ffsr: " << e.what() << "\n  see: ffsr run --help\n";
    return ffsr::kUsageError;
  } catch (const std::exception& e) {
    std::cerr << "ffsr: " << e.what() << "\n";
    return 1;
  }
}

// A pure observer of a running run, shared by ffsr-bridge and ffsr-echo: it joins the run as
// `ffsr ctl` does (run.json: domain, DDS configuration, discovery tag, a --secure run's keys as
// identity `observer`), reads State, Command, Event and RunStatus best-effort (bounded reader
// queues: it can never back-pressure the loop), writes nothing, and tells when the run is over.
#pragma once

#include <condition_variable>
#include <functional>
#include <map>
#include <stdexcept>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ffsr/cli.hpp"
#include "ffsr/wire.hpp"

namespace ffsr::observe {

/// A bad argument (an unknown topic or field): exit status 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// A tool's main: --help prints `usage`; errors print "NAME: what" and exit 2 (UsageError) or 1.
int tool_main(int argc, char** argv, const std::string& name, const char* usage, const std::function<int(const Args&)>& body);

struct RunInfo {
  std::string folder, run_id, discovery;
  int domain_id = 0;
};

/// The run `run` names (a run id this user started, a results folder, or "" for this user's
/// current run); sets CYCLONEDDS_URI from run.json and, for a --secure run, the `observer`
/// identity. Throws a one-line error.
RunInfo find_run(const std::string& run);

/// state.csv's column names and units, from its header line (waits up to `timeout_s` for the
/// orchestrator to write it). Throws if it never comes.
void state_columns(const std::string& folder, double timeout_s, std::vector<std::string>& names,
                   std::vector<std::string>& units);

/// One State as the flat JSON object of its state.csv row (same names, same number text), plus
/// `t_s` (= `t`).
std::string state_json(const std::vector<std::string>& names, const wire::StateMsg& state);

/// The same for a state.csv row as text (its newline optional).
std::string row_json(const std::vector<std::string>& names, const std::string& row);
/// The state.csv rows (text, each with its newline) of steps [first, end) into `rows`: what a
/// late joiner missed of the live stream, from the run's own record. False while the recorder
/// has not written step end - 1 yet (it flushes every 0.2 s).
bool state_rows(const std::string& folder, int64_t first, int64_t end, std::vector<std::string>& rows);

/// The channel assignments of the recent States, by step: a command for step k answers State{k},
/// so its role comes from State{k}'s assignment, not from the latest State's (they differ at a
/// phase change or a swap).
class AssignmentHistory {
 public:
  void add(int64_t step, const wire::Assignment& assignment);
  /// State{step}'s assignment, or the last one before it; one older than every State kept (a
  /// late joiner's) takes the oldest kept. Empty before any State.
  const wire::Assignment& at(int64_t step) const;
  /// State{step}'s own, if it is kept.
  const wire::Assignment* exactly(int64_t step) const;

 private:
  static constexpr size_t kKept = 4096;
  std::map<int64_t, wire::Assignment> by_step_;
};

/// What a State's assignment says a controller's command is: "active", "shadow" or "unapplied".
std::string command_role(const wire::Assignment& assignment, const std::string& channel, const std::string& controller);
/// The commands of one CommandMsg, one object per channel: step, t_s, controller, role, channel, values.
std::vector<nlohmann::ordered_json> command_records(const wire::CommandMsg& c, const wire::Assignment& assignment);
/// Its diagnostics as a diagnostics_<id>.csv row: t, step, role, then each diagnostic by its
/// name without the unit; `units` gets the units, in the same order.
nlohmann::ordered_json diagnostics_record(const wire::CommandMsg& c, const wire::Assignment& assignment,
                                          std::vector<std::string>* units = nullptr);
/// A JSON schema of a flat object: each property's JSON type ("array": of numbers).
std::string object_schema_of(const std::string& title, const std::vector<std::pair<std::string, std::string>>& properties);
/// The fields of command_records().
const std::vector<std::pair<std::string, std::string>>& command_fields();

/// An Event as its events.jsonl object (kind, step, t_s, ...).
nlohmann::ordered_json event_record(const wire::EventMsg& e);

/// Step gaps of one stream: the steps missed between consecutive samples received.
struct GapCounter {
  int64_t last = -1;
  long received = 0, missed = 0;
  void add(int64_t step) {
    if (received > 0 && step > last + 1) missed += step - last - 1;
    if (received == 0 || step > last) last = step;
    ++received;
  }
};

class RunObserver {
 public:
  /// `idle_s`: the run counts as over once neither State nor RunStatus came for that long.
  RunObserver(const RunInfo& run, const std::string& participant_id, double idle_s);

  struct Batch {
    std::vector<wire::StateMsg> states;
    std::vector<wire::CommandMsg> commands;
    std::vector<wire::EventMsg> events;
  };
  /// Everything that arrived, waiting up to `timeout_s` for something.
  Batch wait(double timeout_s);
  /// True once the run ended (its end event, RunStatus mode ended, its orchestrator gone, or
  /// silence for idle_s) at least `grace_s` ago (samples still in flight arrive meanwhile).
  bool over(double grace_s) const;
  /// Why it is over ("" while it is not).
  const std::string& end_reason() const { return end_why_; }

 private:
  void wake();
  void end(const std::string& why);
  RunInfo run_;
  double idle_s_;
  wire::Domain domain_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool pending_ = false;
  double last_heard_s_ = 0, ended_at_s_ = 0;
  bool orchestrator_seen_ = false;
  std::string end_why_;
  // The readers last, so that they are destroyed first: their listeners (middleware threads)
  // use mu_ and cv_, and a reader's destruction waits for its listener.
  wire::Reader<wire::StateMsg> states_;
  wire::Reader<wire::CommandMsg> commands_;
  wire::Reader<wire::EventMsg> events_;
  wire::Reader<wire::RunStatusMsg> status_;
};

}  // namespace ffsr::observe

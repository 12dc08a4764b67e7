// The results folder of a run: state.csv (one row per step, `name {unit}` header),
// commands.csv, diagnostics_<controller>.csv, events.jsonl, summary.json, and run.mcap (the
// same state, commands, diagnostics and events as JSON messages in the MCAP robotics log
// format, for Foxglove, PlotJuggler or the mcap tools). Rows are flushed often, so a run that dies
// keeps its recording up to the last step.
//
// The recorder is an observer and must not slow the loop: the calls below only queue a
// copy; one low-priority thread formats, hashes and writes, in call order. Drain points
// (finish_state_log, write_summary, the destructor) wait for the queue to empty.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "ffsr/mcap_writer.hpp"
#include "ffsr/plant_state.hpp"
#include "ffsr/scenario.hpp"
#include "ffsr/sha256.hpp"
#include "ffsr/wire.hpp"

namespace ffsr {

/// The state.csv header for a robot: `t {s}` first, every field with its unit.
std::string state_csv_header(const RobotSpec& robot);
/// One state.csv row; doubles in their shortest round-trip form, so that the text
/// determines the values exactly.
std::string state_csv_row(const wire::StateMsg& state);

/// Consecutive steps under one name: a phase, or the controller applied on a channel.
struct StepSpan {
  std::string name;
  int64_t first = 0, last = 0;
  std::string ended_by;  // phases: the exit that ended it (the phase event's reason)
};
/// Step k under `name`: extends the last span, or starts one if the name changed.
void extend_span(std::vector<StepSpan>& spans, const std::string& name, int64_t k);
/// summary.json's `phases` array.
/// The last phase without an exit of its own ended with the run: `run_end` says how.
nlohmann::json summary_phases(const std::vector<StepSpan>& phases, const std::string& run_end);
/// summary.json's `assignments` array, from the spans of each channel.
nlohmann::json summary_assignments(const std::map<std::string, std::vector<StepSpan>>& by_channel);

/// What summary.json says about a run, in every run mode (lockstep or in one process).
struct RunSummary {
  std::string run_id, scenario_name, scenario_file, end_reason, end_detail;
  int64_t steps = 0;             // integrated
  int64_t states_recorded = 0;
  double dt_s = 0, wall_time_s = 0;
  const std::vector<StepSpan>* phases = nullptr;
  const std::map<std::string, std::vector<StepSpan>>* assignments = nullptr;
  nlohmann::json faults = nlohmann::json::array();
  long rejected_samples = 0;
  nlohmann::json participants = nlohmann::json::object();
};
/// summary.json, with `state_log_sha256` empty until the state log is closed.
nlohmann::json summary_json(const RunSummary& run);

class Recorder {
 public:
  Recorder(const std::string& dir, const Scenario& scenario, bool mcap = true);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  void state(const wire::StateMsg& state);
  /// role: "active" or "shadow".
  void command(const wire::CommandMsg& command, const std::string& role, double t_s);
  /// The command's diagnostics, one row in diagnostics_<controller>.csv (columns fixed by
  /// the first command of that controller).
  void diagnostics(const wire::CommandMsg& command, const std::string& role, double t_s);
  void event(const nlohmann::json& event);
  void flush();
  /// Waits until every queued row is written.
  void drain();
  /// Closes state.csv and returns its SHA-256.
  std::string finish_state_log();
  void write_summary(const nlohmann::json& summary);
  const std::string& dir() const { return dir_; }

 private:
  void post(std::function<void()> job);
  void work();
  void write_state(const wire::StateMsg& state);
  void write_command(const wire::CommandMsg& command, const std::string& role, double t_s);
  void write_diagnostics(const wire::CommandMsg& command, const std::string& role, double t_s);
  void flush_files();

  std::string dir_;
  std::FILE* state_ = nullptr;
  std::FILE* commands_ = nullptr;
  std::FILE* events_ = nullptr;
  struct DiagnosticsFile {
    std::FILE* file = nullptr;
    std::vector<std::string> names;    // the diagnostics' names, with their units
    std::vector<std::string> columns;  // every column's name without its unit (run.mcap keys)
    uint16_t mcap_channel = 0;
  };
  std::unique_ptr<McapWriter> mcap_;
  std::vector<std::string> state_names_;  // state.csv columns without their units
  uint16_t mcap_state_ = 0, mcap_commands_ = 0, mcap_events_ = 0;
  std::map<std::string, DiagnosticsFile> diagnostics_;
  Sha256 state_hash_;
  std::string digest_;
  size_t width_joints_ = 0, width_wheels_ = 0;

  static constexpr size_t kWakeBatch = 256;
  static constexpr std::chrono::milliseconds kWakePeriod{20};
  std::mutex mu_;
  std::condition_variable wake_, idle_;
  std::deque<std::function<void()>> queue_;
  bool busy_ = false, closing_ = false, draining_ = false;
  std::thread worker_;  // last: starts once everything above exists
};

}  // namespace ffsr

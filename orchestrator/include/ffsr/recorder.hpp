// The results folder of a run: state.csv (one row per step, `name {unit}` header),
// commands.csv, diagnostics_<controller>.csv, events.jsonl, summary.json, and run.mcap (the
// same in the MCAP robotics log format, for Foxglove, PlotJuggler or the mcap tools: the State
// as the CDR bytes that travelled, under the IDL as an omgidl schema; commands, diagnostics and
// events as JSON). Rows reach the files whole and at least
// every 0.2 s (RowFile), so a run that dies keeps its recording up to the last flush (run.mcap:
// up to its last chunk, at most about a second older; McapWriter), and a reader never finds half
// a row. A write that fails (a full disk, EIO) is io_error(): the run must end, and
// summary.json, for which space is reserved at the start, says why.
//
// The recorder is an observer and must not slow the loop: the calls below only queue a
// copy; one low-priority thread formats, hashes and writes, in call order. Drain points
// (drain, finish, the destructor) wait for the queue to empty.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "ffsr/mcap_writer.hpp"
#include "ffsr/plant_state.hpp"
#include "ffsr/results_io.hpp"
#include "ffsr/scenario.hpp"
#include "ffsr/sha256.hpp"
#include "ffsr/state_columns.hpp"
#include "ffsr/wire.hpp"

namespace ffsr {

/// One state.csv row; doubles in their shortest round-trip form, so that the text
/// determines the values exactly.
std::string state_csv_row(const wire::StateMsg& state);

/// The column names of a CSV header line, and their units ("t {s}" -> "t", "s").
void split_header(const std::string& header, std::vector<std::string>& names, std::vector<std::string>& units);
/// One CSV row as a flat JSON object; non-numeric cells (a phase or role name, nan/inf,
/// which JSON cannot hold as numbers, and `text_column`) become strings. (run.mcap, ffsr-bridge, ffsr-echo)
std::string json_from_row(const std::vector<std::string>& names, const std::string& row, const std::string& text_column);
/// A JSON schema for flat rows: every column a number with its unit, `text` columns strings.
std::string row_schema(const std::string& title, const std::vector<std::string>& names,
                       const std::vector<std::string>& units, const std::vector<std::string>& text);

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
/// summary.json, with `state_log_sha256` empty until the state log is closed and `io_error`
/// null.
nlohmann::json summary_json(const RunSummary& run);

/// Space kept for summary.json from the start of a run (a summary is a few kB), so that it
/// can still be written when the disk has filled (Recorder, and the launcher's summary of a
/// dead orchestrator).
constexpr size_t kSummaryReserveBytes = 64 * 1024;

/// A write to a results file that failed.
struct IoError {
  std::string path, cause;  // cause: the error's own text, e.g. "No space left on device"
  std::string message;      // "cannot write PATH: CAUSE"
  double wall_s = 0;        // wall_seconds() when it failed
};

/// The recorder's job queue: a ring that keeps its storage, so that queueing a job allocates
/// nothing once the ring has grown to the run's backlog (a std::deque allocates a block every
/// few jobs on the loop's thread and frees it on the writer's, contending for the heap's lock).
class JobQueue {
 public:
  bool empty() const { return size_ == 0; }
  size_t size() const { return size_; }
  std::function<void()>& front() { return ring_[head_]; }
  void push_back(std::function<void()> job);
  void pop_front();

 private:
  std::vector<std::function<void()>> ring_;
  size_t head_ = 0, size_ = 0;
};

class Recorder {
 public:
  /// Creates the folder and its files and reserves summary.json's space; throws
  /// std::runtime_error naming the file and the cause.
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
  /// One line of events.jsonl, written out at once.
  void event(const nlohmann::json& event);
  /// Waits until every queued row is formatted (not necessarily written out).
  void drain();
  /// The first write to a results file that failed: the recording is incomplete from there
  /// on, so the run should end `error`. Cheap: callable every step.
  std::optional<IoError> io_error() const;
  /// Ends the recording: writes out and closes every file, then replaces summary.json with
  /// `summary` plus `state_log_sha256` (of state.csv as it is on disk), `states_recorded` (its
  /// rows), `metrics` (the scenario's, from state.csv) and `io_error` (the first failed write, wall_time_s counted from `started_s`). A
  /// failed write makes the run `error` whatever its own end: its record is incomplete. Later
  /// rows are dropped. Returns what it wrote; throws std::runtime_error if summary.json
  /// cannot be written.
  nlohmann::json finish(nlohmann::json summary, double started_s);
  const std::string& dir() const { return dir_; }

 private:
  void post(std::function<void()> job);
  void work();
  void write_state(const wire::StateMsg& state);
  void write_command(const wire::CommandMsg& command, const std::string& role, double t_s);
  void write_diagnostics(const wire::CommandMsg& command, const std::string& role, double t_s);
  /// Hands every buffered row to its file, and closes them all if `close` (worker thread).
  void write_out(bool close);
  /// A file holds kFlushBytes or more for the next flush (worker thread).
  bool buffer_full() const;
  /// Keeps the first failure of `file`, if it has failed (worker thread).
  void note(const RowFile& file);

  std::string dir_;
  std::unique_ptr<RowFile> state_, commands_, events_;
  struct DiagnosticsFile {
    std::unique_ptr<RowFile> file;
    std::vector<std::string> names;    // the diagnostics' names, with their units
    std::vector<std::string> columns;  // every column's name without its unit (run.mcap keys)
    uint16_t mcap_channel = 0;
  };
  std::unique_ptr<McapWriter> mcap_;
  uint16_t mcap_state_ = 0, mcap_commands_ = 0, mcap_events_ = 0;
  std::map<std::string, DiagnosticsFile> diagnostics_;
  Sha256 state_hash_;
  std::string digest_;
  size_t width_joints_ = 0, width_wheels_ = 0;
  std::vector<MetricSpec> metrics_;  // summary.json's `metrics`, from state.csv once it is closed
  double dt_s_ = 0;

  static constexpr size_t kWakeBatch = 256;
  static constexpr std::chrono::milliseconds kWakePeriod{20};
  static constexpr double kFlushPeriodS = 0.2;  // rows reach the files at least this often
  // and sooner, for a fast run's buffers: a full disk is found within this much data, not only
  // every kFlushPeriodS (a run at 2000 steps/s writes 1 MiB in about half a second)
  static constexpr size_t kFlushBytes = 256 << 10;
  double last_flush_s_ = 0;                     // worker thread
  std::mutex mu_;
  std::condition_variable wake_, idle_;
  JobQueue queue_;
  // The copies queued jobs work on, kept for reuse (a copy assigned over a used one keeps its
  // vectors' and strings' storage): the loop's thread allocates only while the backlog grows.
  struct CommandCopy {
    wire::CommandMsg command;
    std::string role;
    double t_s = 0;
  };
  std::mutex pool_mu_;
  std::vector<std::unique_ptr<wire::StateMsg>> free_states_;
  std::vector<std::unique_ptr<CommandCopy>> free_commands_;
  std::unique_ptr<wire::StateMsg> take_state();
  /// A pooled copy with `command`'s header and the role and time (the caller copies the rest).
  std::unique_ptr<CommandCopy> take_command(const wire::CommandMsg& command, const std::string& role, double t_s);
  void give_back(wire::StateMsg* s);
  void give_back(CommandCopy* c);
  std::string row_;  // worker thread: the row being formatted
  bool busy_ = false, closing_ = false, draining_ = false, finished_ = false;
  mutable std::mutex error_mu_;
  std::optional<IoError> error_;
  std::atomic<bool> failed_{false};
  std::thread worker_;  // last: starts once everything above exists
};

}  // namespace ffsr

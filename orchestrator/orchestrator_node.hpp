// The orchestrator: owns simulated time and the phase sequence. It starts the run once
// every required participant is matched, grants steps, assigns channels, detects dead or
// misbehaving controllers and applies each channel's fault policy, answers the control
// tool, and writes the results folder.
#pragma once

#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "ffsr/divergence.hpp"
#include "ffsr/phase_machine.hpp"
#include "ffsr/cli.hpp"
#include "ffsr/protocol.hpp"
#include "ffsr/trace.hpp"
#include "ffsr/recorder.hpp"
#include "ffsr/wire.hpp"

namespace ffsr {

struct OrchestratorOptions {
  std::string run_id;
  std::string out_dir;
  std::string scenario_path;
  bool debug = false;         // no wall-clock timeouts
  bool start_paused = false;  // hold at step 0 until `ffsr ctl resume`
  bool mcap = true;           // also write run.mcap
  // Fault injection for tests: this command is dropped on arrival, as if lost in transit (its
  // writer died between sending to the plant and sending to the orchestrator).
  DroppedCommand drop;
};

class OrchestratorNode {
 public:
  OrchestratorNode(const Scenario& scenario, const OrchestratorOptions& options);
  /// Runs to the end; returns 0 completed, 1 error, 2 fault, 3 stopped.
  int run();

 private:
  enum class Mode { Waiting, Running, Paused, Ended };
  struct StepCommands {
    bool have_state = false;
    wire::Assignment assignment;  // of this step, from its State
    std::map<std::string, wire::CommandMsg> received;
    std::set<std::string> given_up;  // expected but declared faulty
    double deadline_s = 0;
    // What the plant applied over this step (from State{k+1}); the step's commands are
    // recorded once it is known, so that each row's role says what really happened.
    std::optional<std::vector<wire::ChannelSource>> applied;
  };
  /// active (applied), unapplied (assigned active, but a fault policy's substitute was
  /// applied, or the step never completed) or shadow.
  static const char* role_of(const StepCommands& sc, const std::string& id);

  void on_states();
  void on_commands();
  void on_announcements();
  void on_control();
  void on_events();
  void on_liveliness(const std::string& id, bool alive, const wire::Sender& writer);

  // All below run with mu_ held.
  void tick(double now);
  bool barrier(std::string* missing) const;
  void start();
  void handle_state(wire::StateMsg& state);
  void handle_command(wire::CommandMsg& command);
  bool expected_at(const StepCommands& sc, const std::string& id) const;
  bool step_complete(const StepCommands& sc) const;
  void flush_commands();
  /// A sample from the participant pinned to `id` breaks a protocol rule: counted, and logged
  /// (by log_new_rejections) if it is that sender's first.
  void reject(const std::string& id, const char* topic, const std::string& reason);
  /// Counts the intruders on the topics this orchestrator alone writes, and logs one event per
  /// sender first rejected since the last call.
  void log_new_rejections();
  /// The pins the plant needs: the plant, this orchestrator and the scenario's controllers.
  std::vector<wire::Pin> roster() const;
  /// Puts the roster into `grant` if it changed since the last grant that carried it.
  void attach_roster(wire::GrantMsg& grant);
  void fault(const std::string& participant, const std::string& kind, int64_t step, const std::string& detail);
  /// `id` has died, stopped or lost its liveliness: a fault if it takes part in the run now (the
  /// plant always does), else remembered as gone and faulted once an assignment names it.
  void lost(const std::string& id, const std::string& kind, const std::string& detail);
  /// Takes part in the newest step or in the one granted next.
  bool takes_part_now(const std::string& id) const;
  /// The peers whose liveliness was lost, and who have not been heard from since, are lost.
  void judge_liveliness(double now);
  /// After this process itself did not run for a while (SIGSTOP, starved), nobody is late for
  /// that time: every deadline starts again from now, and liveliness is judged again only once
  /// the peers have had the time to be heard.
  void forgive_own_stall(double now, double stalled_s);
  /// Marks a sample of a pinned participant: it was alive when it sent it.
  void heard_from(const std::string& id) { heard_s_[id] = wall_seconds(); }
  std::vector<wire::ChannelSource> sources_for(const wire::Assignment& assignment) const;
  wire::Assignment assignment_for(const std::string& phase, int64_t step);
  void maybe_grant();
  void send_grant();
  /// The run ends: the stop grant goes out at once. A completed run whose shadows still owe
  /// commands for integrated steps drains first (`draining_`), then conclude() records the rest.
  void finish(const std::string& reason, const std::string& detail);
  /// Some live controller has not yet answered a step the plant integrated (a shadow behind).
  bool awaiting_commands() const;
  /// The end once the drain is over: the commands still held, the end event, the summary.
  void conclude();
  void log_event(const std::string& kind, int64_t step, nlohmann::json fields);
  void publish_status();
  std::string reply_to(const wire::ControlRequestMsg& req);
  /// waiting (start barrier), starting (State{0} not in yet), running, paused, draining, ended.
  const char* mode_name() const;
  int64_t decided_through() const;
  nlohmann::json summary() const;

  const Scenario& scenario_;
  OrchestratorOptions options_;
  std::mutex mu_;
  StepTrace trace_{"orchestrator"};  // FFSR_TRACE=DIR: where a step's time goes
  Recorder recorder_;
  PhaseMachine phases_;
  wire::Domain domain_;
  wire::Writer<wire::GrantMsg> grant_writer_;
  wire::Writer<wire::EventMsg> event_writer_;
  wire::Writer<wire::RunStatusMsg> status_writer_;
  wire::Writer<wire::ControlReplyMsg> reply_writer_;
  std::vector<wire::Pin> roster_sent_;
  std::string control_token_;  // in out_dir/control_token, mode 0600: `ffsr ctl` sends it  // the pins the last grant with a roster carried

  Mode mode_ = Mode::Waiting;
  std::set<std::string> required_;
  std::map<std::string, wire::AnnouncementMsg> announced_;
  double created_s_ = 0, started_s_ = 0, ended_s_ = 0;
  // After the stop grant of a completed run: still taking the commands shadows owe for
  // integrated steps, until drain_until_s_ at the latest (docs/architecture.md, "The end").
  bool draining_ = false;
  double drain_until_s_ = 0;

  int64_t last_state_step_ = -1;  // newest State received
  wire::StateMsg last_state_;
  std::string next_phase_;        // phase for last_state_step_ + 1 ("end" when over)
  std::optional<wire::GrantMsg> grant_;  // for last_state_step_, once sent
  std::vector<std::vector<wire::ChannelSource>> granted_sources_;  // of each revision of grant_
  std::set<std::string> heard_;  // controllers whose hello (Command for step -1) has arrived
  bool heard_plant_ = false;     // the plant's hello (State for step -1) has arrived
  double last_hello_s_ = 0;      // wall time of this orchestrator's last hello on the Grant stream
  double grant_sent_s_ = 0;
  double plant_deadline_s_ = 0;
  std::map<int64_t, StepCommands> steps_;
  std::map<int64_t, std::vector<std::string>> plant_missing_;  // step -> commands the plant reports it lacks
  // The plant's `diverged` event and the step of its last state: the run ends `error` once
  // that state is recorded (the two come on different topics, in either order).
  std::optional<std::pair<Divergence, int64_t>> diverged_;
  bool end_if_diverged(bool record_last_state);  // mu_ held; true if it ended the run

  // Channel ownership beyond the phase table: live swaps and fault policies.
  std::map<std::string, std::string> overrides_;                       // channel -> controller or $hold/$zero
  PendingSwaps pending_;
  std::map<std::string, std::set<std::string>> extra_shadows_;
  std::set<std::string> dead_;
  struct Gone {
    std::string kind, detail;
  };
  std::map<std::string, Gone> gone_;  // lost while taking no part: faulted if an assignment names them
  std::map<std::string, double> not_alive_;  // id -> wall time its liveliness was lost (not regained since)
  std::map<std::string, double> heard_s_;    // id -> wall time of its newest sample here
  double last_tick_s_ = 0;                   // wall time of the previous tick
  double resumed_s_ = -1e9;                  // when this process last ran again after a stall

  long grant_budget_ = -1;  // >= 0: grants left before pausing (ctl step N)
  std::optional<int64_t> run_to_ns_;

  // Record for the summary.
  std::vector<StepSpan> phase_log_;
  std::map<std::string, std::vector<StepSpan>> assignment_log_;  // channel -> controllers applied
  nlohmann::json faults_ = nlohmann::json::array();
  std::string end_reason_, end_detail_;
  double last_status_s_ = 0;

  // The readers last, so that they are destroyed first: their listeners run on middleware
  // threads and use the members above, and a reader's destruction waits for its listener.
  std::vector<wire::StateMsg> states_in_;  // what the readers take into, kept from sample to sample
  std::vector<wire::CommandMsg> commands_in_;
  wire::Reader<wire::StateMsg> state_reader_;
  wire::Reader<wire::CommandMsg> command_reader_;
  wire::Reader<wire::AnnouncementMsg> announce_reader_;
  wire::Reader<wire::ControlRequestMsg> control_reader_;
  wire::Reader<wire::EventMsg> event_reader_;  // the plant's reports (plant_waiting)
  // Only this orchestrator writes grants and run status: whatever these readers get is forged.
  wire::Reader<wire::GrantMsg> grant_watch_;
  wire::Reader<wire::RunStatusMsg> status_watch_;
};

}  // namespace ffsr

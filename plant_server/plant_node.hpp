// The plant server's side of the lockstep protocol: waits for the grant and the
// commands the grant names, applies them over one step, publishes the next state.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>

#include "ffsr/cli.hpp"
#include "ffsr/divergence.hpp"
#include "ffsr/protocol.hpp"
#include "ffsr/trace.hpp"
#include "ffsr/wire.hpp"
#include "plant_model.hpp"

namespace ffsr {

struct PlantNodeOptions {
  std::string run_id;
  bool debug = false;  // no wall-clock timeouts
  // Fault injection for tests: the command of this controller for this step is dropped on
  // arrival, as if lost in transit (its writer died between sending to the orchestrator and
  // sending to the plant).
  DroppedCommand drop;
  // Fault injection for tests: never say hello on the State stream, so the start barrier
  // cannot be met.
  bool mute_hello = false;
};

class PlantNode {
 public:
  PlantNode(const Scenario& scenario, const PlantNodeOptions& options);
  /// Serves until the orchestrator's stop grant (0), a stop signal (0), or a silent
  /// orchestrator (1).
  int run();

 private:
  void on_grants();
  void on_commands();
  void try_advance();  // mu_ held
  /// The controllers whose command `sources` name and the plant lacks (mu_ held).
  std::vector<std::string> missing_commands(const std::vector<wire::ChannelSource>& sources) const;
  /// Integrates step_ with these sources (mu_ held, every command they name present).
  void integrate(const std::vector<wire::ChannelSource>& sources);
  void publish_state();
  void say_hello_if_idle(double now);  // mu_ held
  void announce_if_changed();
  void report_if_waiting(double now);  // mu_ held
  void report_divergence(const Divergence& d);  // mu_ held

  const Scenario& scenario_;
  PlantNodeOptions options_;
  std::mutex mu_;
  StepTrace trace_{"plant"};  // FFSR_TRACE=DIR: where a step's time goes (scripts/benchmark.py)
  PlantModel model_;
  wire::Domain domain_;
  wire::Writer<wire::StateMsg> state_writer_;  // the run's partition: the orchestrator and observers
  // One State writer per controller of the scenario, in that controller's own partition: a
  // controller receives State{k} only when State{k}'s assignment names it (active or shadow),
  // and between those a hello every kPlantIdleHello_s (a late joiner hears the plant).
  struct ToController {
    std::string id;
    std::unique_ptr<wire::Writer<wire::StateMsg>> writer;
    double last_write_s = 0;  // wall time of the last State or hello written to it
  };
  std::vector<ToController> to_controllers_;
  wire::Writer<wire::AnnouncementMsg> announce_writer_;
  wire::Writer<wire::EventMsg> event_writer_;

  int64_t step_ = -1;  // -1: not started
  std::optional<wire::GrantMsg> grant_;
  double grant_received_s_ = 0;
  int64_t waiting_reported_ = -1;  // the step whose missing commands were last reported
  std::map<std::string, wire::CommandMsg> commands_;  // for step_, by controller id
  std::set<std::string> heard_;                       // controllers whose hello has arrived
  std::map<std::string, std::vector<double>> last_applied_;
  // The sources State{step_}'s assignment implies. The grant names the same ones unless the
  // orchestrator has declared a fault since it decided that assignment.
  std::vector<wire::ChannelSource> expected_sources_;
  // Step step_ integrated ahead of its grant, with expected_sources_: kept if the grant names
  // the same sources, else taken back to `before` and integrated again with the grant's.
  struct Ahead {
    std::shared_ptr<const PlantModel::Checkpoint> before;
    std::map<std::string, std::vector<double>> applied_before;
  };
  std::optional<Ahead> ahead_;
  uint32_t applied_revision_ = 0;  // of the grant applied over the last step (State carries it)
  std::string phase_;
  wire::Assignment assignment_;
  bool stop_ = false;
  bool diverged_ = false;  // the last state published is the last: see report_divergence()
  bool heard_orchestrator_ = false;  // its hello on the Grant stream has arrived
  double last_state_s_ = 0;          // wall time of the last State written (hello included)
  double last_activity_s_ = 0;
  long rejected_ = 0;
  std::optional<wire::AnnouncementMsg> last_announcement_;

  // The readers last, so that they are destroyed first: their listeners run on middleware
  // threads and use the members above, and a reader's destruction waits for its listener.
  std::vector<wire::GrantMsg> grants_in_;  // what the readers take into, kept from sample to sample
  std::vector<wire::CommandMsg> commands_in_;
  wire::Reader<wire::GrantMsg> grant_reader_;
  wire::Reader<wire::CommandMsg> command_reader_;
  wire::Reader<wire::RunStatusMsg> status_reader_;  // the orchestrator is alive (also while paused)
};

}  // namespace ffsr

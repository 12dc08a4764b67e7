#include "plant_node.hpp"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <thread>

#include <nlohmann/json.hpp>

#include "ffsr/cli.hpp"
#include "ffsr/divergence.hpp"
#include "ffsr/run_domain.hpp"

namespace ffsr {
namespace {

/// The rigid connection is made at a step boundary, before State{k} is published, when the
/// grant for step k arms the latch (kArmLatch) and the end-effector is inside the latch envelope.
/// The plant knows no phase: the phase name it publishes is the grant's label.
void apply_actions(const Scenario& scenario, const std::vector<std::string>& actions, int64_t step, PlantModel& model) {
  if (model.step_latch(actions, step, scenario.dt_s)) spdlog::info("plant: rigid connection made at step {}", step);
}

}  // namespace

PlantNode::PlantNode(const Scenario& scenario, const PlantNodeOptions& options)
    : scenario_(scenario),
      options_(options),
      model_(scenario),
      domain_(run_domain(scenario.runtime, options.run_id, kPlantId)),
      state_writer_(domain_),
      announce_writer_(domain_),
      event_writer_(domain_),
      grant_reader_(domain_),
      command_reader_(domain_),
      status_reader_(domain_, wire::Delivery::BestEffort) {
  // The plant trusts the first participant that claims to be the orchestrator; every
  // controller it learns from the orchestrator's roster (in the grants), so that the two agree
  // on whose commands count.
  domain_.trust_first_only({kOrchestratorId});
  for (const auto& c : scenario.controllers)
    to_controllers_.push_back(ToController{c.id, std::make_unique<wire::Writer<wire::StateMsg>>(domain_, c.id), 0.0});
  for (const auto& channel : known_channels())
    last_applied_[channel] = std::vector<double>(static_cast<size_t>(channel_width(scenario.robot, channel)), 0.0);
  grant_reader_.on_data([this] { on_grants(); });
  command_reader_.on_data([this] { on_commands(); });
}

void PlantNode::on_grants() {
  std::lock_guard<std::mutex> lock(mu_);
  trace_.mark(step_, "grant_in");
  last_activity_s_ = wall_seconds();
  const size_t n = grant_reader_.take_into(grants_in_);
  for (size_t i = 0; i < n; ++i) {  // only the pinned orchestrator's
    wire::GrantMsg& g = grants_in_[i];
    for (const auto& pin : g.roster) domain_.pin(pin.participant_id, pin.participant_guid);
    if (g.header.run_id != options_.run_id) {
      ++rejected_;
      spdlog::warn("plant: grant from another run ({}) dropped", g.header.run_id);
      continue;
    }
    if (g.stop) {
      stop_ = true;
      continue;
    }
    if (is_hello(g.header, options_.run_id) && g.next_phase.empty()) {  // the orchestrator's, before the start
      heard_orchestrator_ = true;
      continue;
    }
    if (g.header.step == -1) {  // the start grant
      if (step_ != -1) continue;
      phase_ = g.next_phase;
      assignment_ = g.next_assignment;
      step_ = 0;
      apply_actions(scenario_, g.next_actions, step_, model_);
      publish_state();
      continue;
    }
    if (g.header.step != step_) {
      ++rejected_;
      spdlog::debug("plant: grant for step {} dropped at step {}", g.header.step, step_);
      continue;
    }
    if (!grant_) grant_received_s_ = wall_seconds();
    if (!grant_ || g.revision > grant_->revision) grant_ = std::move(g);
  }
  try_advance();
}

void PlantNode::on_commands() {
  std::lock_guard<std::mutex> lock(mu_);
  trace_.mark(step_, "command_in");
  last_activity_s_ = wall_seconds();
  const size_t n = command_reader_.take_into(commands_in_);
  for (size_t i = 0; i < n; ++i) {
    wire::CommandMsg& c = commands_in_[i];
    if (is_hello(c.header, options_.run_id)) {  // a controller's
      heard_.insert(c.header.writer_id);
      continue;
    }
    auto why = check_header(c.header, options_.run_id, 0, step_);
    if (!why && !scenario_.find_controller(c.header.writer_id)) why = "from a stranger (not a controller of this scenario)";
    if (!why) why = check_command_content(c, scenario_.robot);
    if (!why && commands_.count(c.header.writer_id)) why = "duplicate command for step " + std::to_string(step_);
    if (!why && c.header.writer_id == options_.drop.controller && c.header.step == options_.drop.step) {
      spdlog::warn("plant: dropping the command of {} for step {} (--inject)", c.header.writer_id, step_);
      continue;
    }
    if (why) {
      ++rejected_;  // the orchestrator logs every rejection as an event
      spdlog::debug("plant: command from {} rejected: {}", c.header.writer_id, *why);
      continue;
    }
    commands_[c.header.writer_id] = std::move(c);
  }
  try_advance();
}

std::vector<std::string> PlantNode::missing_commands(const std::vector<wire::ChannelSource>& sources) const {
  std::vector<std::string> missing;
  for (const auto& source : sources) {
    if (source.kind != wire::SourceKind::Controller) continue;
    auto it = commands_.find(source.controller);
    // Not arrived yet, or the grant names a controller that does not drive this channel.
    if (it == commands_.end() || !command_values(it->second, source.channel)) missing.push_back(source.controller);
  }
  return missing;
}

/// Step k is integrated as soon as the commands of the controllers State{k}'s assignment names
/// are in, while the grant may still be on its way (the orchestrator and the controllers answer
/// State{k} in parallel). State{k+1} is published only with the grant in hand, and with the
/// sources it names: the same ones unless a fault was declared meanwhile, and then the step is
/// taken back and integrated again. Either way the integrator restarts at t_k whenever the
/// grant's sources differ from the expected ones, so the result does not depend on which of
/// the grant and the commands came first.
void PlantNode::try_advance() {
  if (stop_ || step_ < 0 || diverged_) return;  // a diverged plant integrates no more: the orchestrator ends the run
  if (ahead_ && grant_ && grant_->sources != expected_sources_) {
    model_.restore(*ahead_->before);
    last_applied_ = std::move(ahead_->applied_before);
    ahead_.reset();
    trace_.mark(step_, "taken_back");
    spdlog::info("plant: step {} integrated ahead of its grant taken back: the grant names other sources", step_);
  }
  if (!ahead_) {
    const std::vector<wire::ChannelSource>& sources = grant_ ? grant_->sources : expected_sources_;
    if (!missing_commands(sources).empty()) return;
    if (!grant_) {
      ahead_ = Ahead{model_.checkpoint(), last_applied_};
    } else if (sources != expected_sources_) {
      model_.restore(*model_.checkpoint());  // the same restart as after taking a step back
    }
    integrate(sources);
    if (diverged_) return;
  }
  if (!grant_) return;
  phase_ = grant_->next_phase;
  assignment_ = grant_->next_assignment;
  applied_revision_ = grant_->revision;
  const std::vector<std::string> actions = grant_->next_actions;
  grant_.reset();
  ahead_.reset();
  commands_.clear();
  ++step_;  // before publishing: a fast answer must find the plant at the new step
  apply_actions(scenario_, actions, step_, model_);
  publish_state();
}

void PlantNode::integrate(const std::vector<wire::ChannelSource>& sources) {
  std::map<std::string, std::vector<double>> torques = last_applied_;
  for (const auto& source : sources) {
    auto& target = torques[source.channel];
    switch (source.kind) {
      case wire::SourceKind::Controller:
        target = *command_values(commands_.at(source.controller), source.channel);
        break;
      case wire::SourceKind::Hold:
        break;  // keep last_applied_
      case wire::SourceKind::Zero:
        std::fill(target.begin(), target.end(), 0.0);
        break;
    }
  }
  trace_.mark(step_, "integrate_begin");
  model_.set_torques(applied_joint_torques(torques), torques["wheels"]);
  model_.set_dipole(torques[kMagnetorquerChannel]);
  last_applied_ = std::move(torques);
  try {
    model_.advance_to(step_time_s(step_ + 1, scenario_.dt_s));
  } catch (const std::exception& e) {  // Simbody gives up on a state it cannot integrate
    report_divergence(integrator_failure(step_ + 1, e.what()));
  }
  trace_.mark(step_, "integrate_end");
}

void PlantNode::publish_state() {
  trace_.mark(step_, "fill_begin");
  wire::StateMsg msg;
  msg.header = wire::Header{options_.run_id, 0, step_, step_time_ns(step_, scenario_.dt_s), kPlantId};
  msg.phase = phase_;
  msg.assignment = assignment_;
  msg.applied_grant_revision = applied_revision_;
  expected_sources_ = sources_of(assignment_);
  msg.plant = model_.snapshot();
  const std::optional<Divergence> diverged = check_divergence(scenario_, msg.plant, step_);
  trace_.mark(step_, "write_begin");
  // The diverged state too: the record shows how far it went. The active controllers first
  // (the step waits for their commands), then the shadows, then the orchestrator (its grant is
  // needed only once the step is integrated).
  const double now = wall_seconds();
  for (const bool active_pass : {true, false})
    for (auto& to : to_controllers_)
      if (takes_part(assignment_, to.id) && is_active(assignment_, to.id) == active_pass) {
        to.writer->write(msg);
        to.last_write_s = now;
      }
  state_writer_.write(msg);
  trace_.mark(step_, "write_end");
  last_state_s_ = now;
  if (diverged) report_divergence(*diverged);
}

/// Past this point the integrator would grind on with ever smaller steps (or produce NaN), and
/// the run would end as a silent plant: so the plant stops integrating and says why. The
/// orchestrator ends the run `error` once it holds the last state, `last_state_step`.
void PlantNode::report_divergence(const Divergence& d) {
  diverged_ = true;
  nlohmann::json fields = d.fields();
  fields["last_state_step"] = d.quantity == "integrator" ? step_ : d.step;
  wire::EventMsg e;
  e.header = wire::Header{options_.run_id, 0, d.step, step_time_ns(d.step, scenario_.dt_s), kPlantId};
  e.kind = "diverged";
  e.json = fields.dump();
  event_writer_.write(e);
  spdlog::error("plant: {}", d.message());
}

/// While it is not stepping (before the start; a step waiting 10 ms or more, e.g. paused), the
/// plant says hello on its State stream: a State for step -1 with no plant data. A reader counts
/// the plant as reaching it only once some State has arrived: a match alone does not prove it.
/// After the start a hello says the plant is alive while a step waits, every kPlantIdleHello_s: no
/// more often, so that a stopped orchestrator's backlog of them (the writer keeps the last 64)
/// cannot push out the State it has not read yet.
/// A controller that takes no part in the current step gets no State, so it hears the same
/// hello every kPlantIdleHello_s on its own writer.
void PlantNode::say_hello_if_idle(double now) {
  if (options_.mute_hello) return;
  wire::StateMsg hello;
  hello.header = hello_header(options_.run_id, kPlantId);
  // The same rule for every State writer: before the start, or when it has written nothing for
  // kPlantIdleHello_s.
  auto hello_if_due = [&](wire::Writer<wire::StateMsg>& writer, double& last_write_s) {
    if (step_ >= 0 && now - last_write_s < kPlantIdleHello_s) return;
    writer.write(hello);
    last_write_s = now;
  };
  for (auto& to : to_controllers_) hello_if_due(*to.writer, to.last_write_s);
  hello_if_due(state_writer_, last_state_s_);
}

/// The orchestrator sees the commands it received, not those the plant received: a controller
/// killed in the middle of its write reaches one reader and not the other. So the plant says
/// which commands it still lacks once it has held a grant for half the step timeout; the
/// orchestrator then blames those controllers rather than the plant.
void PlantNode::report_if_waiting(double now) {
  if (!grant_ || stop_ || waiting_reported_ == step_ || now - grant_received_s_ < 0.5 * scenario_.runtime.step_timeout_s)
    return;
  const std::vector<std::string> missing = missing_commands(grant_->sources);
  if (missing.empty()) return;
  waiting_reported_ = step_;
  const nlohmann::json fields = {{"missing", missing}, {"waited_s", now - grant_received_s_}};
  wire::EventMsg e;
  e.header = wire::Header{options_.run_id, 0, step_, step_time_ns(step_, scenario_.dt_s), kPlantId};
  e.kind = "plant_waiting";
  e.json = fields.dump();
  event_writer_.write(e);
  spdlog::warn("plant: holding the grant for step {} for {:.2f} s without the command of {}", step_, now - grant_received_s_,
               fields["missing"].dump());
}

void PlantNode::announce_if_changed() {
  wire::AnnouncementMsg a;
  a.participant_id = kPlantId;
  a.run_id = options_.run_id;
  a.role = "plant";
  a.channels = known_channels();
  a.state_readers = state_writer_.matched_reader_ids();
  for (const auto& to : to_controllers_)
    for (auto& id : to.writer->matched_reader_ids()) a.state_readers.push_back(std::move(id));
  std::sort(a.state_readers.begin(), a.state_readers.end());
  for (const auto& id : command_reader_.matched_writer_ids())  // matched, and a hello has come through
    if (heard_.count(id)) a.command_writers.push_back(id);
  std::sort(a.command_writers.begin(), a.command_writers.end());
  const auto grant_writers = grant_reader_.matched_writer_ids();
  a.ready = std::count(grant_writers.begin(), grant_writers.end(), kOrchestratorId) > 0 && heard_orchestrator_;
  a.pid = static_cast<int32_t>(getpid());
  a.host = hostname();
  if (last_announcement_ && last_announcement_->ready == a.ready && last_announcement_->state_readers == a.state_readers &&
      last_announcement_->command_writers == a.command_writers)
    return;
  announce_writer_.write(a);
  last_announcement_ = a;
}

int PlantNode::run() {
  const double started = wall_seconds();
  // An orchestrator that falls silent this long has died: never hang forever.
  const double silent_limit_s = std::max(10.0, 20 * scenario_.runtime.step_timeout_s);
  {
    std::lock_guard<std::mutex> lock(mu_);
    last_activity_s_ = started;
  }
  while (!g_stop_requested) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stop_) return 0;
      announce_if_changed();
      const double now = wall_seconds();
      say_hello_if_idle(now);
      for (const auto& s : status_reader_.take())
        if (s.run_id == options_.run_id) last_activity_s_ = now;  // a paused run is not a dead one
      if (!options_.debug) {
        report_if_waiting(now);
        if (step_ < 0 && now - started > scenario_.runtime.start_timeout_s + silent_limit_s) {
          spdlog::error("plant: no start grant from the orchestrator after {:.0f} s; exiting", now - started);
          return 1;
        }
        if (step_ >= 0 && now - last_activity_s_ > silent_limit_s) {
          spdlog::error("plant: nothing from the orchestrator or controllers for {:.0f} s at step {}; exiting",
                        now - last_activity_s_, step_);
          return 1;
        }
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return 0;
}

}  // namespace ffsr

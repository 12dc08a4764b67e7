#include "plant_node.hpp"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "ffsr/cli.hpp"

namespace ffsr {
namespace {

int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

/// The rigid connection is made at a step boundary, before State{k} is published, when
/// phase_k arms the latch (`attach_target`) and the end-effector is inside the latch envelope.
void apply_phase_flags(const Scenario& scenario, const std::string& phase_name, int64_t step, PlantModel& model) {
  if (model.step_latch(scenario, phase_name, step))
    spdlog::info("plant: rigid connection made at step {} (phase {})", step, phase_name);
}

}  // namespace

PlantNode::PlantNode(const Scenario& scenario, const PlantNodeOptions& options)
    : scenario_(scenario),
      options_(options),
      model_(scenario),
      domain_(scenario.runtime.domain_id, options.run_id, kPlantId),
      state_writer_(domain_),
      announce_writer_(domain_),
      event_writer_(domain_),
      grant_reader_(domain_),
      command_reader_(domain_),
      status_reader_(domain_, wire::Delivery::BestEffort) {
  for (const auto& channel : known_channels())
    last_applied_[channel] = std::vector<double>(static_cast<size_t>(channel_width(scenario.robot, channel)), 0.0);
  if (const char* path = std::getenv("FFSR_PLANT_TIMING")) timing_path_ = path;
  grant_reader_.on_data([this] { on_grants(); });
  command_reader_.on_data([this] { on_commands(); });
}

void PlantNode::on_grants() {
  std::lock_guard<std::mutex> lock(mu_);
  last_activity_s_ = wall_seconds();
  for (auto& g : grant_reader_.take()) {
    if (g.header.run_id != options_.run_id) {
      ++rejected_;
      spdlog::warn("plant: grant from another run ({}) dropped", g.header.run_id);
      continue;
    }
    if (g.stop) {
      stop_ = true;
      continue;
    }
    if (g.header.step == -1) {  // the start grant
      if (step_ != -1) continue;
      phase_ = g.next_phase;
      assignment_ = g.next_assignment;
      step_ = 0;
      apply_phase_flags(scenario_, phase_, step_, model_);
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
    if (!timing_.empty() && !timing_.back().grant) timing_.back().grant = steady_ns();
  }
  try_advance();
}

void PlantNode::on_commands() {
  std::lock_guard<std::mutex> lock(mu_);
  last_activity_s_ = wall_seconds();
  for (auto& c : command_reader_.take()) {
    auto why = check_header(c.header, options_.run_id, 0, step_);
    if (!why && !scenario_.find_controller(c.header.writer_id)) why = "from a stranger (not a controller of this scenario)";
    if (!why) why = check_command_content(c, scenario_.robot);
    if (!why && commands_.count(c.header.writer_id)) why = "duplicate command for step " + std::to_string(step_);
    if (!why && c.header.writer_id == options_.drop_command_of && c.header.step == options_.drop_command_step) {
      spdlog::warn("plant: dropping the command of {} for step {} (--inject)", c.header.writer_id, step_);
      continue;
    }
    if (why) {
      ++rejected_;  // the orchestrator logs every rejection as an event
      spdlog::debug("plant: command from {} rejected: {}", c.header.writer_id, *why);
      continue;
    }
    if (!timing_.empty()) {
      timing_.back().last_command = steady_ns();
      timing_.back().compute = c.compute_ns;
    }
    commands_[c.header.writer_id] = std::move(c);
  }
  try_advance();
}

std::vector<std::string> PlantNode::missing_commands() const {
  std::vector<std::string> missing;
  for (const auto& source : grant_->sources) {
    if (source.kind != wire::SourceKind::Controller) continue;
    auto it = commands_.find(source.controller);
    // Not arrived yet, or the grant names a controller that does not drive this channel.
    if (it == commands_.end() || !command_values(it->second, source.channel)) missing.push_back(source.controller);
  }
  return missing;
}

void PlantNode::try_advance() {
  if (!grant_ || stop_ || !missing_commands().empty()) return;
  std::map<std::string, std::vector<double>> torques = last_applied_;
  for (const auto& source : grant_->sources) {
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
  const int64_t integrate_start = steady_ns();
  model_.set_torques(torques["joints"], torques["wheels"]);
  last_applied_ = std::move(torques);
  model_.advance_to(step_time_s(step_ + 1, scenario_.dt_s));
  phase_ = grant_->next_phase;
  assignment_ = grant_->next_assignment;
  grant_.reset();
  commands_.clear();
  if (!timing_.empty()) timing_.back().integrated = steady_ns() - integrate_start;
  ++step_;  // before publishing: a fast answer must find the plant at the new step
  apply_phase_flags(scenario_, phase_, step_, model_);
  publish_state();
}

void PlantNode::publish_state() {
  wire::StateMsg msg;
  msg.header = wire::Header{options_.run_id, 0, step_, step_time_ns(step_, scenario_.dt_s), kPlantId};
  msg.phase = phase_;
  msg.assignment = assignment_;
  const int64_t t0 = timing_path_.empty() ? 0 : steady_ns();
  msg.plant = model_.snapshot();
  const int64_t t1 = timing_path_.empty() ? 0 : steady_ns();
  state_writer_.write(msg);
  if (!timing_path_.empty()) timing_.push_back(StepTiming{step_, t0, t1, steady_ns(), 0, 0, 0, 0});
}

void PlantNode::write_timing() const {
  if (timing_path_.empty()) return;
  std::ofstream out(timing_path_);
  out << "step,published_ns,snapshot_ns,write_ns,grant_after_ns,last_command_after_ns,its_compute_ns,integrate_ns\n";
  for (const auto& t : timing_)
    out << t.step << ',' << t.published << ',' << t.snapshot - t.published << ',' << t.sent - t.snapshot << ','
        << (t.grant ? t.grant - t.sent : -1) << ',' << (t.last_command ? t.last_command - t.sent : -1) << ',' << t.compute << ','
        << t.integrated << '\n';
}

/// The orchestrator sees the commands it received, not those the plant received: a controller
/// killed in the middle of its write reaches one reader and not the other. So the plant says
/// which commands it still lacks once it has held a grant for half the step timeout; the
/// orchestrator then blames those controllers rather than the plant.
void PlantNode::report_if_waiting(double now) {
  if (!grant_ || stop_ || waiting_reported_ == step_ || now - grant_received_s_ < 0.5 * scenario_.runtime.step_timeout_s)
    return;
  const std::vector<std::string> missing = missing_commands();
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
  std::sort(a.state_readers.begin(), a.state_readers.end());
  a.command_writers = command_reader_.matched_writer_ids();
  std::sort(a.command_writers.begin(), a.command_writers.end());
  const auto grant_writers = grant_reader_.matched_writer_ids();
  a.ready = std::count(grant_writers.begin(), grant_writers.end(), kOrchestratorId) > 0;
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
      if (stop_) {
        write_timing();
        return 0;
      }
      announce_if_changed();
      const double now = wall_seconds();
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

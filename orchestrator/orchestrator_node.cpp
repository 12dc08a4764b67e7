#include "orchestrator_node.hpp"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <sstream>
#include <thread>

#include "ffsr/cli.hpp"
#include "ffsr/run_domain.hpp"
#include "ffsr/run_folder.hpp"

namespace ffsr {

using nlohmann::json;

namespace {

bool contains(const std::vector<std::string>& v, const std::string& x) { return std::find(v.begin(), v.end(), x) != v.end(); }

// In time independent of where they differ: the reply must not tell a guesser how close it is.
bool same_token(const std::string& given, const std::string& token) {
  unsigned char diff = given.size() != token.size();
  for (size_t i = 0; i < token.size(); ++i) diff |= static_cast<unsigned char>(token[i] ^ (i < given.size() ? given[i] : 0));
  return diff == 0 && !token.empty();
}

const char* policy_name(FaultPolicy p) {
  switch (p) {
    case FaultPolicy::Abort: return "abort";
    case FaultPolicy::Hold: return "hold";
    case FaultPolicy::Zero: return "zero";
    case FaultPolicy::Failover: return "failover";
  }
  return "?";
}

}  // namespace

OrchestratorNode::OrchestratorNode(const Scenario& scenario, const OrchestratorOptions& options)
    : scenario_(scenario),
      options_(options),
      recorder_(options.out_dir, scenario, options.mcap),
      phases_(scenario),
      domain_(run_domain(scenario.runtime, options.run_id, kOrchestratorId)),
      grant_writer_(domain_),
      event_writer_(domain_),
      status_writer_(domain_),
      reply_writer_(domain_),
      state_reader_(domain_),
      command_reader_(domain_),
      announce_reader_(domain_),
      control_reader_(domain_),
      event_reader_(domain_),
      grant_watch_(domain_),
      status_watch_(domain_) {
  // Required at the start: every controller a phase, a schedule entry or a failover names.
  for (const auto& phase : scenario.phases) {
    for (const auto& [ch, id] : phase.assign)
      if (id != kUnassignedZero) required_.insert(id);
    for (const auto& [ch, ids] : phase.shadow) required_.insert(ids.begin(), ids.end());
  }
  for (const auto& [name, ch] : scenario.channels)
    if (ch.fault_policy == FaultPolicy::Failover) required_.insert(ch.standby);
  for (const auto& s : scenario.schedule) {
    required_.insert(s.controller);
    pending_.emplace(s.step, std::make_pair(s.channel, s.controller));
  }
  // The run's participants are pinned to the first that claims each id; anyone else is
  // rejected by the wire layer and named.
  std::vector<std::string> ids = {kPlantId};
  for (const auto& c : scenario.controllers) ids.push_back(c.id);
  domain_.trust_first_only(ids);
  // `ffsr ctl` finds the run by its folder, and is obeyed only with the token it finds there.
  if (access((options.out_dir + "/run.json").c_str(), F_OK) != 0)  // started by hand, not by `ffsr run`
    write_run_json(options.out_dir, options.run_id, scenario.runtime.domain_id, options.scenario_path, wire::security_dir(), scenario.runtime.discovery);
  control_token_ = create_control_token(options.out_dir);
  created_s_ = wall_seconds();
  state_reader_.on_data([this] { on_states(); });
  command_reader_.on_data([this] { on_commands(); });
  announce_reader_.on_data([this] { on_announcements(); });
  control_reader_.on_data([this] { on_control(); });
  event_reader_.on_data([this] { on_events(); });
  domain_.on_liveliness([this](const std::string& id, bool alive, const wire::Sender& writer) { on_liveliness(id, alive, writer); });
}

// ---------------------------------------------------------------- listeners

void OrchestratorNode::on_states() {
  std::lock_guard<std::mutex> lock(mu_);
  trace_.mark(last_state_step_ + 1, "state_in");
  const size_t n = state_reader_.take_into(states_in_);
  for (size_t i = 0; i < n; ++i) {
    wire::StateMsg& s = states_in_[i];
    if (s.header.writer_id == kPlantId) heard_from(kPlantId);  // a hello too: the plant is alive
    handle_state(s);
  }
}

void OrchestratorNode::on_commands() {
  std::lock_guard<std::mutex> lock(mu_);
  trace_.mark(last_state_step_, "command_in");
  const size_t n = command_reader_.take_into(commands_in_);
  for (size_t i = 0; i < n; ++i) {
    wire::CommandMsg& c = commands_in_[i];
    heard_from(c.header.writer_id);
    handle_command(c);
  }
  flush_commands();
  if (draining_ && !awaiting_commands()) conclude();
}

void OrchestratorNode::on_events() {
  std::lock_guard<std::mutex> lock(mu_);
  for (const auto& e : event_reader_.take()) {
    heard_from(e.header.writer_id);
    if (e.header.writer_id != kPlantId || e.header.run_id != options_.run_id) continue;
    if (e.kind == "diverged") {
      const json fields = json::parse(e.json, nullptr, false);
      auto d = Divergence::from_fields(fields);
      if (!d || !fields.contains("last_state_step") || !fields["last_state_step"].is_number_integer()) {
        reject(kPlantId, wire::topic_name<wire::EventMsg>(), "malformed diverged event: " + e.json);
        continue;
      }
      d->step = e.header.step;
      log_event("diverged", e.header.step, fields);
      diverged_.emplace(*d, fields["last_state_step"].get<int64_t>());
      end_if_diverged(false);  // a state already handled is in the record
      continue;
    }
    if (e.kind != "plant_waiting") continue;
    json fields = json::parse(e.json, nullptr, false);
    if (fields.is_discarded() || !fields.contains("missing") || !fields["missing"].is_array()) {
      reject(kPlantId, wire::topic_name<wire::EventMsg>(), "malformed plant_waiting event: " + e.json);
      continue;
    }
    std::vector<std::string> missing;
    for (const auto& id : fields["missing"])
      if (id.is_string()) missing.push_back(id.get<std::string>());
    plant_missing_[e.header.step] = missing;
    log_event("plant_waiting", e.header.step, fields);
  }
}

void OrchestratorNode::on_announcements() {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& a : announce_reader_.take()) {
    if (a.run_id != options_.run_id) continue;
    heard_from(a.participant_id);
    const bool is_new = !announced_.count(a.participant_id);
    // After the end the others leave and lose their matches: not part of the run's record.
    if (mode_ != Mode::Ended && (is_new || announced_[a.participant_id].ready != a.ready))
      log_event("announce", last_state_step_, {{"participant", a.participant_id}, {"role", a.role}, {"ready", a.ready},
                                               {"pid", a.pid}, {"host", a.host}});
    announced_[a.participant_id] = a;
  }
}

void OrchestratorNode::on_control() {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<wire::Sender> from;
  auto requests = control_reader_.take(&from);
  for (size_t i = 0; i < requests.size(); ++i) {
    const wire::ControlRequestMsg& req = requests[i];
    if (req.run_id != options_.run_id || !same_token(req.token, control_token_)) {
      const std::string why = req.run_id != options_.run_id ? "a control request for run " + req.run_id
                                                            : "a control request (" + req.verb + ") without this run's token";
      domain_.reject(from[i], wire::topic_name<wire::ControlRequestMsg>(), why);
      reply_writer_.write(wire::ControlReplyMsg{options_.run_id, req.request_id, false,
                                                "error: run " + options_.run_id + " refuses " + why});
      continue;
    }
    std::string message = reply_to(req);
    const bool ok = message.rfind("error: ", 0) != 0;
    if (req.verb != "lost")  // the launcher's notice: the fault (or `left`) event says it
      log_event("control", last_state_step_, {{"verb", req.verb}, {"args", req.args}, {"ok", ok}, {"reply", message}});
    reply_writer_.write(wire::ControlReplyMsg{options_.run_id, req.request_id, ok, message});
  }
}

// ---------------------------------------------------------------- start

bool OrchestratorNode::barrier(std::string* missing) const {
  std::ostringstream why;
  auto plant = announced_.find(kPlantId);
  if (plant == announced_.end()) {
    why << "plant (not announced) ";
  } else {
    if (!plant->second.ready) why << "plant (grant reader not matched, or no hello on the grants yet) ";
    if (!contains(plant->second.state_readers, kOrchestratorId)) why << "plant (state not matched to orchestrator) ";
  }
  // A match is seen by each side on its own: a writer that has matched a reader may send before
  // that reader has matched the writer, and a volatile reader never gets that sample. So both
  // sides of every step stream are checked: State (plant writer, orchestrator and controller
  // readers), Command (controller writers, plant and orchestrator readers), Grant. Even both
  // matches did not prove delivery once (a Command{0} the orchestrator never got), so every step
  // stream must also have carried a hello to its readers: State (the plant's, before the start),
  // Command (each controller's), Grant (the orchestrator's, sent below until the start).
  if (!contains(state_reader_.matched_writer_ids(), kPlantId)) why << "plant (orchestrator's state reader not matched) ";
  else if (!heard_plant_) why << "plant (no hello on its state at the orchestrator yet) ";
  const auto command_writers = command_reader_.matched_writer_ids();
  for (const auto& id : required_) {
    auto a = announced_.find(id);
    if (a == announced_.end()) {
      why << id << " (not announced) ";
    } else if (!a->second.ready) {
      why << id << " (not matched) ";
    } else if (plant != announced_.end() && !contains(plant->second.state_readers, id)) {
      why << id << " (plant state not yet matched) ";
    } else if (plant != announced_.end() && !contains(plant->second.command_writers, id)) {
      why << id << " (no hello on its commands at the plant yet) ";
    } else if (!contains(command_writers, id) || !heard_.count(id)) {
      why << id << " (no hello on its commands at the orchestrator yet) ";
    }
  }
  if (!contains(grant_writer_.matched_reader_ids(), kPlantId)) why << "plant (grant writer not matched) ";
  *missing = why.str();
  return missing->empty();
}

void OrchestratorNode::start() {
  started_s_ = wall_seconds();
  not_alive_.clear();  // endpoints come and go while the barrier waits; a loss counts from now
  // Only now: a second orchestrator of a live run id gives up before this, and must not make
  // `ffsr ctl --run ID` find its folder instead of the live run's.
  try {
    remember_run(options_.run_id, options_.out_dir);
  } catch (const std::exception& e) {  // `ffsr ctl --run DIR` still works
    spdlog::warn("orchestrator: {}", e.what());
  }
  mode_ = options_.start_paused ? Mode::Paused : Mode::Running;
  next_phase_ = scenario_.phases.front().name;
  wire::GrantMsg g;
  g.header = wire::Header{options_.run_id, 0, -1, 0, kOrchestratorId};
  g.next_phase = next_phase_;
  g.next_assignment = assignment_for(next_phase_, 0);
  g.next_actions = plant_actions(scenario_, next_phase_);
  attach_roster(g);
  grant_writer_.write(g);
  plant_deadline_s_ = started_s_ + scenario_.runtime.step_timeout_s + 1.0;  // State{0}
  grant_sent_s_ = started_s_;
  json who = json::object();
  for (const auto& [id, a] : announced_) who[id] = {{"role", a.role}, {"pid", a.pid}, {"host", a.host}};
  log_event("start", 0, {{"participants", who}, {"paused", options_.start_paused},
                         {"barrier_wall_s", started_s_ - created_s_}});
}

// ---------------------------------------------------------------- the step

void OrchestratorNode::handle_state(wire::StateMsg& state) {
  if (mode_ == Mode::Ended) return;
  if (is_hello(state.header, options_.run_id) && state.header.writer_id == kPlantId) {
    heard_plant_ = true;  // the plant's hello: its State stream reaches this reader
    return;
  }
  if (auto why = check_header(state.header, options_.run_id, 0, last_state_step_ + 1)) {
    reject(state.header.writer_id, wire::topic_name<wire::StateMsg>(), "state " + *why);
    return;
  }
  if (state.header.writer_id != kPlantId) {
    reject(state.header.writer_id, wire::topic_name<wire::StateMsg>(), "state from a participant that is not the plant");
    return;
  }
  const int64_t k = state.header.step;
  if (k > 0 && grant_) {  // what the plant applied over step k-1: the revision it says it applied
    const uint32_t r = state.applied_grant_revision;
    if (r >= granted_sources_.size())
      reject(kPlantId, wire::topic_name<wire::StateMsg>(), "state says it applied revision " + std::to_string(r) + " of grant " + std::to_string(k - 1) +
                              ", which was never sent");
    const auto& applied = granted_sources_[std::min<size_t>(r, granted_sources_.size() - 1)];
    for (const auto& src : applied) extend_span(assignment_log_[src.channel], source_name(src), k - 1);
    auto previous = steps_.find(k - 1);
    if (previous != steps_.end()) previous->second.applied = applied;
  }
  extend_span(phase_log_, state.phase, k);

  last_state_step_ = k;
  last_state_ = state;
  grant_.reset();
  StepCommands& sc = steps_[k];
  sc.have_state = true;
  sc.assignment = state.assignment;
  sc.deadline_s = wall_seconds() + scenario_.runtime.step_timeout_s;
  for (auto it = sc.received.begin(); it != sc.received.end();) {  // early arrivals, judged now
    if (expected_at(sc, it->first)) {
      ++it;
      continue;
    }
    reject(it->first, wire::topic_name<wire::CommandMsg>(), "command from a controller not assigned at step " + std::to_string(k));
    it = sc.received.erase(it);
  }

  if (end_if_diverged(true)) return;
  const PhaseMachine::Decision d = phases_.evaluate(k, state.plant);
  if (d.switched) {
    phase_log_.back().ended_by = d.reason;
    const auto& p = state.plant;
    log_event("phase", k, {{"from", state.phase}, {"to", d.next}, {"first_step", k + 1}, {"reason", d.reason},
                           {"ee_position_m", p.end_effector_position_m}, {"ee_velocity_m_s", p.end_effector_velocity_m_s},
                           {"base_angular_velocity_rad_s", p.base_angular_velocity_rad_s}});
  }
  next_phase_ = d.next;
  if (d.next == "end") {
    recorder_.state(last_state_);
    finish("completed", "phase " + last_state_.phase + " " + d.reason);
    return;
  }
  if (step_time_s(k, scenario_.dt_s) >= scenario_.max_time_s - 0.5 * scenario_.dt_s) {
    recorder_.state(last_state_);
    finish("completed", "max_time_s reached");
    return;
  }
  if (run_to_ns_ && last_state_.header.t_ns >= *run_to_ns_) {
    run_to_ns_.reset();
    mode_ = Mode::Paused;
    log_event("pause", k, {{"reason", "run-to reached"}});
  }
  maybe_grant();  // first: the grant is on the step's critical path, the recording is not
  recorder_.state(last_state_);
  flush_commands();
  trace_.mark(k, "state_done");  // guards evaluated, grant sent, state queued for recording
  for (const auto& id : participants_of(state.assignment)) {  // named again after it was lost
    auto g = gone_.find(id);
    if (g == gone_.end() || dead_.count(id)) continue;
    fault(id, g->second.kind, k, g->second.detail);
    if (mode_ == Mode::Ended) return;
  }
}

/// The plant stopped integrating: the run ends `error` with its message, once its last state is
/// in the record (a state past it never comes). `record_last_state`: last_state_ is being handled
/// now and not recorded yet.
bool OrchestratorNode::end_if_diverged(bool record_last_state) {
  if (!diverged_ || mode_ == Mode::Ended || last_state_step_ < diverged_->second) return false;
  if (record_last_state) recorder_.state(last_state_);
  finish("error", diverged_->first.message());
  return true;
}

void OrchestratorNode::maybe_grant() {
  if (mode_ != Mode::Running || grant_ || last_state_step_ < 0 || next_phase_ == "end") return;
  if (grant_budget_ == 0) {
    grant_budget_ = -1;
    mode_ = Mode::Paused;
    log_event("pause", last_state_step_, {{"reason", "step budget used"}});
    return;
  }
  send_grant();
  if (grant_budget_ > 0) --grant_budget_;
}

void OrchestratorNode::send_grant() {
  const int64_t k = last_state_step_;
  wire::GrantMsg g;
  g.header = wire::Header{options_.run_id, 0, k, step_time_ns(k, scenario_.dt_s), kOrchestratorId};
  g.sources = sources_for(last_state_.assignment);
  g.next_phase = next_phase_;
  g.next_assignment = assignment_for(next_phase_, k + 1);
  g.next_actions = plant_actions(scenario_, next_phase_);
  attach_roster(g);
  grant_ = g;
  granted_sources_ = {g.sources};
  trace_.mark(k, "grant_write_begin");
  grant_writer_.write(g);
  trace_.mark(k, "grant_write_end");
  grant_sent_s_ = wall_seconds();
  plant_deadline_s_ = grant_sent_s_ + scenario_.runtime.step_timeout_s;
}

std::vector<wire::ChannelSource> OrchestratorNode::sources_for(const wire::Assignment& assignment) const {
  std::vector<wire::ChannelSource> sources;
  for (const auto& ca : assignment) {
    std::string who = ca.active;
    if (dead_.count(who)) {  // the channel's fault policy decided a substitute
      auto it = overrides_.find(ca.channel);
      who = it != overrides_.end() ? it->second : kHoldSource;
    }
    sources.push_back(channel_source(ca.channel, who));
  }
  return sources;
}

wire::Assignment OrchestratorNode::assignment_for(const std::string& phase, int64_t step) {
  // Live swaps due by this step take effect now, and for the rest of the run.
  for (const auto& [channel, controller] : take_due_swaps(pending_, step, overrides_))
    log_event("assign", step, {{"channel", channel}, {"controller", controller}, {"first_step", step}});
  return effective_assignment(scenario_, *scenario_.find_phase(phase), overrides_, extra_shadows_, dead_);
}

// ---------------------------------------------------------------- commands

bool OrchestratorNode::expected_at(const StepCommands& sc, const std::string& id) const {
  return takes_part(sc.assignment, id) && !dead_.count(id);
}

bool OrchestratorNode::step_complete(const StepCommands& sc) const {
  if (!sc.have_state) return false;
  for (const auto& id : participants_of(sc.assignment))
    if (!dead_.count(id) && !sc.received.count(id)) return false;
  return true;
}

void OrchestratorNode::handle_command(wire::CommandMsg& cmd) {
  if (mode_ == Mode::Ended && !draining_) return;
  const std::string id = cmd.header.writer_id;
  const int64_t k = cmd.header.step;
  if (is_hello(cmd.header, options_.run_id)) {  // a controller's
    heard_.insert(id);
    return;
  }
  if (id == options_.drop.controller && k == options_.drop.step) {
    spdlog::warn("orchestrator: dropping the command of {} for step {} (--inject)", id, k);
    return;
  }
  if (cmd.header.run_id != options_.run_id) return reject(id, wire::topic_name<wire::CommandMsg>(), "command from another run (" + cmd.header.run_id + ")");
  if (cmd.header.epoch != 0) return reject(id, wire::topic_name<wire::CommandMsg>(), "command from epoch " + std::to_string(cmd.header.epoch));
  if (!scenario_.find_controller(id)) return reject(id, wire::topic_name<wire::CommandMsg>(), "command from a stranger (not a controller of this scenario)");
  if (dead_.count(id)) return reject(id, wire::topic_name<wire::CommandMsg>(), "command from a controller already declared faulty");
  const bool open = steps_.count(k) > 0;
  if (k > last_state_step_ + 1) return reject(id, wire::topic_name<wire::CommandMsg>(), "command from the future (newest state is step " + std::to_string(last_state_step_) + ")");
  if (k <= last_state_step_ && !open) return reject(id, wire::topic_name<wire::CommandMsg>(), "stale command for step " + std::to_string(k));
  StepCommands& sc = steps_[k];
  if (sc.received.count(id)) return reject(id, wire::topic_name<wire::CommandMsg>(), "duplicate command for step " + std::to_string(k));
  if (auto why = check_command_content(cmd, scenario_.robot)) {
    reject(id, wire::topic_name<wire::CommandMsg>(), "command " + *why);
    if (!sc.have_state || expected_at(sc, id)) fault(id, "misbehaving", k, *why);
    return;
  }
  if (sc.have_state && !expected_at(sc, id))
    return reject(id, wire::topic_name<wire::CommandMsg>(), "command from a controller not assigned at step " + std::to_string(k));
  sc.received[id] = std::move(cmd);
  if (grant_ && k == last_state_step_)  // the plant can only be slow once it has what it needs
    plant_deadline_s_ = std::max(plant_deadline_s_, wall_seconds() + scenario_.runtime.step_timeout_s);
}

const char* OrchestratorNode::role_of(const StepCommands& sc, const std::string& id) {
  if (sc.applied) {
    for (const auto& src : *sc.applied)
      if (src.kind == wire::SourceKind::Controller && src.controller == id) return "active";
  }
  return is_active(sc.assignment, id) ? "unapplied" : "shadow";
}

void OrchestratorNode::flush_commands() {
  while (!steps_.empty()) {
    auto it = steps_.begin();
    if (!step_complete(it->second) || !it->second.applied) return;
    const double t = step_time_s(it->first, scenario_.dt_s);
    for (const auto& [id, cmd] : it->second.received) {
      const char* role = role_of(it->second, id);
      recorder_.command(cmd, role, t);
      recorder_.diagnostics(cmd, role, t);
    }
    steps_.erase(it);
  }
}

void OrchestratorNode::reject(const std::string& id, const char* topic, const std::string& reason) {
  // The wire layer has let the sample through, so it came from the participant pinned to `id`.
  wire::Sender sender{domain_.pinned_guid(id), "", id, id, "", 0};
  auto a = announced_.find(id);
  if (a != announced_.end()) {
    sender.host = a->second.host;
    sender.pid = a->second.pid;
  }
  domain_.reject(sender, topic, reason);
}

void OrchestratorNode::log_new_rejections() {
  // Intruders on the topics only this orchestrator writes: every sample there is someone else's.
  std::vector<wire::Sender> from;
  const auto grants = grant_watch_.take(&from);
  for (size_t i = 0; i < grants.size(); ++i)
    domain_.reject(from[i], wire::topic_name<wire::GrantMsg>(),
                   "a grant for step " + std::to_string(grants[i].header.step) + " not written by this orchestrator");
  from.clear();
  const size_t statuses = status_watch_.take(&from).size();
  for (size_t i = 0; i < statuses; ++i)
    domain_.reject(from[i], wire::topic_name<wire::RunStatusMsg>(), "a run status not written by this orchestrator");
  // One event per sender, at its first rejection; the summary counts them all.
  std::string twin;
  for (const auto& r : domain_.new_rejected_senders()) {
    log_event("rejected", last_state_step_, {{"sender", r.sender.name()}, {"participant_guid", r.sender.participant_guid},
                                             {"writer_guid", r.sender.writer_guid}, {"claims", r.sender.claimed_id}, {"host", r.sender.host},
                                             {"pid", r.sender.pid}, {"topic", r.by_topic.begin()->first},
                                             {"reason", r.first_reason}});
    if (r.sender.name() == kOrchestratorId) twin = r.sender.describe();
  }
  // Another orchestrator writes in this run's partition, so a run with this id is live (started
  // by hand: `ffsr run` checks before it starts anything). Not started yet, this one leaves it be.
  if (mode_ == Mode::Waiting && !twin.empty())
    finish("error", "run " + options_.run_id + " is already live: another orchestrator, " + twin +
                        ", writes in its partition; not starting a second run with that id");
}

std::vector<wire::Pin> OrchestratorNode::roster() const {
  // Only the run's own participants: a stranger may be pinned here too (to be named when it is
  // rejected), but the plant must never count its samples.
  std::vector<wire::Pin> pins;
  for (const auto& p : domain_.pins())
    if (p.participant_id == kPlantId || p.participant_id == kOrchestratorId || scenario_.find_controller(p.participant_id))
      pins.push_back(p);
  return pins;
}

void OrchestratorNode::attach_roster(wire::GrantMsg& grant) {
  // The plant counts a controller's commands only once this orchestrator has named its
  // participant: a standby, a swap or a shadow started late is in the grant before the
  // assignment that first names it, so before its first command.
  std::vector<wire::Pin> pins = roster();
  if (pins == roster_sent_) return;
  grant.roster = pins;
  roster_sent_ = std::move(pins);
}

// ---------------------------------------------------------------- faults

void OrchestratorNode::fault(const std::string& participant, const std::string& kind, int64_t step, const std::string& detail) {
  if (mode_ == Mode::Ended || dead_.count(participant)) return;
  if (participant == kPlantId) {  // nothing can stand in for the physics
    json record = {{"participant", kPlantId}, {"kind", kind}, {"step", step}, {"policy", "abort"}, {"detail", detail},
                   {"channels", json::array()}, {"wall_time_s", wall_seconds() - started_s_}, {"unix_time_s", unix_seconds()}};
    faults_.push_back(record);
    log_event("fault", step, record);
    finish("fault", "plant " + kind + " at step " + std::to_string(step) + ": " + detail);
    return;
  }
  // The channels it was driving at that step (directly, or as a failover substitute).
  std::vector<std::string> channels;
  auto sc = steps_.find(step);
  const wire::Assignment& assignment = sc != steps_.end() && sc->second.have_state ? sc->second.assignment : last_state_.assignment;
  for (const auto& src : sources_for(assignment))
    if (src.kind == wire::SourceKind::Controller && src.controller == participant) channels.push_back(src.channel);
  dead_.insert(participant);

  json record = {{"participant", participant}, {"kind", kind}, {"step", step}, {"detail", detail},
                 {"channels", channels}, {"wall_time_s", wall_seconds() - started_s_}, {"unix_time_s", unix_seconds()}};
  std::string policies;
  for (const auto& ch : channels) {
    const ChannelSpec& spec = scenario_.channels.at(ch);
    policies += (policies.empty() ? "" : ",") + std::string(policy_name(spec.fault_policy));
    switch (spec.fault_policy) {
      case FaultPolicy::Abort: break;
      case FaultPolicy::Hold: overrides_[ch] = kHoldSource; break;
      case FaultPolicy::Zero: overrides_[ch] = kZeroSource; break;
      case FaultPolicy::Failover:
        if (dead_.count(spec.standby) || gone_.count(spec.standby) || participant == spec.standby) {
          record["policy"] = "failover";
          record["detail"] = detail + "; standby " + spec.standby + " unavailable";
          faults_.push_back(record);
          log_event("fault", step, record);
          finish("fault", participant + " " + kind + " at step " + std::to_string(step) + " (" + detail +
                              "), and the standby " + spec.standby + " is unavailable");
          return;
        }
        overrides_[ch] = spec.standby;
        record["handover_step"] = step;
        record["standby"] = spec.standby;
        break;
    }
    if (spec.fault_policy == FaultPolicy::Abort) {
      record["policy"] = "abort";
      faults_.push_back(record);
      log_event("fault", step, record);
      finish("fault", participant + " " + kind + " at step " + std::to_string(step) + ": " + detail);
      return;
    }
  }
  record["policy"] = channels.empty() ? "dropped (shadow)" : policies;
  faults_.push_back(record);
  log_event("fault", step, record);
  spdlog::warn("orchestrator: {} {} at step {}: {} -> {}", participant, kind, step, detail, record["policy"].get<std::string>());
  if (grant_ && !channels.empty()) {  // the plant is waiting at this step: tell it what to apply instead
    grant_->revision += 1;
    grant_->sources = sources_for(last_state_.assignment);
    granted_sources_.push_back(grant_->sources);
    grant_->next_assignment = assignment_for(next_phase_, last_state_step_ + 1);
    grant_->roster.clear();
    attach_roster(*grant_);
    grant_writer_.write(*grant_);
    plant_deadline_s_ = wall_seconds() + scenario_.runtime.step_timeout_s;
    log_event("grant_revised", last_state_step_, {{"revision", grant_->revision}});
  }
  flush_commands();
}

void OrchestratorNode::on_liveliness(const std::string& id, bool alive, const wire::Sender& writer) {
  std::lock_guard<std::mutex> lock(mu_);
  if (mode_ == Mode::Ended || (id != kPlantId && !scenario_.find_controller(id))) return;
  const bool was_lost = not_alive_.count(id) > 0;
  if (alive == !was_lost) return;  // another reader's report of the same change
  if (alive) {
    not_alive_.erase(id);
  } else {
    not_alive_[id] = wall_seconds();
  }
  if (mode_ != Mode::Waiting && !dead_.count(id))
    log_event("liveliness", last_state_step_, {{"participant", id}, {"alive", alive}, {"writer_guid", writer.writer_guid}});
}

bool OrchestratorNode::takes_part_now(const std::string& id) const {
  if (last_state_step_ < 0) return required_.count(id) > 0;  // the start grant's assignment
  return takes_part(last_state_.assignment, id) || (grant_ && takes_part(grant_->next_assignment, id));
}

void OrchestratorNode::lost(const std::string& id, const std::string& kind, const std::string& detail) {
  if (mode_ == Mode::Ended || dead_.count(id) || (id != kPlantId && !scenario_.find_controller(id))) return;
  if (mode_ == Mode::Waiting) {
    if (id == kPlantId || required_.count(id)) finish("error", id + " " + kind + " before the start: " + detail);
    return;
  }
  if (id == kPlantId || takes_part_now(id)) {
    fault(id, kind, std::max<int64_t>(0, last_state_step_), detail);
    return;
  }
  if (gone_.count(id)) return;
  gone_[id] = Gone{kind, detail};
  log_event("left", last_state_step_, {{"participant", id}, {"kind", kind}, {"detail", detail}});
}

void OrchestratorNode::judge_liveliness(double now) {
  // After a stall of this process, its lease checks ran before it heard the backlog of samples
  // that were sent while it slept: give every peer two leases to be heard again.
  const double lease_s = scenario_.runtime.liveliness_lease_s;
  if (now - resumed_s_ < 2 * lease_s + 0.25) return;
  for (auto it = not_alive_.begin(); it != not_alive_.end();) {
    auto heard = heard_s_.find(it->first);
    if (dead_.count(it->first) || gone_.count(it->first) || (heard != heard_s_.end() && heard->second > it->second)) {
      ++it;  // judged already, or alive after all
      continue;
    }
    const std::string id = it->first;
    std::ostringstream d;
    d << "its DDS liveliness (lease " << lease_s << " s) was lost " << now - it->second << " s ago: dead, stopped or cut off";
    ++it;
    lost(id, "lost_liveliness", d.str());
    if (mode_ == Mode::Ended) return;
  }
}

void OrchestratorNode::forgive_own_stall(double now, double stalled_s) {
  resumed_s_ = now;
  const double timeout_s = scenario_.runtime.step_timeout_s;
  for (auto& [k, sc] : steps_) sc.deadline_s = std::max(sc.deadline_s, now + timeout_s);
  plant_deadline_s_ = std::max(plant_deadline_s_, now + timeout_s);
  for (auto& [id, t] : not_alive_) t = std::max(t, now);  // to be heard from after now, or lost
  if (stalled_s > 0.5 * timeout_s) {
    spdlog::warn("orchestrator: did not run for {:.2f} s (stopped or starved); every deadline starts again now", stalled_s);
    log_event("orchestrator_stalled", last_state_step_, {{"stalled_s", stalled_s}});
  }
}

// ---------------------------------------------------------------- housekeeping

void OrchestratorNode::tick(double now) {
  const double stalled_s = last_tick_s_ > 0 ? now - last_tick_s_ : 0;
  last_tick_s_ = now;
  // The loop ticks every 2 ms: a gap this long means this process did not run.
  if (stalled_s > 0.1 && (mode_ == Mode::Running || mode_ == Mode::Paused)) forgive_own_stall(now, stalled_s);
  log_new_rejections();
  if (mode_ != Mode::Ended) {
    if (auto e = recorder_.io_error()) {  // the record is incomplete from here on: stop at once
      log_event("io_error", last_state_step_, {{"path", e->path}, {"error", e->cause}});
      finish("error", e->message);
      return;
    }
  }
  if (mode_ == Mode::Waiting) {
    if (now - last_hello_s_ >= 0.01) {  // the loop ticks every 2 ms
      wire::GrantMsg hello;             // step -1 and no next phase: not the start grant
      hello.header = hello_header(options_.run_id, kOrchestratorId);
      grant_writer_.write(hello);
      last_hello_s_ = now;
    }
    std::string missing;
    if (barrier(&missing)) {
      start();
    } else if (!options_.debug && now - created_s_ > scenario_.runtime.start_timeout_s) {
      finish("error", "start barrier not met within " + std::to_string(scenario_.runtime.start_timeout_s) + " s: waiting for " + missing);
    }
    return;
  }
  if (mode_ == Mode::Ended) return;
  if (!options_.debug) {
    judge_liveliness(now);
    if (mode_ == Mode::Ended) return;
    // The plant says hello every kPlantIdleHello_s while a step waits: silence means it is dead
    // or stopped, whatever else is missing.
    auto plant = heard_s_.find(kPlantId);
    const double plant_heard_s = std::max({plant != heard_s_.end() ? plant->second : 0.0, started_s_, resumed_s_});
    if (now - plant_heard_s > std::max(scenario_.runtime.step_timeout_s, 3 * kPlantIdleHello_s)) {
      std::ostringstream d;
      d << "nothing from the plant (no state, no hello) for " << now - plant_heard_s << " s";
      fault(kPlantId, "timeout", last_state_step_ + 1, d.str());
      return;
    }
    for (const auto& [k, sc] : steps_) {
      if (!sc.have_state || now < sc.deadline_s || step_complete(sc)) continue;
      // Only a plant heard from since the deadline proves that State{k} was out and the
      // controllers are the late ones; a silent plant is judged above.
      if (plant_heard_s <= sc.deadline_s) break;
      std::vector<std::string> missing;
      for (const auto& id : participants_of(sc.assignment))
        if (!dead_.count(id) && !sc.received.count(id)) missing.push_back(id);
      const int64_t step = k;  // fault() may complete and erase this step
      std::ostringstream d;
      d << "no command for step " << step << " within " << scenario_.runtime.step_timeout_s << " s";
      for (const auto& id : missing) {
        fault(id, "timeout", step, d.str());
        if (mode_ == Mode::Ended) return;
      }
      break;  // steps_ has changed: look again at the next tick
    }
    // The plant is late only if it holds the grant and every command the grant names.
    // (A step no longer in steps_ was complete: every command arrived.)
    const bool awaiting_state = grant_ || last_state_step_ < 0;
    bool plant_has_all = true;
    if (grant_) {
      auto sc = steps_.find(last_state_step_);
      for (const auto& src : grant_->sources)
        if (src.kind == wire::SourceKind::Controller && sc != steps_.end() && !sc->second.received.count(src.controller))
          plant_has_all = false;
    }
    if (awaiting_state && plant_has_all && now > plant_deadline_s_) {
      // The plant is alive and says it lacks commands this orchestrator did receive: their
      // writers died mid-write. They are the faulty ones; each channel's policy applies.
      auto reported = grant_ ? plant_missing_.find(last_state_step_) : plant_missing_.end();
      if (reported != plant_missing_.end()) {
        if (plant_heard_s <= plant_deadline_s_) return;  // alive past the deadline, or judged silent above
        const int64_t step = last_state_step_;
        const std::vector<std::string> missing = reported->second;
        plant_missing_.erase(reported);
        for (const auto& id : missing) {
          fault(id, "timeout", step, "its command for step " + std::to_string(step) +
                                         " reached the orchestrator but not the plant (the controller stopped while sending)");
          if (mode_ == Mode::Ended) return;
        }
        return;
      }
      const int64_t k = last_state_step_ + 1;
      std::ostringstream d;
      d << "no state for step " << k << " within " << scenario_.runtime.step_timeout_s << " s of its grant";
      fault(kPlantId, "timeout", k, d.str());
      return;
    }
  }
  if (now - last_status_s_ > 0.1) publish_status();
}

void OrchestratorNode::log_event(const std::string& kind, int64_t step, json fields) {
  json e = {{"kind", kind}, {"step", step}, {"t_s", step >= 0 ? step_time_s(step, scenario_.dt_s) : 0.0}};
  for (auto& [key, value] : fields.items()) e[key] = value;
  recorder_.event(e);
  wire::EventMsg msg{wire::Header{options_.run_id, 0, step, step >= 0 ? step_time_ns(step, scenario_.dt_s) : 0, kOrchestratorId},
                     kind, e.dump()};
  event_writer_.write(msg);
}

void OrchestratorNode::publish_status() {
  last_status_s_ = wall_seconds();
  wire::RunStatusMsg s;
  s.run_id = options_.run_id;
  s.step = last_state_step_;
  s.sim_time_s = last_state_step_ >= 0 ? step_time_s(last_state_step_, scenario_.dt_s) : 0;
  s.wall_time_s = started_s_ > 0 ? (mode_ == Mode::Ended ? ended_s_ : last_status_s_) - started_s_ : 0;
  s.phase = last_state_.phase;
  s.mode = mode_name();
  s.end_reason = end_reason_;
  s.assignment = last_state_.assignment;
  if (mode_ != Mode::Ended && last_state_step_ >= 0) s.guard = phases_.waiting_for(last_state_step_, last_state_.plant);
  status_writer_.write(s);
}

const char* OrchestratorNode::mode_name() const {
  switch (mode_) {
    case Mode::Waiting: return "waiting";
    case Mode::Ended: return draining_ ? "draining" : "ended";
    default: break;
  }
  if (last_state_step_ < 0) return "starting";  // the start grant is out, State{0} not yet in
  return mode_ == Mode::Running ? "running" : "paused";
}

int64_t OrchestratorNode::decided_through() const { return last_state_step_ + (grant_ ? 1 : 0); }

std::string OrchestratorNode::reply_to(const wire::ControlRequestMsg& req) {
  const auto& a = req.args;
  auto number = [&](size_t i) -> double {
    if (i >= a.size()) throw std::runtime_error("missing argument");
    return std::stod(a[i]);
  };
  try {
    if (draining_) {  // a completed run, still taking shadows' last commands (finish())
      if (req.verb == "stop") {
        conclude();
        return "completed; the wait for shadows' last commands cut short";
      }
      if (req.verb != "status") return "error: the run has ended (" + end_reason_ + "; draining shadows' last commands)";
    } else if (mode_ == Mode::Ended) {
      return "error: the run has ended (" + end_reason_ + ")";
    }
    if (req.verb == "status") {
      std::ostringstream s;
      s << "step " << last_state_step_ << ", t " << step_time_s(std::max<int64_t>(0, last_state_step_), scenario_.dt_s)
        << " s, phase " << last_state_.phase << ", mode "
        << mode_name();
      for (const auto& ca : last_state_.assignment) {
        if (channel_width(scenario_.robot, ca.channel) == 0) continue;  // a channel this spacecraft lacks
        s << ", " << ca.channel << "=" << ca.active;
        for (const auto& sh : ca.shadows) s << " (shadow " << sh << ")";
      }
      return s.str();
    }
    if (req.verb == "lost") {  // the launcher saw a child exit or stop: PARTICIPANT KIND DETAIL
      if (a.size() < 3) return "error: lost needs PARTICIPANT KIND DETAIL";
      if (options_.debug && a[1] == "stopped") return "ignored under --debug (a stopped process may sit in a debugger)";
      lost(a[0], a[1], a[2]);
      return "noted: " + a[0] + " " + a[1];
    }
    if (mode_ == Mode::Waiting && req.verb != "stop") return "error: the run has not started yet";
    if (req.verb == "pause") {
      mode_ = Mode::Paused;
      return "paused at step " + std::to_string(last_state_step_);
    }
    if (req.verb == "resume") {
      mode_ = Mode::Running;
      grant_budget_ = -1;
      maybe_grant();
      return "running from step " + std::to_string(last_state_step_);
    }
    if (req.verb == "step") {
      const long n = static_cast<long>(number(0));
      if (n < 1) return "error: step needs a count >= 1";
      grant_budget_ = n;
      mode_ = Mode::Running;
      maybe_grant();
      return "stepping " + std::to_string(n) + " steps from step " + std::to_string(last_state_step_);
    }
    if (req.verb == "run_to") {
      const double t = number(0);
      run_to_ns_ = static_cast<int64_t>(std::llround(t * 1e9));
      grant_budget_ = -1;
      mode_ = Mode::Running;
      maybe_grant();
      return "running to t = " + a[0] + " s";
    }
    if (req.verb == "stop") {
      finish("stopped", "ffsr ctl stop");
      return "stopped";
    }
    if (req.verb == "assign" || req.verb == "shadow" || req.verb == "unshadow") {
      if (a.size() < 2) return "error: " + req.verb + " needs CHANNEL CONTROLLER_ID";
      const std::string& channel = a[0];
      const std::string& id = a[1];
      if (!scenario_.channels.count(channel)) return "error: unknown channel " + channel;
      if (!scenario_.find_controller(id)) return "error: " + id + " is not a controller of this scenario";
      if (req.verb == "unshadow") {
        extra_shadows_[channel].erase(id);
        return id + " no longer shadows " + channel + " from step " + std::to_string(decided_through() + 1);
      }
      if (dead_.count(id)) return "error: " + id + " has been declared faulty";
      auto ann = announced_.find(id);
      if (ann == announced_.end() || !ann->second.ready) return "error: " + id + " has not announced itself ready";
      if (!contains(ann->second.channels, channel)) return "error: " + id + " does not drive " + channel;
      auto plant = announced_.find(kPlantId);
      if (plant == announced_.end() || !contains(plant->second.state_readers, id))
        return "error: the plant's state has not reached " + id + " yet; try again";
      if (!contains(plant->second.command_writers, id) || !heard_.count(id))
        return "error: " + id + "'s commands have not reached the plant and the orchestrator yet; try again";
      if (req.verb == "shadow") {
        extra_shadows_[channel].insert(id);
        return id + " shadows " + channel + " from step " + std::to_string(decided_through() + 1);
      }
      int64_t at = decided_through() + 1;
      if (a.size() >= 3) {
        at = static_cast<int64_t>(number(2));
        if (at <= decided_through())
          return "error: step " + a[2] + " is already decided; the earliest is " + std::to_string(decided_through() + 1);
      }
      pending_.emplace(at, std::make_pair(channel, id));
      return channel + " moves to " + id + " at step " + std::to_string(at);
    }
    return "error: unknown verb " + req.verb;
  } catch (const std::exception& e) {
    return "error: bad argument for " + req.verb + ": " + e.what();
  }
}

json OrchestratorNode::summary() const {
  RunSummary run{options_.run_id, scenario_.name, options_.scenario_path, end_reason_, end_detail_};
  run.steps = std::max<int64_t>(0, last_state_step_);
  run.states_recorded = last_state_step_ + 1;
  run.dt_s = scenario_.dt_s;
  run.wall_time_s = started_s_ > 0 ? ended_s_ - started_s_ : 0;
  run.phases = &phase_log_;
  run.assignments = &assignment_log_;
  run.faults = faults_;
  for (const auto& r : domain_.rejections()) run.rejected_samples += r.samples;
  for (const auto& [id, a] : announced_)
    run.participants[id] = {{"role", a.role}, {"type", a.controller_type}, {"pid", a.pid}, {"host", a.host}};
  json s = summary_json(run);
  // Who sent them: every sender by its DDS participant, with the host and pid it advertises.
  json by_sender = json::array();
  for (const auto& r : domain_.rejections())
    by_sender.push_back({{"sender", r.sender.name()}, {"participant_guid", r.sender.participant_guid},
                         {"host", r.sender.host}, {"pid", r.sender.pid}, {"samples", r.samples}, {"topics", r.by_topic},
                         {"first_reason", r.first_reason}});
  s["rejected_by_sender"] = by_sender;
  return s;
}

void OrchestratorNode::finish(const std::string& reason, const std::string& detail) {
  if (mode_ == Mode::Ended) return;
  mode_ = Mode::Ended;
  ended_s_ = wall_seconds();
  end_reason_ = reason;
  end_detail_ = detail;
  wire::GrantMsg stop;
  stop.header = wire::Header{options_.run_id, 0, last_state_step_, 0, kOrchestratorId};
  stop.stop = true;
  grant_writer_.write(stop);
  // No step waits for a shadow, so one that runs behind still owes commands for the last steps
  // the plant integrated. A completed run takes them, a step timeout at most (the plant and the
  // active controllers are already done); its status says "draining" meanwhile, so that the
  // controllers, which leave on "ended", go on answering.
  if (reason == "completed" && awaiting_commands()) {
    draining_ = true;
    drain_until_s_ = ended_s_ + scenario_.runtime.step_timeout_s;
    publish_status();
    return;
  }
  conclude();
}

bool OrchestratorNode::awaiting_commands() const {
  for (const auto& [k, sc] : steps_) {
    if (k >= last_state_step_ || !sc.have_state) continue;  // the newest step was never integrated
    for (const auto& id : participants_of(sc.assignment))
      if (!dead_.count(id) && !sc.received.count(id)) return true;
  }
  return false;
}

void OrchestratorNode::conclude() {
  json drain;
  if (draining_) {
    drain = {{"wall_s", wall_seconds() - ended_s_}, {"complete", !awaiting_commands()}};
    draining_ = false;
  }
  const std::string reason = end_reason_, detail = end_detail_;
  // Commands still held are kept too. A step before the newest State was integrated (the plant
  // only publishes State{k+1} after applying step k), so its commands get the role of what was
  // applied; the newest step's never were applied.
  for (const auto& [k, sc] : steps_)
    for (const auto& [id, cmd] : sc.received) {
      const char* role = k >= last_state_step_ ? "unapplied" : role_of(sc, id);
      recorder_.command(cmd, role, step_time_s(k, scenario_.dt_s));
      if (k < last_state_step_) recorder_.diagnostics(cmd, role, step_time_s(k, scenario_.dt_s));
    }
  steps_.clear();
  log_new_rejections();
  json end = {{"end_reason", reason}, {"detail", detail}, {"unix_time_s", unix_seconds()}};
  if (!drain.is_null()) end["shadow_drain"] = drain;
  log_event("end", last_state_step_, end);
  publish_status();
  try {
    // A write that failed while the files were closed makes the run `error` after all.
    const json written = recorder_.finish(summary(), started_s_ > 0 ? started_s_ : created_s_);
    end_reason_ = written["end_reason"].get<std::string>();
    end_detail_ = written["end_detail"].get<std::string>();
  } catch (const std::exception& e) {
    end_reason_ = "error";
    end_detail_ = e.what();
  }
  if (end_reason_ != reason) publish_status();
  if (end_reason_ == "completed") spdlog::info("orchestrator: completed: {}", end_detail_);
  else spdlog::error("orchestrator: run ended {}: {}", end_reason_, end_detail_);
}

int OrchestratorNode::run() {
  while (true) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (g_stop_requested && mode_ != Mode::Ended) finish("stopped", "stop signal");
      if (draining_ && (g_stop_requested || wall_seconds() >= drain_until_s_)) conclude();
      if (mode_ == Mode::Ended && !draining_) break;
      if (!draining_) tick(wall_seconds());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  // Let the stop grant and the final status reach everyone before the participant goes.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  if (end_reason_ == "completed") return 0;
  if (end_reason_ == "fault") return 2;
  if (end_reason_ == "stopped") return 3;
  return 1;
}

}  // namespace ffsr

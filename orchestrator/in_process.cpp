// `ffsr run --in-process`: the plant, the phase sequence and every controller in one process,
// the same code as the lockstep runtime (PlantModel, PhaseMachine, effective_assignment,
// the controller classes, Recorder) with no middleware in between. For sweeps: no faults can
// happen, and no ctl commands are taken. Its state log is bit-identical to the multi-process
// run of the same scenario (tests/integration/test_in_process.py).
#include "in_process.hpp"

#include <algorithm>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <ctime>
#include <cstdio>
#include <cstdlib>

#include <nlohmann/json.hpp>

#include "ffsr/cli.hpp"
#include "ffsr/controller.hpp"
#include "ffsr/divergence.hpp"
#include "ffsr/phase_machine.hpp"
#include "ffsr/protocol.hpp"
#include "ffsr/recorder.hpp"
#include "plant_model.hpp"

namespace ffsr {

int run_in_process(const Scenario& scenario, const std::string& scenario_path, const std::string& run_id,
                   const std::string& out, bool mcap, bool quiet) {
  using nlohmann::json;
  PlantModel plant(scenario);
  Recorder recorder(out, scenario, mcap);
  PhaseMachine phases(scenario);
  std::map<std::string, std::unique_ptr<Controller>> laws;
  for (const auto& c : scenario.controllers) laws[c.id] = make_controller(scenario, c);

  std::map<std::string, std::string> overrides;
  PendingSwaps pending;  // the scenario's schedule
  for (const auto& s : scenario.schedule) pending.emplace(s.step, std::make_pair(s.channel, s.controller));
  auto assignment_for = [&](const std::string& phase, int64_t step) {
    for (const auto& [channel, controller] : take_due_swaps(pending, step, overrides))
      recorder.event({{"kind", "assign"}, {"step", step}, {"t_s", step_time_s(step, scenario.dt_s)}, {"channel", channel},
                      {"controller", controller}, {"first_step", step}});
    return effective_assignment(scenario, *scenario.find_phase(phase), overrides, {}, {});
  };

  std::vector<StepSpan> phase_log;
  std::map<std::string, std::vector<StepSpan>> assignment_log;

  const double started = wall_seconds();
  std::string phase = scenario.phases.front().name, end_reason = "completed", end_detail;
  wire::Assignment assignment = assignment_for(phase, 0);
  std::map<std::string, std::vector<double>> torques;
  for (const auto& ch : known_channels())
    torques[ch] = std::vector<double>(static_cast<size_t>(channel_width(scenario.robot, ch)), 0.0);
  std::vector<double>& wheel_torques = torques["wheels"];
  std::vector<double>& dipole = torques[kMagnetorquerChannel];
  std::vector<double> joint_torques;  // applied_joint_torques(torques), into a kept buffer
  const std::vector<double>& joints_channel = torques.at("joints");
  const auto joint_force = torques.find(kJointForceChannel);

  // What the loop derives from the assignment, made again only when it changes (a phase
  // switch, a scheduled swap): the participants in participants_of's order, their laws and
  // roles, and for each channel its torques and who drives it. Every step reuses these and
  // the messages below, so that a step allocates nothing of its own beyond the laws and the
  // plant's snapshot.
  struct Participant {
    std::string id;
    Controller* law = nullptr;
    std::string role;
    ControllerOutput out;
    wire::CommandMsg cmd;
  };
  std::vector<Participant> participants;
  struct ChannelPlan {
    std::vector<double>* torques = nullptr;
    std::vector<StepSpan>* spans = nullptr;
    int driver = -1;  // index into participants; -1: a channel the phase leaves out ($zero)
  };
  std::vector<ChannelPlan> plan;
  auto make_plan = [&] {
    const auto ids = participants_of(assignment);
    participants.resize(ids.size());
    for (size_t i = 0; i < ids.size(); ++i) {
      participants[i].id = ids[i];
      participants[i].law = laws.at(ids[i]).get();
      participants[i].role = is_active(assignment, ids[i]) ? "active" : "shadow";
    }
    plan.assign(assignment.size(), ChannelPlan{});
    for (size_t c = 0; c < assignment.size(); ++c) {
      const auto& ca = assignment[c];
      plan[c].torques = &torques[ca.channel];
      plan[c].spans = &assignment_log[ca.channel];
      if (ca.active == kZeroSource) continue;
      const auto it = std::find(ids.begin(), ids.end(), ca.active);
      plan[c].driver = it == ids.end() ? -2 : static_cast<int>(it - ids.begin());
    }
  };
  make_plan();
  std::vector<std::string> actions = plant_actions(scenario, phase);

  int64_t k = 0;
  plant.step_latch(actions, k, scenario.dt_s);
  // The plant server's divergence check and event, in the same order: the diverged state is
  // recorded, then the event, then the run ends `error`.
  auto end_diverged = [&](const Divergence& d, int64_t last_state_step) {
    json fields = d.fields();
    fields["last_state_step"] = last_state_step;
    json e = {{"kind", "diverged"}, {"step", d.step}, {"t_s", step_time_s(d.step, scenario.dt_s)}};
    e.update(fields);
    recorder.event(e);
    end_reason = "error";
    end_detail = d.message();
  };
  wire::StateMsg state;
  state.assignment = assignment;
  ControllerInput in;
  in.plant = &state.plant;
  wire::Assignment next;
  for (;; ++k) {
    state.header.run_id = run_id;
    state.header.epoch = 0;
    state.header.step = k;
    state.header.t_ns = step_time_ns(k, scenario.dt_s);
    state.header.writer_id = kPlantId;
    state.phase = phase;
    state.plant = plant.snapshot();
    recorder.state(state);
    extend_span(phase_log, phase, k);
    if (auto diverged = check_divergence(scenario, state.plant, k)) {
      end_diverged(*diverged, k);
      break;
    }

    const PhaseMachine::Decision d = phases.evaluate(k, state.plant);
    const double t = step_time_s(k, scenario.dt_s);
    if (d.switched) {
      phase_log.back().ended_by = d.reason;
      recorder.event({{"kind", "phase"}, {"step", k}, {"t_s", t}, {"from", phase}, {"to", d.next}, {"first_step", k + 1},
                      {"reason", d.reason}});
    }
    if (d.next == "end") {
      end_detail = "phase " + phase + " " + d.reason;
      break;
    }
    if (t >= scenario.max_time_s - 0.5 * scenario.dt_s) {
      end_detail = "max_time_s reached";
      break;
    }
    if (auto e = recorder.io_error()) {  // the record is incomplete from here on
      end_reason = "error";
      end_detail = e->message;
      break;
    }
    // Every controller taking part answers State{k} (the last state of the run gets no
    // answer: it is never integrated); only the active ones are applied.
    in.step = k;
    in.time_s = static_cast<double>(state.header.t_ns) * 1e-9;
    in.phase = phase;
    for (auto& p : participants) {
      ControllerOutput& o = p.out;
      o.recycle();  // empty, as a fresh output; the law may reuse last step's storage
      p.law->compute(in, o);
      wire::CommandMsg& cmd = p.cmd;
      fill_command(cmd, run_id, p.id, k, state.header.t_ns, o);
      if (auto why = check_command_content(cmd, scenario.robot))
        throw std::runtime_error("controller " + p.id + " at step " + std::to_string(k) + ": command " + *why);
      recorder.command(cmd, p.role, t);
      recorder.diagnostics(cmd, p.role, t);
    }

    for (size_t c = 0; c < assignment.size(); ++c) {
      const auto& ca = assignment[c];
      extend_span(*plan[c].spans, ca.active, k);
      if (plan[c].driver == -1) {  // a channel the phase leaves out
        std::fill(plan[c].torques->begin(), plan[c].torques->end(), 0.0);
        continue;
      }
      if (plan[c].driver == -2) throw std::runtime_error("no controller " + ca.active + " answers for " + ca.channel);
      const auto* values = command_values(participants[static_cast<size_t>(plan[c].driver)].cmd, ca.channel);
      if (!values) throw std::runtime_error("controller " + ca.active + " does not drive " + ca.channel);
      *plan[c].torques = *values;
    }
    // The assignment of step k+1: the same unless a swap is due or the phase changes
    // (effective_assignment is a function of the phase and the swaps made so far).
    bool changed = d.next != phase;
    for (const auto& [channel, controller] : take_due_swaps(pending, k + 1, overrides)) {
      recorder.event({{"kind", "assign"}, {"step", k + 1}, {"t_s", step_time_s(k + 1, scenario.dt_s)}, {"channel", channel},
                      {"controller", controller}, {"first_step", k + 1}});
      changed = true;
    }
    if (changed) next = effective_assignment(scenario, *scenario.find_phase(d.next), overrides, {}, {});
    joint_torques = joints_channel;
    if (joint_force != torques.end())
      for (size_t i = 0; i < joint_torques.size() && i < joint_force->second.size(); ++i) joint_torques[i] += joint_force->second[i];
    plant.set_torques(joint_torques, wheel_torques);
    plant.set_dipole(dipole);
    try {
      plant.advance_to(step_time_s(k + 1, scenario.dt_s));
    } catch (const std::exception& e) {
      end_diverged(integrator_failure(k + 1, e.what()), k);
      break;
    }
    if (d.next != phase) {
      phase = d.next;
      actions = plant_actions(scenario, phase);
    }
    if (changed && next != assignment) {
      assignment = next;
      state.assignment = assignment;
      make_plan();
    }
    plant.step_latch(actions, k + 1, scenario.dt_s);
    if (!quiet && (k + 1) % 1000 == 0)
      std::cout << "step " << k + 1 << "  t " << step_time_s(k + 1, scenario.dt_s) << " s  phase " << phase << "\r" << std::flush;
  }
  const double wall = wall_seconds() - started;
  recorder.event({{"kind", "end"}, {"step", k}, {"t_s", step_time_s(k, scenario.dt_s)}, {"end_reason", end_reason},
                  {"detail", end_detail}});
  RunSummary run{run_id, scenario.name, scenario_path, end_reason, end_detail};
  run.steps = k;
  run.states_recorded = k + 1;
  run.dt_s = scenario.dt_s;
  run.wall_time_s = wall;
  run.phases = &phase_log;
  run.assignments = &assignment_log;
  json s = summary_json(run);
  s["mode"] = "in-process";
  s = recorder.finish(s, started);
  if (!quiet) std::cout << "\n";
  return s["end_reason"] == "completed" ? 0 : 1;
}

}  // namespace ffsr

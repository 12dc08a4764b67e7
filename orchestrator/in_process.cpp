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
  int64_t k = 0;
  plant.step_latch(plant_actions(scenario, phase), k, scenario.dt_s);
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
  for (;; ++k) {
    wire::StateMsg state;
    state.header = wire::Header{run_id, 0, k, step_time_ns(k, scenario.dt_s), kPlantId};
    state.phase = phase;
    state.assignment = assignment;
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
    std::map<std::string, wire::CommandMsg> commands;
    for (const auto& id : participants_of(assignment)) {
      ControllerInput in{k, static_cast<double>(state.header.t_ns) * 1e-9, phase, &state.plant};
      ControllerOutput o;
      laws.at(id)->compute(in, o);
      wire::CommandMsg cmd;
      cmd.header = wire::Header{run_id, 0, k, state.header.t_ns, id};
      for (auto& [channel, values] : o.channels) cmd.channels.push_back(wire::ChannelCommand{channel, values});
      cmd.diagnostics = std::move(o.diagnostics);
      if (auto why = check_command_content(cmd, scenario.robot))
        throw std::runtime_error("controller " + id + " at step " + std::to_string(k) + ": command " + *why);
      const char* role = is_active(assignment, id) ? "active" : "shadow";
      recorder.command(cmd, role, t);
      recorder.diagnostics(cmd, role, t);
      commands[id] = std::move(cmd);
    }

    for (const auto& ca : assignment) {
      extend_span(assignment_log[ca.channel], ca.active, k);
      if (ca.active == kZeroSource) {  // a channel the phase leaves out
        std::fill(torques[ca.channel].begin(), torques[ca.channel].end(), 0.0);
        continue;
      }
      const auto* values = command_values(commands.at(ca.active), ca.channel);
      if (!values) throw std::runtime_error("controller " + ca.active + " does not drive " + ca.channel);
      torques[ca.channel] = *values;
    }
    const wire::Assignment next = assignment_for(d.next, k + 1);
    plant.set_torques(applied_joint_torques(torques), torques["wheels"]);
    plant.set_dipole(torques[kMagnetorquerChannel]);
    try {
      plant.advance_to(step_time_s(k + 1, scenario.dt_s));
    } catch (const std::exception& e) {
      end_diverged(integrator_failure(k + 1, e.what()), k);
      break;
    }
    phase = d.next;
    assignment = next;
    plant.step_latch(plant_actions(scenario, phase), k + 1, scenario.dt_s);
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

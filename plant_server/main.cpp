// ffsr-plant: the plant server process. Thin: parse, load, wire, run.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <cstdio>
#include <iostream>

#include "ffsr/cli.hpp"
#include "ffsr/protocol.hpp"
#include "ffsr/wire.hpp"
#include "plant_model.hpp"
#include "plant_node.hpp"

namespace {

const char* kUsage =
    "usage: ffsr-plant --scenario FILE --run-id ID [--secure KEYS_DIR] [--debug] [--inject drop-command:CONTROLLER@STEP|mute-hello]\n"
    "       ffsr-plant --scenario FILE --standalone-steps N   (Simbody alone, no middleware: prints steps/s)\n"
    "       ffsr-plant --scenario FILE --replay STATE_CSV      (the same, replaying a run's applied torques and phases)\n"
    "       ffsr-plant --scenario FILE --replay STATE_CSV --bare  (the integration alone: no State is filled)\n";

// The plant stepping alone, with no middleware: the benchmark's baseline. With a recorded
// state.csv it replays the torques that run applied and its phases (which arm the Chapter 5
// latch), so it does the same physics work and reaches the same states.
struct Recorded {
  std::vector<std::vector<double>> torques;  // [k]: applied over step k
  std::vector<std::string> phases;           // [k]: phase of step k (empty: no phase column)
};

Recorded replay_torques(const std::string& path, size_t n, size_t m) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  {
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) names.push_back(cell.substr(0, cell.find(" {")));
  }
  std::vector<size_t> columns;
  for (size_t i = 1; i <= n; ++i) columns.push_back(std::find(names.begin(), names.end(), "joint_torque_" + std::to_string(i)) - names.begin());
  for (size_t i = 1; i <= m; ++i) columns.push_back(std::find(names.begin(), names.end(), "wheel_torque_" + std::to_string(i)) - names.begin());
  for (size_t c : columns)
    if (c >= names.size()) throw std::runtime_error(path + ": no torque columns for this robot");
  const size_t phase_column = std::find(names.begin(), names.end(), "phase") - names.begin();
  Recorded rec;
  bool first = true;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (phase_column < names.size()) rec.phases.push_back(cells.at(phase_column));
    if (first) {  // row k carries the torques applied over step k-1: skip the initial state
      first = false;
      continue;
    }
    std::vector<double> r;
    for (size_t c : columns) r.push_back(std::stod(cells.at(c)));
    rec.torques.push_back(r);
  }
  return rec;
}

// `bare`: Simbody's integrator stepping under the same torques and nothing else (no State
// filled): the benchmark's (a0), the floor the plant alone is compared with. Its checksum is
// the sum of the integrator's time, a check that it stepped at all.
int run_standalone(const ffsr::Scenario& scenario, long steps, const std::string& replay, bool bare) {
  ffsr::PlantModel model(scenario);
  const size_t n = scenario.robot.links.size(), m = scenario.robot.wheels.size();
  std::vector<std::vector<double>> recorded;
  std::vector<std::string> phases;
  if (!replay.empty()) {
    Recorded rec = replay_torques(replay, n, m);
    recorded = std::move(rec.torques);
    phases = std::move(rec.phases);
    steps = static_cast<long>(recorded.size());
  }
  // The latch at each step boundary, as the plant server runs it (before State{k}).
  auto latch = [&](long k) {
    if (static_cast<size_t>(k) < phases.size())
      model.step_latch(ffsr::plant_actions(scenario, phases[static_cast<size_t>(k)]), k, scenario.dt_s);
  };
  latch(0);
  std::vector<double> joints(n), wheels(m);
  double snapshot_checksum = 0, integrate_s = 0, snapshot_s = 0;
  const double t0 = ffsr::wall_seconds();
  for (long k = 0; k < steps; ++k) {
    if (!recorded.empty()) {
      std::copy(recorded[k].begin(), recorded[k].begin() + n, joints.begin());
      std::copy(recorded[k].begin() + n, recorded[k].end(), wheels.begin());
    } else {
      for (size_t i = 0; i < n; ++i) joints[i] = 0.5 * std::sin(0.01 * k + i);
      for (size_t i = 0; i < m; ++i) wheels[i] = 0.2 * std::cos(0.013 * k + i);
    }
    const double a0 = ffsr::wall_seconds();
    model.set_torques(joints, wheels);
    model.advance_to(ffsr::step_time_s(k + 1, scenario.dt_s));
    latch(k + 1);
    const double a1 = ffsr::wall_seconds();
    if (bare) snapshot_checksum += model.time_s();
    else snapshot_checksum += model.snapshot().kinetic_energy_J;  // the plant publishes one per step
    integrate_s += a1 - a0;
    snapshot_s += ffsr::wall_seconds() - a1;
  }
  const double wall = ffsr::wall_seconds() - t0;
  std::printf("{\"steps\": %ld, \"wall_s\": %.6f, \"steps_per_s\": %.1f, \"us_per_step\": %.2f, \"integrate_us_per_step\": %.2f, "
              "\"snapshot_us_per_step\": %.2f, \"checksum\": %.17g}\n",
              steps, wall, steps / wall, 1e6 * wall / steps, 1e6 * integrate_s / steps, 1e6 * snapshot_s / steps, snapshot_checksum);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  ffsr::keep_freed_memory();
  try {
    ffsr::Args args(argc, argv, {"debug", "help", "bare"});
    ffsr::apply_log_level(args);
    if (args.has("help")) {
      std::cout << kUsage;
      return 0;
    }
    const ffsr::Scenario scenario = ffsr::load_scenario(args.required("scenario"));
    if (args.has("standalone-steps") || args.has("replay"))
      return run_standalone(scenario, static_cast<long>(args.number("standalone-steps", 1000)), args.get("replay", ""),
                            args.has("bare"));
    ffsr::PlantNodeOptions options;
    options.run_id = args.required("run-id");
    options.debug = args.has("debug");
    if (args.has("secure")) ffsr::wire::use_security(args.get("secure", ""), ffsr::kPlantId);
    const std::string inject = args.get("inject", "");
    if (inject == "mute-hello") options.mute_hello = true;
    else if (!inject.empty()) options.drop = ffsr::parse_drop_command(inject);  // fault injection for tests
    ffsr::install_stop_handlers();
    ffsr::PlantNode node(scenario, options);
    return node.run();
  } catch (const std::exception& e) {
    std::cerr << "ffsr-plant: " << e.what() << "\n" << kUsage;
    return 1;
  }
}

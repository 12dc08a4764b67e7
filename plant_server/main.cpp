// ffsr-plant: the plant server process. Thin: parse, load, wire, run.
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <iostream>

#include "ffsr/cli.hpp"
#include "plant_model.hpp"
#include "plant_node.hpp"

namespace {

const char* kUsage =
    "usage: ffsr-plant --scenario FILE --run-id ID [--debug]\n"
    "       ffsr-plant --scenario FILE --standalone-steps N   (Simbody alone, no middleware: prints steps/s)\n";

// The plant stepping alone under a deterministic torque pattern: the benchmark baseline.
int run_standalone(const ffsr::Scenario& scenario, long steps) {
  ffsr::PlantModel model(scenario);
  const size_t n = scenario.robot.links.size(), m = scenario.robot.wheels.size();
  std::vector<double> joints(n), wheels(m);
  double snapshot_checksum = 0;
  const double t0 = ffsr::wall_seconds();
  for (long k = 0; k < steps; ++k) {
    for (size_t i = 0; i < n; ++i) joints[i] = 0.5 * std::sin(0.01 * k + i);
    for (size_t i = 0; i < m; ++i) wheels[i] = 0.2 * std::cos(0.013 * k + i);
    model.set_torques(joints, wheels);
    model.advance_to((k + 1) * scenario.dt_s);
    snapshot_checksum += model.snapshot().kinetic_energy_J;  // the plant publishes one per step
  }
  const double wall = ffsr::wall_seconds() - t0;
  std::printf("{\"steps\": %ld, \"wall_s\": %.6f, \"steps_per_s\": %.1f, \"us_per_step\": %.2f, \"checksum\": %.17g}\n",
              steps, wall, steps / wall, 1e6 * wall / steps, snapshot_checksum);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    ffsr::Args args(argc, argv, {"debug", "help"});
    if (args.has("help")) {
      std::cout << kUsage;
      return 0;
    }
    const ffsr::Scenario scenario = ffsr::load_scenario(args.required("scenario"));
    if (args.has("standalone-steps")) return run_standalone(scenario, static_cast<long>(args.number("standalone-steps", 1000)));
    ffsr::PlantNodeOptions options;
    options.run_id = args.required("run-id");
    options.debug = args.has("debug");
    ffsr::install_stop_handlers();
    ffsr::PlantNode node(scenario, options);
    return node.run();
  } catch (const std::exception& e) {
    std::cerr << "ffsr-plant: " << e.what() << "\n" << kUsage;
    return 1;
  }
}

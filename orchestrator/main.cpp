// ffsr-orchestrator: owns simulated time, the phases and the results folder. Thin main.
#include <spdlog/spdlog.h>

#include <iostream>

#include "ffsr/cli.hpp"
#include "ffsr/protocol.hpp"
#include "ffsr/wire.hpp"
#include "orchestrator_node.hpp"

namespace {
const char* kUsage =
    "usage: ffsr-orchestrator --scenario FILE --run-id ID --out DIR [--secure KEYS_DIR] [--paused] [--debug] [--no-mcap]\n"
    "                         [--inject drop-command:CONTROLLER@STEP]   (fault injection, for tests)\n"
    "exit status: 0 completed, 1 error, 2 fault, 3 stopped\n";
}

int main(int argc, char** argv) {
  ffsr::keep_freed_memory();
  try {
    ffsr::Args args(argc, argv, {"debug", "paused", "no-mcap", "help"});
    ffsr::apply_log_level(args);
    if (args.has("help")) {
      std::cout << kUsage;
      return 0;
    }
    ffsr::OrchestratorOptions options;
    options.scenario_path = args.required("scenario");
    options.run_id = args.required("run-id");
    options.out_dir = args.required("out");
    options.debug = args.has("debug");
    options.start_paused = args.has("paused");
    options.mcap = !args.has("no-mcap");
    if (args.has("inject")) options.drop = ffsr::parse_drop_command(args.get("inject", ""));
    if (!ffsr::valid_run_id(options.run_id)) throw std::runtime_error("--run-id: expected [A-Za-z0-9_]+, got " + options.run_id);
    if (args.has("secure")) ffsr::wire::use_security(args.get("secure", ""), ffsr::kOrchestratorId);
    const ffsr::Scenario scenario = ffsr::load_scenario(options.scenario_path);
    ffsr::install_stop_handlers();
    ffsr::OrchestratorNode node(scenario, options);
    return node.run();
  } catch (const std::exception& e) {
    std::cerr << "ffsr-orchestrator: " << e.what() << "\n" << kUsage;
    return 1;
  }
}

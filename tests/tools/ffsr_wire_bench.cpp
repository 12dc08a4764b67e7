// ffsr-wire-bench: what one dds_write of the step traffic costs before anything is sent, that
// is our conversion to the generated C type plus Cyclone's serialisation, with no reader
// matched. The samples are real: State{0} of the scenario's plant and the first controller's
// Command{0}. scripts/benchmark.py reports it beside the writes of a run.
//   ffsr-wire-bench --scenario FILE [--writes N]   prints one JSON line, us per write
#include <unistd.h>

#include <chrono>
#include <cstdio>

#include "ffsr/cli.hpp"
#include "ffsr/controller.hpp"
#include "ffsr/protocol.hpp"
#include "ffsr/wire.hpp"
#include "plant_model.hpp"

namespace {

template <class F>
double us_per_call(long n, F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  for (long i = 0; i < n; ++i) f();
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / static_cast<double>(n);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    ffsr::Args args(argc, argv, {});
    const ffsr::Scenario scenario = ffsr::load_scenario(args.required("scenario"));
    const long n = static_cast<long>(args.number("writes", 20000));
    ffsr::PlantModel model(scenario);
    ffsr::wire::StateMsg state;
    state.header = ffsr::wire::Header{"r20261213_000000_00000", 0, 0, 0, "plant"};
    state.phase = scenario.phases.front().name;
    state.assignment = ffsr::phase_assignment(scenario.phases.front());
    state.plant = model.snapshot();
    auto law = ffsr::make_controller(scenario, scenario.controllers.front());
    ffsr::ControllerOutput out;
    law->compute(ffsr::ControllerInput{0, 0.0, state.phase, &state.plant}, out);
    ffsr::wire::CommandMsg command;
    command.header = ffsr::wire::Header{state.header.run_id, 0, 0, 0, scenario.controllers.front().id};
    for (auto& [channel, values] : out.channels) command.channels.push_back(ffsr::wire::ChannelCommand{channel, values});
    command.diagnostics = out.diagnostics;

    // A domain and run of its own: nothing else matches these writers.
    ffsr::wire::Domain domain(scenario.runtime.domain_id, "wire_bench_" + std::to_string(getpid()), "wire_bench");
    ffsr::wire::Writer<ffsr::wire::StateMsg> states(domain);
    ffsr::wire::Writer<ffsr::wire::CommandMsg> commands(domain);
    us_per_call(n / 10, [&] { states.write(state); });  // warm-up
    const double s = us_per_call(n, [&] { states.write(state); });
    const double c = us_per_call(n, [&] { commands.write(command); });
    std::printf("{\"state_write_us\": %.3f, \"command_write_us\": %.3f, \"command_diagnostics\": %zu}\n", s, c,
                command.diagnostics.size());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ffsr-wire-bench: %s\n", e.what());
    return 1;
  }
}

// ffsr-rogue: a misbehaving participant for the integration tests. It joins a run and,
// for a few steps, publishes commands every receiver must reject: from a stranger, from
// another run, for a stale step, and with non-finite values.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <thread>

#include "ffsr/cli.hpp"
#include "ffsr/wire.hpp"

int main(int argc, char** argv) {
  ffsr::Args args(argc, argv, {});
  const std::string run_id = args.required("run-id");
  const long first = static_cast<long>(args.number("first-step", 20));
  const long count = static_cast<long>(args.number("count", 5));
  const std::string impersonate = args.get("impersonate", "joint_pd");
  const size_t joints = static_cast<size_t>(args.number("joints", 3));
  ffsr::wire::Domain domain(0, run_id, "rogue");
  ffsr::wire::Reader<ffsr::wire::StateMsg> states(domain);
  ffsr::wire::Writer<ffsr::wire::CommandMsg> commands(domain);
  long sent = 0;
  const double until = ffsr::wall_seconds() + args.number("timeout", 60);
  while (sent < count && ffsr::wall_seconds() < until) {
    for (const auto& s : states.take()) {
      const long k = s.header.step;
      if (k < first || sent >= count) continue;
      auto cmd = [&](const std::string& run, const std::string& writer, long step, double value) {
        ffsr::wire::CommandMsg c;
        c.header = ffsr::wire::Header{run, 0, step, s.header.t_ns, writer};
        c.channels.push_back(ffsr::wire::ChannelCommand{"joints", std::vector<double>(joints, value)});
        commands.write(c);
      };
      cmd(run_id, "rogue_stranger", k, 9.0);                                   // not a controller of the scenario
      cmd("some_other_run", impersonate, k, 9.0);                               // another run's sample
      cmd(run_id, impersonate, k >= 3 ? k - 3 : -2, 9.0);                       // a stale step (-1 is a hello)
      cmd(run_id, "rogue_stranger", k, std::numeric_limits<double>::infinity());  // non-finite
      ++sent;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  std::printf("rogue: sent %ld rounds of 4 bad commands\n", sent);
  return sent == count ? 0 : 1;
}

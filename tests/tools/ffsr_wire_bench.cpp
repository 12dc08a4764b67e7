// ffsr-wire-bench: what one dds_write of the step traffic costs before anything is sent, that
// is our conversion to the generated C type plus Cyclone's serialisation, with no reader
// matched. The samples are real: State{0} of the scenario's plant and the first controller's
// Command{0}. scripts/benchmark.py reports it beside the writes of a run.
//   ffsr-wire-bench --scenario FILE [--writes N]   prints one JSON line, us per write
//
// With --skeleton ROLE it is one process of a skeleton lockstep: the step's messages, with the
// same topics, types, QoS and samples, and nothing else. The plant writes State{k}; the
// controller answers Command{k} at once (no control law); the orchestrator reads both and answers
// Grant{k} at once; the plant, once it holds the command, spins --work-us (a stand-in for the
// physics that touches no memory), and once it also holds the grant writes State{k+1}. The
// plant prints one JSON line: the step period, and the period less the work, the skeleton's
// overhead per step. So it measures the floor the lockstep protocol itself sets on this machine.
// With --physics the work is the scenario's Simbody plant instead (zero torques: integrate a
// step, fill the State that is sent), timed first alone in the same process, without messages.
//   ffsr-wire-bench --scenario FILE --skeleton plant|controller|orchestrator --run-id R
//                   [--steps N] [--work-us W | --physics] [--secure KEYS_DIR]
//                   [--index I [--silent]]           (controller)
//                   [--answers A] [--to IDS] [--idle IDS]   (plant; IDS: comma-separated)
// (--secure: DDS Security with the role's identity of an `ffsr keys init` folder of the scenario.)
// More controllers make the floor of a bigger run: controller I is the scenario's controller I
// (its own Command{0}), or, past the last, a copy of the first named FIRST_shadowI; a --silent
// one never answers, as a controller that takes no part in a phase. As ffsr-plant, the plant
// writes State to the orchestrator in the run's partition and to each controller in its own:
// every State to the --to controllers (default: controller 0), none but the last to the --idle
// ones. It waits for all their readers and integrates step k once it holds Command{k} from the
// first --answers of the --to controllers (the active ones; the others are shadows). Every role prints its process's CPU time per step
// (user + system, all threads) in its JSON line, measured from step 20 to its last.
#include <unistd.h>

#include <time.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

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

constexpr int64_t kEnd = -99;  // a State for this step ends the skeleton

double now_us() { return ffsr::wall_seconds() * 1e6; }  // the project's steady clock

double process_cpu_us() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

/// CPU time per step from step `kFrom` on: sample(k) at every step seen, per_step() at the end.
struct CpuPerStep {
  static constexpr int64_t kFrom = 20;
  int64_t first = -1, last = -1;
  double cpu_first = 0, cpu_last = 0;
  void sample(int64_t step) {
    if (step < kFrom) return;
    (first < 0 ? cpu_first : cpu_last) = process_cpu_us();
    (first < 0 ? first : last) = step;
  }
  double per_step() const { return last > first ? (cpu_last - cpu_first) / static_cast<double>(last - first) : 0.0; }
};

struct SkeletonOptions {
  long steps = 2000;
  double work_us = 120;
  bool physics = false;
  bool silent = false;  // controller: reads State, never answers
  size_t answers = 1;   // plant: Command{k} from this many of the --to controllers (the first) before it integrates step k
  std::vector<std::string> to, idle;  // plant: the controllers sent every State / only the end
};

std::vector<std::string> split_ids(const std::string& list) {
  std::vector<std::string> ids;
  std::string::size_type from = 0;
  while (from < list.size()) {
    auto comma = list.find(',', from);
    if (comma == std::string::npos) comma = list.size();
    if (comma > from) ids.push_back(list.substr(from, comma - from));
    from = comma + 1;
  }
  return ids;
}

/// Controller I of a skeleton: the scenario's controller I, or past the last a shadow of the first.
std::string skeleton_controller_id(const ffsr::Scenario& scenario, size_t index) {
  if (index < scenario.controllers.size()) return scenario.controllers[index].id;
  return scenario.controllers.front().id + "_shadow" + std::to_string(index);
}

int skeleton(const std::string& role, const std::string& run_id, const ffsr::wire::StateMsg& state0,
             const ffsr::wire::CommandMsg& command0, const ffsr::Scenario& scenario, const SkeletonOptions& o) {
  const long steps = o.steps;
  const double work_us = o.work_us;
  const bool physics = o.physics;
  const int domain_id = scenario.runtime.domain_id;
  using namespace ffsr::wire;
  Domain domain(domain_id, run_id, role == "controller" ? command0.header.writer_id : role);
  CpuPerStep cpu;
  std::atomic<bool> done{false};
  std::mutex mu;
  if (role == "controller" || role == "orchestrator") {
    // Both answer each new State at once: the controller with its Command, the orchestrator
    // with a Grant naming the State's own assignment (it also takes the commands, and drops them).
    std::optional<Writer<CommandMsg>> commands;
    std::optional<Writer<GrantMsg>> grants;
    std::optional<Reader<CommandMsg>> observed;
    if (role == "controller") {
      commands.emplace(domain);
    } else {
      grants.emplace(domain);
      observed.emplace(domain);
      observed->on_data([&] {
        std::lock_guard<std::mutex> lock(mu);
        observed->take();
      });
    }
    int64_t last = -1;
    // A controller reads State in its own partition, as ffsr-controller does.
    Reader<StateMsg> states(domain, Delivery::Reliable, role == "controller" ? domain.participant_id() : std::string());  // after what its listener uses, so it goes first
    states.on_data([&] {
      std::lock_guard<std::mutex> lock(mu);
      for (const auto& st : states.take()) {
        if (st.header.step == kEnd) done = true;
        if (st.header.step <= last) continue;
        last = st.header.step;
        cpu.sample(last);
        if (o.silent) continue;
        if (commands) {
          CommandMsg c = command0;
          c.header.step = st.header.step;
          c.header.t_ns = st.header.t_ns;
          commands->write(c);
        } else {
          GrantMsg g;
          g.header = Header{run_id, 0, st.header.step, st.header.t_ns, "orchestrator"};
          g.sources = ffsr::sources_of(st.assignment);
          g.next_phase = st.phase;
          g.next_assignment = st.assignment;
          grants->write(g);
        }
      }
    });
    while (!done) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    std::lock_guard<std::mutex> lock(mu);
    std::printf("{\"role\": \"%s\", \"id\": \"%s\", \"cpu_us_per_step\": %.2f}\n", role.c_str(),
                domain.participant_id().c_str(), cpu.per_step());
    return 0;
  }
  if (role != "plant") throw std::runtime_error("--skeleton: expected plant, controller or orchestrator, got " + role);
  // As ffsr-plant: State to the orchestrator in the run's partition, and to each controller in
  // its own: every State to the --to controllers (they take part), only the end to the --idle ones.
  Writer<StateMsg> states(domain);
  std::vector<std::pair<std::unique_ptr<Writer<StateMsg>>, bool>> to_controllers;  // writer, takes part
  for (const auto& id : o.to) to_controllers.emplace_back(std::make_unique<Writer<StateMsg>>(domain, id), true);
  for (const auto& id : o.idle) to_controllers.emplace_back(std::make_unique<Writer<StateMsg>>(domain, id), false);
  auto write_state = [&](const StateMsg& msg) {
    for (auto& [writer, takes_part] : to_controllers)
      if (takes_part || msg.header.step == kEnd) writer->write(msg);
    states.write(msg);
  };
  Reader<CommandMsg> commands(domain);
  Reader<GrantMsg> grants(domain);
  // Wait for every reader of State and both writers towards the plant; then State{0} is written
  // again every 100 ms until it is answered (a tool, not the runtime: a first sample may be lost).
  auto state_readers = [&] {
    size_t n = states.matched_reader_ids().size();
    for (const auto& w : to_controllers) n += w.first->matched_reader_ids().size();
    return n;
  };
  while (state_readers() < 1 + to_controllers.size() || commands.matched_writer_ids().empty() || grants.matched_writer_ids().empty())
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  int64_t k = 0;
  bool have_command = false, have_grant = false, worked = false;
  std::set<std::string> answered;  // the writers of Command{k} so far, of those waited for
  const std::set<std::string> waited_for(o.to.begin(), o.to.begin() + static_cast<long>(std::min(o.answers, o.to.size())));
  double t_first = 0, t_last = 0;
  const long warm_up = 20;
  StateMsg st = state0;
  const std::vector<double> joints(scenario.robot.links.size(), 0.0), wheels(scenario.robot.wheels.size(), 0.0);
  auto step_physics = [&](ffsr::PlantModel& m, int64_t step) {  // step -> step + 1
    m.set_torques(joints, wheels);
    m.advance_to(ffsr::step_time_s(step + 1, scenario.dt_s));
    return m.snapshot();
  };
  double alone_us = 0;
  if (physics) {  // the same work without messages first
    ffsr::PlantModel alone(scenario);
    double t0 = 0;
    for (int64_t i = 0; i < warm_up + steps; ++i) {
      if (i == warm_up) t0 = now_us();
      step_physics(alone, i);
    }
    alone_us = (now_us() - t0) / static_cast<double>(steps);
  }
  ffsr::PlantModel model(scenario);
  double in_loop_us = 0;  // the physics' own time inside the loop
  auto publish = [&] {
    cpu.sample(k);
    st.header.step = k;
    st.header.t_ns = ffsr::step_time_ns(k, scenario.dt_s);
    if (k == warm_up) t_first = now_us();
    if (k == warm_up + steps) {
      t_last = now_us();
      done = true;
      return;
    }
    write_state(st);
  };
  auto advance = [&] {  // mu held
    if (have_command && !worked) {
      if (physics) {
        const double t0 = now_us();
        st.plant = step_physics(model, k);
        if (k >= warm_up) in_loop_us += now_us() - t0;
      } else {
        const double until = now_us() + work_us;
        while (now_us() < until) {
        }
      }
      worked = true;
    }
    if (!(worked && have_grant)) return;
    have_command = have_grant = worked = false;
    answered.clear();
    ++k;
    publish();
  };
  commands.on_data([&] {
    std::lock_guard<std::mutex> lock(mu);
    for (const auto& c : commands.take())
      if (c.header.step == k && waited_for.count(c.header.writer_id) && answered.insert(c.header.writer_id).second &&
          answered.size() == waited_for.size())
        have_command = true;
    advance();
  });
  grants.on_data([&] {
    std::lock_guard<std::mutex> lock(mu);
    for (const auto& g : grants.take())
      if (g.header.step == k) have_grant = true;
    advance();
  });
  {
    std::lock_guard<std::mutex> lock(mu);
    publish();
  }
  while (!done) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    std::lock_guard<std::mutex> lock(mu);
    if (k == 0 && !done) publish();
  }
  st.header.step = kEnd;
  for (int i = 0; i < 5; ++i) {
    write_state(st);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const double period = (t_last - t_first) / static_cast<double>(steps);
  const double work = physics ? alone_us : work_us;
  std::printf("{\"steps\": %ld, \"period_us\": %.2f, \"work_us\": %.2f, \"overhead_us\": %.2f, \"physics\": %s, \"physics_in_loop_us\": %.2f, \"cpu_us_per_step\": %.2f}\n",
              steps, period, work, period - work, physics ? "true" : "false", in_loop_us / static_cast<double>(steps), cpu.per_step());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    ffsr::Args args(argc, argv, {"physics", "silent"});
    const ffsr::Scenario scenario = ffsr::load_scenario(args.required("scenario"));
    const long n = static_cast<long>(args.number("writes", 20000));
    ffsr::PlantModel model(scenario);
    ffsr::wire::StateMsg state;
    state.header = ffsr::wire::Header{"r20261213_000000_00000", 0, 0, 0, "plant"};
    state.phase = scenario.phases.front().name;
    state.assignment = ffsr::phase_assignment(scenario.phases.front());
    state.plant = model.snapshot();
    // Controller --index I: the scenario's controller I, or past the last a shadow of the first.
    const auto index = static_cast<size_t>(args.number("index", 0));
    const auto& spec = scenario.controllers.at(index < scenario.controllers.size() ? index : 0);
    auto law = ffsr::make_controller(scenario, spec);
    ffsr::ControllerOutput out;
    law->compute(ffsr::ControllerInput{0, 0.0, state.phase, &state.plant}, out);
    ffsr::wire::CommandMsg command;
    command.header = ffsr::wire::Header{state.header.run_id, 0, 0, 0, skeleton_controller_id(scenario, index)};
    for (auto& [channel, values] : out.channels) command.channels.push_back(ffsr::wire::ChannelCommand{channel, values});
    command.diagnostics = out.diagnostics;
    if (args.has("skeleton") && args.has("secure")) {
      const std::string role = args.get("skeleton", "");
      ffsr::wire::use_security(args.get("secure", ""), role == "controller" ? command.header.writer_id : role);
    }
    if (args.has("skeleton")) {
      SkeletonOptions o;
      o.steps = static_cast<long>(args.number("steps", 2000));
      o.work_us = args.number("work-us", 120);
      o.physics = args.has("physics");
      o.silent = args.has("silent");
      o.answers = static_cast<size_t>(args.number("answers", 1));
      o.to = split_ids(args.get("to", skeleton_controller_id(scenario, 0)));
      o.idle = split_ids(args.get("idle", ""));
      return skeleton(args.get("skeleton", ""), args.required("run-id"), state, command, scenario, o);
    }

    // A domain and run of its own: nothing else matches these writers.
    ffsr::wire::Domain domain(scenario.runtime.domain_id, "wire_bench_" + std::to_string(getpid()), "wire_bench");
    ffsr::wire::Writer<ffsr::wire::StateMsg> states(domain);
    ffsr::wire::Writer<ffsr::wire::CommandMsg> commands(domain);
    us_per_call(n / 10, [&] { states.write(state); });  // warm-up
    const double s = us_per_call(n, [&] { states.write(state); });
    const double c = us_per_call(n, [&] { commands.write(command); });
    // The first controller's law alone, warm, on State{0} at successive steps: what a step in one
    // process cannot do without (scripts/benchmark.py's bound of (i)/(a)).
    int64_t k = 0;
    const double law_us = us_per_call(n / 10, [&] {
      ++k;
      out.recycle();
      law->compute(ffsr::ControllerInput{k, ffsr::step_time_s(k, scenario.dt_s), state.phase, &state.plant}, out);
    });
    std::printf("{\"state_write_us\": %.3f, \"command_write_us\": %.3f, \"law_us\": %.3f, \"command_diagnostics\": %zu}\n", s, c, law_us,
                command.diagnostics.size());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ffsr-wire-bench: %s\n", e.what());
    return 1;
  }
}

// ffsr-controller: the generic controller client. Wraps one control law of the library
// (chosen by the scenario's controller entry `--id`) in the lockstep protocol: answer
// State{k} with Command{k} whenever this controller is active or in shadow.
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <limits>
#include <mutex>
#include <thread>

#include "ffsr/cli.hpp"
#include "ffsr/controller.hpp"
#include "ffsr/protocol.hpp"
#include "ffsr/run_domain.hpp"
#include "ffsr/trace.hpp"
#include "ffsr/wire.hpp"

namespace ffsr {
namespace {

const char* kUsage =
    "usage: ffsr-controller --scenario FILE --id CONTROLLER_ID --run-id ID [--secure KEYS_DIR] [--debug]\n"
    "                       [--inject nan@STEP|size@STEP|lag@STEP|lagMS@STEP]   (fault injection, for tests;\n"
    "                       lag: every command from STEP on is written 2 ms (or MS ms) late, a controller that\n"
    "                       falls behind)\n";

bool contains(const std::vector<std::string>& v, const std::string& x) { return std::find(v.begin(), v.end(), x) != v.end(); }

class ControllerClient {
 public:
  ControllerClient(const Scenario& scenario, const ControllerSpec& spec, const std::string& run_id, bool debug,
                   const std::string& inject)
      : scenario_(scenario),
        spec_(spec),
        run_id_(run_id),
        debug_(debug),
        law_(make_controller(scenario, spec)),
        domain_(run_domain(scenario.runtime, run_id, spec.id)),
        command_writer_(domain_),
        announce_writer_(domain_),
        state_reader_(domain_, wire::Delivery::Reliable, spec.id),  // its own partition: the States it takes part in
        status_reader_(domain_) {
    if (!inject.empty()) {
      auto at = inject.find('@');
      if (at == std::string::npos) throw std::runtime_error("--inject: expected KIND@STEP, got " + inject);
      inject_kind_ = inject.substr(0, at);
      inject_step_ = std::stol(inject.substr(at + 1));
      if (inject_kind_.rfind("lag", 0) == 0) {
        const std::string ms = inject_kind_.substr(3);
        if (!ms.empty() && ms.find_first_not_of("0123456789") == std::string::npos) inject_lag_ms_ = std::stoi(ms);
        else if (!ms.empty()) throw std::runtime_error("--inject: expected lag@STEP or lagMS@STEP, got " + inject);
        inject_kind_ = "lag";
      }
      if (inject_kind_ != "nan" && inject_kind_ != "size" && inject_kind_ != "lag")
        throw std::runtime_error("--inject: unknown kind " + inject_kind_);
    }
    // Only the first plant and orchestrator count; a second one, or anyone else, is rejected.
    domain_.trust_first_only({kPlantId, kOrchestratorId});
    state_reader_.on_data([this] { on_states(); });
  }

  int run() {
    const double silent_limit_s = std::max(10.0, 20 * scenario_.runtime.step_timeout_s);
    double last_state = wall_seconds(), last_status = 0;
    while (!g_stop_requested) {
      announce_if_changed();
      say_hello_if_idle();
      // The orchestrator's status (every 0.1 s, also while paused) says the run is alive: a
      // run can stay paused for as long as its user likes.
      for (const auto& s : status_reader_.take()) {
        if (s.mode == "ended") return 0;
        if (s.mode == "running" || s.mode == "paused") run_started_ = true;
        last_status = wall_seconds();
      }
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (last_state_s_ > 0) last_state = last_state_s_;
      }
      const double alive = std::max(last_state, last_status);
      if (!debug_ && last_step_ >= 0 && wall_seconds() - alive > silent_limit_s) {
        spdlog::error("controller {}: no state and no run status for {:.0f} s; exiting", spec_.id, wall_seconds() - alive);
        return 1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return 0;
  }

 private:
  void on_states() {
    std::lock_guard<std::mutex> lock(mu_);
    trace_.mark(last_step_ + 1, "state_in");
    const size_t n = state_reader_.take_into(states_in_);
    for (size_t i = 0; i < n; ++i) {
      const wire::StateMsg& state = states_in_[i];
      if (state.header.run_id != run_id_) continue;
      if (state.header.writer_id == kPlantId) heard_plant_ = true;  // a hello (step -1) or a real State
      if (state.header.step <= last_step_) continue;
      last_step_ = state.header.step;
      last_state_s_ = wall_seconds();
      taking_part_ = takes_part(state.assignment, spec_.id);
      if (!taking_part_) continue;
      answer(state);
    }
  }

  void answer(const wire::StateMsg& state) {
    trace_.mark(state.header.step, "compute_begin", true);
    const auto t0 = std::chrono::steady_clock::now();
    in_.step = state.header.step;
    in_.time_s = static_cast<double>(state.header.t_ns) * 1e-9;
    in_.phase = state.phase;
    in_.plant = &state.plant;
    ControllerOutput& out = out_;
    out.recycle();  // empty, as a fresh output; the law may reuse last step's storage
    law_->compute(in_, out);
    // The command is kept from step to step (its strings and vectors keep their storage); the
    // law's output moves into it.
    wire::CommandMsg& cmd = cmd_;
    fill_command(cmd, run_id_, spec_.id, state.header.step, state.header.t_ns, out);
    if (state.header.step == inject_step_ && !cmd.channels.empty()) {
      if (inject_kind_ == "nan") cmd.channels[0].values[0] = std::numeric_limits<double>::quiet_NaN();
      if (inject_kind_ == "size") cmd.channels[0].values.push_back(0.0);
    }
    cmd.compute_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count();
    if (inject_kind_ == "lag" && state.header.step >= inject_step_) std::this_thread::sleep_for(std::chrono::milliseconds(inject_lag_ms_));
    trace_.mark(state.header.step, "compute_end", true);
    command_writer_.write(cmd);
    trace_.mark(state.header.step, "write_end");
  }

  /// Until it takes part in a step, the client says hello on its Command stream every loop
  /// (a Command for step -1 with no channels). The plant and the orchestrator count a
  /// controller's commands as reaching them only once a hello has arrived: a match alone does
  /// not prove it, for the first sample of a freshly matched writer can still be missed (seen
  /// once in CI: the orchestrator never got a Command{0} that the plant applied).
  /// Once the run has started, every kControllerIdleHello_s only: a standby that takes no part
  /// would otherwise wake the plant and the orchestrator a hundred times a second all run long.
  void say_hello_if_idle() {
    std::lock_guard<std::mutex> lock(mu_);
    if (taking_part_) return;
    const double now = wall_seconds();
    if (run_started_ && now - last_hello_s_ < kControllerIdleHello_s) return;
    last_hello_s_ = now;
    wire::CommandMsg hello;
    hello.header = hello_header(run_id_, spec_.id);
    command_writer_.write(hello);
  }

  void announce_if_changed() {
    const auto readers = command_writer_.matched_reader_ids();
    const auto writers = state_reader_.matched_writer_ids();
    bool heard;
    {
      std::lock_guard<std::mutex> lock(mu_);
      heard = heard_plant_;
    }
    // Matched both ways, and the plant's State stream has delivered (its hello, or a State).
    const bool ready = contains(readers, kPlantId) && contains(readers, kOrchestratorId) && contains(writers, kPlantId) && heard;
    if (announced_ && ready == ready_) return;
    wire::AnnouncementMsg a;
    a.participant_id = spec_.id;
    a.run_id = run_id_;
    a.role = "controller";
    a.controller_type = spec_.type;
    a.channels = law_->channels();
    a.ready = ready;
    a.pid = static_cast<int32_t>(getpid());
    a.host = hostname();
    announce_writer_.write(a);
    announced_ = true;
    ready_ = ready;
  }

  const Scenario& scenario_;
  const ControllerSpec& spec_;
  std::string run_id_;
  bool debug_;
  std::unique_ptr<Controller> law_;
  ControllerInput in_;    // on_states (under mu_)
  ControllerOutput out_;
  wire::CommandMsg cmd_;  // the last command written (answer, under mu_)
  wire::Domain domain_;
  wire::Writer<wire::CommandMsg> command_writer_;
  wire::Writer<wire::AnnouncementMsg> announce_writer_;
  std::mutex mu_;
  StepTrace trace_{"controller_" + spec_.id};  // FFSR_TRACE=DIR
  int64_t last_step_ = -1;
  bool taking_part_ = false;  // in the newest State's assignment (active or shadow)
  bool heard_plant_ = false;  // some State of the plant's has arrived
  bool run_started_ = false;  // the orchestrator's status has said running or paused
  double last_hello_s_ = 0;
  double last_state_s_ = 0;
  bool announced_ = false, ready_ = false;
  std::string inject_kind_;
  long inject_step_ = -1;
  int inject_lag_ms_ = 2;  // --inject lag[MS]@STEP

  // The readers last, so that they are destroyed first: their listeners run on middleware
  // threads and use the members above, and a reader's destruction waits for its listener.
  std::vector<wire::StateMsg> states_in_;  // what state_reader_ takes into, kept from sample to sample
  wire::Reader<wire::StateMsg> state_reader_;
  wire::Reader<wire::RunStatusMsg> status_reader_;
};

}  // namespace
}  // namespace ffsr

int main(int argc, char** argv) {
  ffsr::keep_freed_memory();
  try {
    ffsr::Args args(argc, argv, {"debug", "help"});
    ffsr::apply_log_level(args);
    if (args.has("help")) {
      std::cout << ffsr::kUsage;
      return 0;
    }
    const ffsr::Scenario scenario = ffsr::load_scenario(args.required("scenario"));
    const std::string id = args.required("id");
    const ffsr::ControllerSpec* spec = scenario.find_controller(id);
    if (!spec) throw std::runtime_error(scenario.file + ": controllers: no controller with id \"" + id + "\"");
    if (args.has("secure")) ffsr::wire::use_security(args.get("secure", ""), id);
    ffsr::install_stop_handlers();
    ffsr::ControllerClient client(scenario, *spec, args.required("run-id"), args.has("debug"), args.get("inject", ""));
    return client.run();
  } catch (const std::exception& e) {
    std::cerr << "ffsr-controller: " << e.what() << "\n" << ffsr::kUsage;
    return 1;
  }
}

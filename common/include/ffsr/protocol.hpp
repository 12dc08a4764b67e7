// The lockstep protocol's shared rules (see ../shared/design/runtime.md and
// docs/architecture.md): sample acceptance, step time, channel assignment. Used by the
// plant, the orchestrator and the controller client alike, so all three agree.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "ffsr/scenario.hpp"
#include "ffsr/wire.hpp"

namespace ffsr {

/// Pseudo-controllers that drive a channel after a fault under `hold` / `zero`.
inline const std::string kHoldSource = "$hold";
inline const std::string kZeroSource = kUnassignedZero;
inline const std::string kPlantId = "plant";
inline const std::string kOrchestratorId = "orchestrator";

/// t_k = k * dt in integer nanoseconds (exact for the dt of every scenario we ship).
int64_t step_time_ns(int64_t step, double dt_s);
double step_time_s(int64_t step, double dt_s);

/// A hello: a sample for step -1 that carries nothing but its header. Every step stream says
/// hello until it is in use (Command: an idle controller; State: the plant while not stepping;
/// Grant: the orchestrator before the start), and the start barrier counts a stream as
/// delivering only once one has arrived. (The start grant is also for step -1; it names the
/// first phase, a hello names none.)
inline constexpr int64_t kHelloStep = -1;
inline wire::Header hello_header(const std::string& run_id, const std::string& writer_id) {
  return wire::Header{run_id, 0, kHelloStep, 0, writer_id};
}
inline bool is_hello(const wire::Header& header, const std::string& run_id) {
  return header.step == kHelloStep && header.run_id == run_id;
}
/// After the start, the plant says hello this often while a step waits: the orchestrator hears
/// a living plant at least this often (docs/architecture.md, Faults). So does a controller that
/// takes no part in the current step, on its own State writer.
inline constexpr double kPlantIdleHello_s = 0.1;
/// A controller that takes no part says hello on its Command stream every loop (10 ms) until
/// the run has started, and then every this many seconds (ffsr-controller).
inline constexpr double kControllerIdleHello_s = 0.1;

/// Why a sample header is not acceptable for `expected_step`, or nullopt if it is.
std::optional<std::string> check_header(const wire::Header& header, const std::string& run_id, uint32_t epoch,
                                        int64_t expected_step);

/// Why a command's content may not be applied (unknown channel, wrong size, NaN/inf),
/// or nullopt if every channel it carries is well-formed.
std::optional<std::string> check_command_content(const wire::CommandMsg& command, const RobotSpec& robot);

/// The values `command` carries for `channel`, or nullptr.
const std::vector<double>* command_values(const wire::CommandMsg& command, const std::string& channel);

/// The assignment of a phase: one entry per known channel, sorted by channel.
wire::Assignment phase_assignment(const PhaseSpec& phase);
/// What the plant does at the boundary of a step of `phase` (a Grant's next_actions): the
/// orchestrator owns the phases, the plant acts on these only. {kArmLatch} while the phase has
/// `attach_target`.
std::vector<std::string> plant_actions(const Scenario& scenario, const std::string& phase);
bool has_action(const std::vector<std::string>& actions, const char* action);

/// Every controller id the assignment asks to answer (active ones, then shadows), no repeats,
/// pseudo-controllers excluded.
std::vector<std::string> participants_of(const wire::Assignment& assignment);

/// True if `id` is active or shadow on some channel of `assignment`.
bool takes_part(const wire::Assignment& assignment, const std::string& id);

/// True if `id` is the active controller of some channel of `assignment`.
bool is_active(const wire::Assignment& assignment, const std::string& id);

/// What drives `channel` when `who` is named as its source: a controller, or the `hold` /
/// `zero` pseudo-controller.
wire::ChannelSource channel_source(const std::string& channel, const std::string& who);

/// Its inverse: the name a source goes by (the controller's id, `$hold` or `$zero`).
const std::string& source_name(const wire::ChannelSource& source);

/// The sources an assignment names: each channel's active entry, in the assignment's order.
std::vector<wire::ChannelSource> sources_of(const wire::Assignment& assignment);

/// A run id usable in a DDS partition name: [A-Za-z0-9_]+.
bool valid_run_id(const std::string& run_id);

/// The joint torques the plant applies: the `joints` channel plus the `joint_force` channel
/// (a separate force controller's), element by element; per-channel torques as the plant holds them.
std::vector<double> applied_joint_torques(const std::map<std::string, std::vector<double>>& torques);

}  // namespace ffsr

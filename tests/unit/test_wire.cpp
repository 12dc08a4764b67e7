// The wire layer over real Cyclone DDS in one process (three participants on their own run):
// what a reader takes into kept messages equals what was written, whatever the shapes before it,
// and a warm reader takes without allocating, but for a State's received bytes.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "ffsr/wire.hpp"

namespace {

using namespace ffsr::wire;
constexpr int kDomain = 77;  // no other test uses it

std::string unique_run() { return "r20261224_000000_" + std::to_string(getpid() % 100000); }

StateMsg make_state(const std::string& run, int64_t step, size_t channels) {
  StateMsg s;
  s.header = Header{run, 0, step, step * 1000000, "plant"};
  s.phase = channels % 2 ? "capture" : "approach_and_a_longer_phase_name";
  for (size_t i = 0; i < channels; ++i)
    s.assignment.push_back(ChannelAssignment{"channel_" + std::to_string(i), "controller_with_a_long_id_" + std::to_string(i),
                                             std::vector<std::string>(i, "shadow_controller_" + std::to_string(i))});
  auto& p = s.plant;
  p.base_quaternion = {0.5, 0.5, 0.5, 0.5};
  p.joint_angles_rad.assign(3 + channels, 0.1 * static_cast<double>(step));
  p.joint_rates_rad_s.assign(3 + channels, -0.2);
  p.wheel_angles_rad = {1, 2, 3};
  p.wheel_speeds_rad_s = {4, 5, 6};
  p.applied_joint_torque_Nm.assign(3 + channels, 7.5);
  p.applied_wheel_torque_Nm = {0.25, 0.5, 0.75};
  p.joint_torque_saturated.assign(3 + channels, step % 2);
  p.wheel_torque_saturated = {1, 0, 1};
  p.wheel_speed_saturated = {0, 0, 1};
  p.kinetic_energy_J = 1.0 / 3.0 + static_cast<double>(step);
  p.hinge_angles_rad.assign(channels, 0.01);
  p.hinge_rates_rad_s.assign(channels, 0.02);
  p.wheel_torque_command_Nm = {0.1, 0.2, 0.3};
  p.wheel_voltage_V = {1, 2, 3};
  p.wheel_current_A = {0.5, 0.5, 0.5};
  p.wheel_energy_J = {9, 8, 7};
  p.wheel_voltage_saturated = {0, 1, 0};
  return s;
}

CommandMsg make_command(const std::string& run, int64_t step, size_t diagnostics) {
  CommandMsg c;
  c.header = Header{run, 0, step, step * 1000000, "ctl_a"};
  c.channels.push_back(ChannelCommand{"joints", std::vector<double>(3 + diagnostics % 3, 0.5 * static_cast<double>(step))});
  c.channels.push_back(ChannelCommand{"wheels", {1, 2, 3}});
  for (size_t i = 0; i < diagnostics; ++i)
    c.diagnostics.emplace_back("sliding_variable_of_channel_" + std::to_string(i) + " {rad/s}", static_cast<double>(i + step));
  c.compute_ns = 1234 + step;
  return c;
}

bool same(const CommandMsg& a, const CommandMsg& b) {
  if (!(a.header.run_id == b.header.run_id && a.header.step == b.header.step && a.header.t_ns == b.header.t_ns &&
        a.header.writer_id == b.header.writer_id && a.compute_ns == b.compute_ns && a.diagnostics == b.diagnostics &&
        a.channels.size() == b.channels.size()))
    return false;
  for (size_t i = 0; i < a.channels.size(); ++i)
    if (a.channels[i].channel != b.channels[i].channel || a.channels[i].values != b.channels[i].values) return false;
  return true;
}

void wait_until(const std::function<bool()>& done, const char* what) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (!done()) {
    ASSERT_LT(std::chrono::steady_clock::now(), until) << "timed out waiting: " << what;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

/// Takes into `kept` until one sample is in, counting this thread's allocations in take_into
/// alone (not in the waits between).
template <class Msg>
long take_one(Reader<Msg>& reader, std::vector<Msg>& kept) {
  long allocations = 0;
  size_t n = 0;
  wait_until(
      [&] {
        g_allocations = 0;
        t_counting = true;
        n = reader.take_into(kept);
        t_counting = false;
        allocations += g_allocations.load();
        return n > 0;
      },
      "a sample");
  EXPECT_EQ(n, 1u);
  return allocations;
}

struct WireRun {
  std::string run = unique_run();
  Domain plant{kDomain, run, "plant"};
  Domain controller{kDomain, run, "ctl_a"};
  Domain orchestrator{kDomain, run, "orchestrator"};
  Writer<StateMsg> states{plant};
  Writer<CommandMsg> commands{controller};
  Reader<StateMsg> state_in{orchestrator};
  Reader<CommandMsg> command_in{orchestrator};
  WireRun() {
    wait_until([&] { return !states.matched_reader_ids().empty() && !state_in.matched_writer_ids().empty(); }, "State matched");
    wait_until([&] { return !commands.matched_reader_ids().empty() && !command_in.matched_writer_ids().empty(); },
               "Command matched");
  }
};

TEST(Wire, KeptMessagesAreOverwrittenWholeWhateverCameBefore) {
  WireRun r;
  std::vector<StateMsg> kept_states;
  std::vector<CommandMsg> kept_commands;
  // Shapes that grow and shrink: assignments of 3, 1, 0, 2 channels; 5, 0, 9, 1 diagnostics.
  const size_t channels[] = {3, 1, 0, 2}, diagnostics[] = {5, 0, 9, 1};
  for (int64_t k = 0; k < 4; ++k) {
    const StateMsg s = make_state(r.run, k, channels[k]);
    const CommandMsg c = make_command(r.run, k, diagnostics[k]);
    r.states.write(s);
    r.commands.write(c);
    take_one(r.state_in, kept_states);
    take_one(r.command_in, kept_commands);
    // Every field of the State, by its serialization; and the bytes kept for run.mcap.
    EXPECT_EQ(state_cdr(kept_states[0]), state_cdr(s)) << "step " << k;
    ASSERT_TRUE(kept_states[0].cdr);
    EXPECT_EQ(*kept_states[0].cdr, state_cdr(s)) << "step " << k;
    EXPECT_EQ(kept_states[0].assignment, s.assignment);
    EXPECT_EQ(kept_states[0].plant.joint_torque_saturated, s.plant.joint_torque_saturated);
    EXPECT_TRUE(same(kept_commands[0], c)) << "step " << k;
  }
}

TEST(Wire, AWarmReaderTakesWithoutAllocatingButForAStatesBytes) {
  WireRun r;
  std::vector<StateMsg> kept_states;
  std::vector<CommandMsg> kept_commands;
  long state_allocations = 0, command_allocations = 0;
  const int warm_up = 5, measured = 20;
  for (int64_t k = 0; k < warm_up + measured; ++k) {
    r.states.write(make_state(r.run, k, 2));  // the same shape every step, as in a run
    r.commands.write(make_command(r.run, k, 12));
    const long s = take_one(r.state_in, kept_states);
    const long c = take_one(r.command_in, kept_commands);
    if (k >= warm_up) state_allocations += s, command_allocations += c;
  }
  EXPECT_EQ(kept_states[0].header.step, warm_up + measured - 1);
  // A State's received bytes: one block for the shared string, one for its characters.
  EXPECT_EQ(state_allocations, 2 * measured);
  EXPECT_EQ(command_allocations, 0);
}

}  // namespace

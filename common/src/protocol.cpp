#include "ffsr/protocol.hpp"

#include <algorithm>
#include <cmath>

namespace ffsr {

int64_t step_time_ns(int64_t step, double dt_s) {
  const int64_t dt_ns = static_cast<int64_t>(std::llround(dt_s * 1e9));
  return step * dt_ns;
}

double step_time_s(int64_t step, double dt_s) { return static_cast<double>(step_time_ns(step, dt_s)) / 1e9; }

std::optional<std::string> check_header(const wire::Header& header, const std::string& run_id, uint32_t epoch,
                                        int64_t expected_step) {
  if (header.run_id != run_id) return "from another run (" + header.run_id + ")";
  if (header.epoch != epoch) return "from epoch " + std::to_string(header.epoch) + ", expected " + std::to_string(epoch);
  if (header.step < expected_step) return "stale: step " + std::to_string(header.step) + ", expected " + std::to_string(expected_step);
  if (header.step > expected_step) return "from the future: step " + std::to_string(header.step) + ", expected " + std::to_string(expected_step);
  return std::nullopt;
}

std::optional<std::string> check_command_content(const wire::CommandMsg& command, const RobotSpec& robot) {
  for (size_t i = 0; i < command.channels.size(); ++i) {
    const auto& ch = command.channels[i];
    const int width = channel_width(robot, ch.channel);
    if (width < 0) return "unknown channel \"" + ch.channel + "\"";
    if (static_cast<int>(ch.values.size()) != width)
      return "channel " + ch.channel + " carries " + std::to_string(ch.values.size()) + " values, expected " + std::to_string(width);
    for (size_t j = 0; j < ch.values.size(); ++j)
      if (!std::isfinite(ch.values[j])) return "channel " + ch.channel + " value " + std::to_string(j) + " is not finite";
    for (size_t j = 0; j < i; ++j)
      if (command.channels[j].channel == ch.channel) return "channel " + ch.channel + " appears twice";
  }
  return std::nullopt;
}

const std::vector<double>* command_values(const wire::CommandMsg& command, const std::string& channel) {
  for (const auto& ch : command.channels)
    if (ch.channel == channel) return &ch.values;
  return nullptr;
}

std::vector<std::string> plant_actions(const Scenario& scenario, const std::string& phase) {
  const PhaseSpec* spec = scenario.find_phase(phase);
  if (spec && spec->attach_target) return {wire::kArmLatch};
  return {};
}

bool has_action(const std::vector<std::string>& actions, const char* action) {
  return std::find(actions.begin(), actions.end(), action) != actions.end();
}

wire::Assignment phase_assignment(const PhaseSpec& phase) {
  wire::Assignment a;
  for (const auto& [channel, controller] : phase.assign) {
    wire::ChannelAssignment ca{channel, controller, {}};
    auto it = phase.shadow.find(channel);
    if (it != phase.shadow.end()) ca.shadows = it->second;
    a.push_back(ca);
  }
  return a;  // std::map iteration: sorted by channel
}

std::vector<std::string> participants_of(const wire::Assignment& assignment) {
  std::vector<std::string> ids;
  auto add = [&](const std::string& id) {
    if (id.empty() || id[0] == '$') return;
    if (std::find(ids.begin(), ids.end(), id) == ids.end()) ids.push_back(id);
  };
  for (const auto& ca : assignment) add(ca.active);
  for (const auto& ca : assignment)
    for (const auto& s : ca.shadows) add(s);
  return ids;
}

bool takes_part(const wire::Assignment& assignment, const std::string& id) {
  for (const auto& ca : assignment) {
    if (ca.active == id) return true;
    if (std::find(ca.shadows.begin(), ca.shadows.end(), id) != ca.shadows.end()) return true;
  }
  return false;
}

bool is_active(const wire::Assignment& assignment, const std::string& id) {
  return std::any_of(assignment.begin(), assignment.end(), [&](const auto& ca) { return ca.active == id; });
}

bool valid_run_id(const std::string& run_id) {
  if (run_id.empty() || run_id.size() > 64) return false;
  return std::all_of(run_id.begin(), run_id.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
}

wire::ChannelSource channel_source(const std::string& channel, const std::string& who) {
  if (who == kHoldSource) return {channel, wire::SourceKind::Hold, ""};
  if (who == kZeroSource) return {channel, wire::SourceKind::Zero, ""};
  return {channel, wire::SourceKind::Controller, who};
}

const std::string& source_name(const wire::ChannelSource& source) {
  switch (source.kind) {
    case wire::SourceKind::Hold: return kHoldSource;
    case wire::SourceKind::Zero: return kZeroSource;
    case wire::SourceKind::Controller: break;
  }
  return source.controller;
}

std::vector<wire::ChannelSource> sources_of(const wire::Assignment& assignment) {
  std::vector<wire::ChannelSource> sources;
  for (const auto& ca : assignment) sources.push_back(channel_source(ca.channel, ca.active));
  return sources;
}

std::vector<double> applied_joint_torques(const std::map<std::string, std::vector<double>>& torques) {
  std::vector<double> tau = torques.count("joints") ? torques.at("joints") : std::vector<double>{};
  auto force = torques.find(kJointForceChannel);
  if (force != torques.end())
    for (size_t i = 0; i < tau.size() && i < force->second.size(); ++i) tau[i] += force->second[i];
  return tau;
}

}  // namespace ffsr

// The plant's physical state at one instant, as published each step. Plain data,
// no middleware types: the DDS layer converts it to and from the wire sample.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace ffsr {

struct PlantSnapshot {
  // Base (body 0). The inertial origin is the system CM at t = 0.
  std::array<double, 4> base_quaternion{1, 0, 0, 0};  // w, x, y, z: base frame -> inertial
  std::array<double, 3> base_position_m{};            // base CM, inertial
  std::array<double, 3> base_angular_velocity_rad_s{}; // inertial frame
  std::array<double, 3> base_linear_velocity_m_s{};   // base CM, inertial

  std::vector<double> joint_angles_rad;
  std::vector<double> joint_rates_rad_s;
  std::vector<double> wheel_angles_rad;      // relative to the base
  std::vector<double> wheel_speeds_rad_s;    // relative to the base

  std::array<double, 3> end_effector_position_m{};  // tip of the last link, inertial
  std::array<double, 3> end_effector_velocity_m_s{};

  // Total momentum of every body (base, wheels, links), about the inertial origin.
  std::array<double, 3> angular_momentum_Nms{};
  std::array<double, 3> linear_momentum_Ns{};
  double kinetic_energy_J = 0;
  /// Largest |angular momentum| of any single body about the inertial origin: the
  /// scale that conservation is judged against.
  double max_body_angular_momentum_Nms = 0;
  double max_body_linear_momentum_Ns = 0;

  // What was actually applied over the step that ended at this instant (after limits).
  std::vector<double> applied_joint_torque_Nm;
  std::vector<double> applied_wheel_torque_Nm;
  std::vector<uint8_t> joint_torque_saturated;  // 1 = the command was clipped
  std::vector<uint8_t> wheel_torque_saturated;  // 1 = clipped by the torque limit
  std::vector<uint8_t> wheel_speed_saturated;   // 1 = torque cut by the speed limit
};

}  // namespace ffsr

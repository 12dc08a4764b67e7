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

  // End-effector frame (the last link's frame; at zero joint angles parallel to the base frame).
  std::array<double, 4> end_effector_quaternion{1, 0, 0, 0};     // w, x, y, z: EE frame -> inertial
  std::array<double, 3> end_effector_angular_velocity_rad_s{};   // inertial frame
  // The wrench the arm exerts on the base through joint 1 (thesis T~_B, (5.11)), at this instant
  // under the torques of the step that ended here: force, and torque about the base CM; inertial.
  std::array<double, 3> arm_on_base_force_N{};
  std::array<double, 3> arm_on_base_torque_Nm{};

  // ---- The target (Chapter 5). All zero and false when the scenario has none. ----
  bool has_target = false;
  bool target_attached = false;                    // the rigid connection (weld) is made
  std::array<double, 4> target_quaternion{1, 0, 0, 0};  // w, x, y, z: target frame -> inertial
  std::array<double, 3> target_position_m{};            // target CM, inertial
  std::array<double, 3> target_angular_velocity_rad_s{};  // inertial frame
  std::array<double, 3> target_linear_velocity_m_s{};     // target CM, inertial
  std::array<double, 3> grapple_point_position_m{};       // thesis r_tf = r_t + R ta_t, inertial
  std::array<double, 3> grapple_point_velocity_m_s{};
  // The contact between the end-effector tip and the target (zero once attached).
  bool contact_active = false;                     // a force acts
  std::array<double, 3> contact_force_N{};         // thesis F_e: force ON the target, at the tip, inertial
  std::array<double, 3> contact_torque_Nm{};       // torque ON the target besides the force's moment (friction), inertial
  double contact_normal_force_N = 0;               // thesis f_n = u_n . tF_e; negative = pushing
  double contact_penetration_m = 0;                // tip depth below the target surface (negative: a gap)
  double insertion_depth_m = 0;                    // screw: thesis h = dtheta p / (2 pi); else 0
  double screw_rotation_rad = 0;                   // screw: thesis dtheta (5.52), EE vs target about u_n

  // ---- The spacecraft block (Chapter 3): an orbit frame, hinges, DC-motor wheels,
  // magnetorquers. All zero and false unless has_spacecraft_block(scenario). Vectors "body"
  // are in base axes; torques are about the system CM.
  bool has_spacecraft = false;
  /// Attitude of the base relative to the orbit frame: w, x, y, z, base frame -> orbit frame.
  /// The thesis's q_B = [eps; eta] is [x, y, z, w] of this (its R_bo is this rotation's transpose).
  /// Without an orbit the orbit frame is the inertial frame.
  std::array<double, 4> orbit_quaternion{1, 0, 0, 0};
  std::array<double, 3> orbit_euler_321_rad{};        // [roll, pitch, yaw] of R_bo (spec 03 §2)
  std::array<double, 3> orbit_angular_velocity_rad_s{};  // omega_ob, body
  std::vector<double> hinge_angles_rad;              // the appendages' prescribed angles
  std::vector<double> hinge_rates_rad_s;
  /// Inertia of the whole spacecraft about its CM, body axes: xx, yy, zz, xy, xz, yz (kg m^2).
  std::array<double, 6> inertia_kgm2{};
  std::array<double, 3> cm_from_base_m{};            // the system CM from the base CM, body
  std::array<double, 3> magnetic_field_T{};          // B, body (0 without the field)
  std::array<double, 3> applied_dipole_A_m2{};       // what the magnetorquers held over the step
  bool dipole_saturated = false;                     // the command was scaled down to the limit
  std::array<double, 3> gravity_gradient_torque_Nm{};  // body, at this instant
  std::array<double, 3> aerodynamic_torque_Nm{};
  std::array<double, 3> magnetic_torque_Nm{};          // m x B
  // Per wheel, over the step that ended here (DC-motor wheels; zero for ideal torque drives).
  std::vector<double> wheel_torque_command_Nm;       // what the controller asked
  std::vector<double> wheel_voltage_V;               // armature voltage, after the saturation
  std::vector<double> wheel_current_A;
  std::vector<double> wheel_energy_J;                // cumulative integral of |V I| dt since t = 0
  std::vector<uint8_t> wheel_voltage_saturated;      // 1 = at +-voltage_limit_V
};

}  // namespace ffsr

// The plant: the spacecraft a scenario describes, in Simbody: a free-floating base, appendages
// on prescribed hinges (Chapter 3), reaction wheels with ideal or DC-motor drives, magnetorquers,
// an optional serial arm, the orbit environment, and (Chapter 5) an optional free-floating target
// that the end-effector touches and, at the rigid connection, holds. Or, as the scenario's
// plant.form, the thesis's one rigid body with J(t) (varying_inertia.hpp). The only place where
// physics happens. No middleware here.
#pragma once

#include <array>
#include <memory>
#include <vector>

#include "ffsr/plant_state.hpp"
#include "ffsr/scenario.hpp"

namespace ffsr {

class PlantModel {
 public:
  /// Builds the Simbody system from the scenario's robot, target, initial state and integrator.
  /// The inertial origin is placed at the system CM (robot and target) at t = 0.
  explicit PlantModel(const Scenario& scenario);
  ~PlantModel();
  PlantModel(const PlantModel&) = delete;
  PlantModel& operator=(const PlantModel&) = delete;

  /// Sets the motor torques held constant until the next call (zero-order hold).
  /// joint_torque_Nm: size n; wheel_torque_Nm: size of wheels, the torque the motor
  /// applies to the wheel about its spin axis (the base feels the opposite).
  /// Limits are applied here and reported in the next snapshot.
  void set_torques(const std::vector<double>& joint_torque_Nm, const std::vector<double>& wheel_torque_Nm);

  /// Sets the magnetorquers' dipole (body axes, A m^2; 3 values, or none without
  /// magnetorquers), held until the next call; the limit scales it (flagged in the snapshot).
  void set_dipole(const std::vector<double>& dipole_A_m2);

  /// Integrates to time t_s (> current time). DC-motor drives are stepped with the plant in
  /// substeps of at most 10 ms.
  void advance_to(double t_s);

  double time_s() const;
  PlantSnapshot snapshot() const;

  /// The model at one instant (integrator state, held torques, latch count), so that a step
  /// integrated ahead of its grant can be taken back. restore() restarts the integrator from
  /// the copy: an error-controlled integrator loses its step-size history there. Valid until
  /// the multibody is rebuilt (attach_target()).
  struct Checkpoint;
  std::shared_ptr<const Checkpoint> checkpoint() const;
  void restore(const Checkpoint& checkpoint);

  // ---- The target and the rigid connection (Chapter 5). ----
  bool has_target() const;
  bool target_attached() const;
  /// True if the end-effector is inside the scenario's latch envelope (target.latch) now.
  bool latch_ready() const;
  /// The latch, called at every step boundary (time advanced by `elapsed_s` since the last
  /// call): while `armed` and inside the envelope, the rigid connection is made once the
  /// envelope has held for target.latch.hold_s (0: at once). Leaving the envelope or being
  /// disarmed restarts the count. Returns true if the connection was made now.
  bool update_latch(bool armed, double elapsed_s);
  /// The latch at the boundary before State{step}, as the lockstep runtime runs it: armed
  /// while the step's Grant says kArmLatch (plant_actions). A function of the actions and the
  /// state only, so a run stays bit-reproducible. Returns true if the connection was made now.
  bool step_latch(const std::vector<std::string>& actions, int64_t step, double dt_s);
  /// Makes the rigid connection now, at the current instant: the target becomes part of the
  /// last link (the multibody is rebuilt with the two merged into one body at their present
  /// relative pose), and the velocities jump by the perfectly plastic impulse, the
  /// mass-weighted projection u+ = T (T'MT)^-1 T'M u- onto the welded motions, which keeps the
  /// total linear and angular momentum exactly. Held torques carry over. No-op if attached.
  void attach_target();

  /// The torques the prescribed hinges exert now to follow their profiles (one per appendage;
  /// none in the thesis form): their power is what changes the energy of a torque-free deployment.
  std::vector<double> hinge_torques() const;

  // ---- Diagnostics, for cross-validating the controllers' model against Simbody. ----
  /// A full generalized state. Quaternion w,x,y,z (base -> inertial); base angular
  /// velocity in the inertial frame; wheel angles/speeds relative to the base.
  struct GeneralizedState {
    std::array<double, 4> base_quaternion{1, 0, 0, 0};
    std::array<double, 3> base_position_m{};
    std::array<double, 3> base_angular_velocity_rad_s{};
    std::array<double, 3> base_linear_velocity_m_s{};
    std::vector<double> joint_angles_rad, joint_rates_rad_s, wheel_angles_rad, wheel_speeds_rad_s;
  };
  /// Overwrites the robot's state (time and the target unchanged); no momentum adjustment is made.
  void set_state(const GeneralizedState& state);
  struct Accelerations {
    std::array<double, 3> base_angular_acceleration_rad_s2{};  // inertial frame
    std::array<double, 3> base_linear_acceleration_m_s2{};
    std::vector<double> joint_accelerations_rad_s2;
    std::vector<double> wheel_accelerations_rad_s2;  // relative to the base
  };
  /// Accelerations at the current state under these torques (no limits applied, no
  /// time advance, the held torques are left unchanged). The contact force and the
  /// disturbance act as in the simulation.
  Accelerations accelerations(const std::vector<double>& joint_torque_Nm, const std::vector<double>& wheel_torque_Nm) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ffsr

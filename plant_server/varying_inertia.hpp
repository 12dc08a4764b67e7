// The thesis's own form of the deploying spacecraft (3.8), seed L2013-2026: one rigid body whose
// inertia J(t) about the system CM follows the hinges, J w' + J' w + w x J w = U + D with
// U = -A_w tau_wa - w x h, and the wheels J_w Omega' = tau_wa. The relative motion of the
// appendages (their own angular momentum and the CM's shift) is what it leaves out; the
// multibody plant keeps it. Built from the same scenario description and the same environment
// (environment.hpp), integrated by fixed-step RK4 (plant.fixed_step_s, default 10 ms). No arm,
// no target. Copyable: a copy is a checkpoint.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Dense>

#include "ffsr/plant_state.hpp"
#include "ffsr/scenario.hpp"

namespace ffsr {

class VaryingInertiaBody {
 public:
  explicit VaryingInertiaBody(const Scenario& scenario);

  double time_s() const { return t_; }
  std::vector<double> wheel_speeds() const;
  /// The wheels' actual motor torques and the magnetorquer dipole (body), held until changed.
  void set_inputs(const std::vector<double>& wheel_torque_Nm, const std::array<double, 3>& dipole_A_m2);
  void advance_to(double t_s);
  /// The state and the spacecraft block, without the applied inputs (the plant adds those).
  PlantSnapshot snapshot() const;

  /// J and J' about the system CM (body axes) and the CM from the base CM, at time t.
  struct Inertia {
    Eigen::Matrix3d J, J_dot;
    Eigen::Vector3d cm_from_base;
  };
  Inertia inertia(double t) const;

 private:
  using State = Eigen::VectorXd;  // [q_GB (w, x, y, z), omega (body, inertial rate), Omega, wheel angles]
  State derivative(double t, const State& y) const;
  /// J about the system CM and the CM, at hinge angles `angles`.
  void composite(const std::vector<double>& angles, Eigen::Matrix3d& J, Eigen::Vector3d& cm) const;
  /// The environment's torques about the system CM (body axes) at a pose.
  struct Torques {
    Eigen::Vector3d gravity_gradient = Eigen::Vector3d::Zero(), aerodynamic = Eigen::Vector3d::Zero(),
                    magnetic = Eigen::Vector3d::Zero();
    Eigen::Vector3d total() const { return gravity_gradient + aerodynamic + magnetic; }
  };
  Torques disturbance(double t, const Eigen::Matrix3d& R_GB, const std::vector<double>& angles) const;

  const Scenario* scenario_;  // the plant's copy, which outlives this body
  std::vector<Eigen::Vector3d> wheel_axis_;
  std::vector<double> wheel_spin_inertia_;
  double step_s_ = 0.01;
  double t_ = 0;
  State y_;
  std::vector<double> wheel_torque_;
  Eigen::Vector3d dipole_ = Eigen::Vector3d::Zero();
};

}  // namespace ffsr

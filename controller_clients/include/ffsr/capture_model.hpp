// The Chapter 5 controllers' model of the free-floating robot during contact (spec 05 §2.3).
//
// In the capture phase the robot's momentum is not zero (the target pushes back), so the
// Chapter 4 zero-momentum model of robot_model.hpp does not apply. This is the plain
// floating-base model instead: generalized speeds
//   u = [w_0 (base angular velocity, inertial, 3); v_0 (base CM velocity, inertial, 3);
//        phi' (joint rates, n); Omega (wheel rates relative to the base, m)]
// and M(q) u' + c(q, u) = [0; 0; tau_J; tau_w] + sum J_p^T F_ext, with joint and wheel motor
// torques entering their own coordinates. Geometry follows the scenario (and the plant): the
// base frame's origin is the base CM, link i's frame origin is joint i, parallel to its
// parent's frame at zero angle, CM at a_i, next joint at a_i + b_i, wheels at the base CM.
//
// Pinocchio-style: a constant `FloatingBaseModel` built once, a `FloatingBaseData` per caller,
// `evaluate` fills the data for one state (kinematics, Jacobians, bias accelerations, M, c).
#pragma once

#include <array>
#include <vector>

#include <Eigen/Dense>

#include "ffsr/plant_state.hpp"
#include "ffsr/scenario.hpp"
#include "ffsr/small_math.hpp"

namespace ffsr::capture {

struct FloatingBaseModel {
  struct Link {
    double mass_kg = 0;
    Eigen::Matrix3d inertia_kgm2;  // about the CM, link frame
    Eigen::Vector3d axis;          // unit, link frame
    Eigen::Vector3d a_m, b_m;      // joint -> CM, CM -> next joint (or the tip), link frame
  };
  struct Wheel {
    Eigen::Vector3d axis;          // unit, base frame
    double spin_inertia_kgm2 = 0, transverse_inertia_kgm2 = 0;
  };
  double base_mass_kg = 0;                // base plus the wheel masses (point masses at the base CM)
  Eigen::Matrix3d base_inertia_kgm2;      // about the base CM, base frame (wheels not included)
  Eigen::Vector3d joint1_from_com_m;      // thesis b_0
  std::vector<Link> links;
  std::vector<Wheel> wheels;
  int n() const { return static_cast<int>(links.size()); }
  int m() const { return static_cast<int>(wheels.size()); }
  int nu() const { return 6 + n() + m(); }
  /// The base + wheels as one rigid body about the base CM, base frame, without the wheels'
  /// spin inertia about their own axes (that part is the wheel momentum h_w): thesis J~.
  Eigen::Matrix3d base_with_wheels_inertia() const;
};

FloatingBaseModel make_floating_base_model(const RobotSpec& robot);

/// One evaluation: every field is in the inertial frame unless its name says otherwise.
struct FloatingBaseData {
  explicit FloatingBaseData(const FloatingBaseModel& model);

  Eigen::VectorXd u;                           // the generalized speeds above
  Eigen::Matrix3d R0;                          // base -> inertial
  std::vector<Eigen::Matrix3d> R;              // link i -> inertial (index 0 = link 1)
  std::vector<Eigen::Vector3d> joint;          // joint i position (index 0 = joint 1)
  std::vector<Eigen::Vector3d> axis;           // joint i axis
  std::vector<Eigen::Vector3d> com;            // link CM
  Eigen::Vector3d base_com;
  Eigen::Vector3d tip, tip_velocity;           // end-effector tip (a_n + b_n on link n)
  Eigen::Vector3d ee_angular_velocity;         // link n
  Eigen::MatrixXd J_tip;                       // 3 x nu: tip velocity
  Eigen::MatrixXd J_ee_angular;                // 3 x nu: link n angular velocity
  Eigen::Vector3d tip_bias_acceleration;       // J_tip' u
  Eigen::Vector3d ee_bias_angular_acceleration;// J_ee_angular' u
  Eigen::MatrixXd M;                           // nu x nu
  Eigen::VectorXd c;                           // nu: Coriolis and centrifugal terms

  // per-body scratch
  std::vector<Eigen::MatrixXd> Jw, Jv;          // bodies: base, links 1..n, wheels
  std::vector<Eigen::Vector3d> w, a_bias, alpha_bias;
  std::vector<Eigen::Matrix3d> I_world;
  std::vector<double> mass;
};

/// Evaluates the model at the published state (base pose and twist, joint angles and rates,
/// wheel rates): kinematics, Jacobians, bias accelerations, M and c.
void evaluate(const FloatingBaseModel& model, FloatingBaseData& data, const PlantSnapshot& state);

/// The generalized force of a force `force` (inertial) applied at the tip, and of a couple
/// `torque` (inertial) on link n.
Eigen::VectorXd tip_generalized_force(const FloatingBaseData& data, const Eigen::Vector3d& force,
                                      const Eigen::Vector3d& torque);

/// u' = M^-1 (Q - c): the model's forward dynamics for a generalized force Q.
Eigen::VectorXd forward_dynamics(const FloatingBaseData& data, const Eigen::VectorXd& Q);

// ---------------------------------------------------------------------------------------
// Small rotation helpers shared by the Chapter 5 controllers
// ---------------------------------------------------------------------------------------

using ffsr::skew;  // the cross-product matrix (ffsr/small_math.hpp)
/// Unit quaternion w, x, y, z (need not be normalised) -> rotation matrix.
Eigen::Matrix3d rotation_from_quaternion(const std::array<double, 4>& q_wxyz);
/// The rotation vector e with exp([e]) = R (|e| <= pi).
Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& R);
Eigen::Vector3d to_eigen(const std::array<double, 3>& a);

}  // namespace ffsr::capture

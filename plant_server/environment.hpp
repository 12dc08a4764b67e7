// The orbit environment of a scenario-described spacecraft (spec 03 §5; seed L2146-2226,
// L2460-2528, App. A.3): the orbit (LVLH) frame as it turns in the inertial frame, and the
// three disturbance terms, each a function of where the bodies are. Plain Eigen, shared by the
// Simbody plant and the thesis-form body, so that both feel the same environment.
//
// Frames: the plant's inertial frame is the orbit frame at t = 0. Σ_O turns about its Y axis
// (the negative orbit normal, fixed in inertial space) at omega_io = [0, -rate, 0] (3.1), so
// R_GO(t) = Ry(-rate t): orbit-frame coordinates to inertial ones.
#pragma once

#include <vector>

#include <Eigen/Dense>

#include "ffsr/scenario.hpp"

namespace ffsr::environment {

/// R_GO(t) (identity without an orbit).
Eigen::Matrix3d orbit_to_inertial(const EnvironmentSpec& env, double t);
/// omega_io in inertial axes: [0, -rate, 0] (constant; zero without an orbit).
Eigen::Vector3d orbit_rate_inertial(const EnvironmentSpec& env);

/// The tilted dipole (3.15) in inertial axes, T (zero unless environment.magnetic_field).
Eigen::Vector3d magnetic_field_inertial(const EnvironmentSpec& env, double t);

/// One body as the environment sees it, all in inertial axes: its CM from the system CM,
/// its rotation, mass, central inertia and faces.
struct BodyPose {
  Eigen::Vector3d cm_from_system_cm;
  Eigen::Matrix3d R_GB;             // body frame -> inertial
  double mass = 0;
  Eigen::Matrix3d central_inertia;  // about its CM, inertial axes
  const std::vector<FaceSpec>* faces = nullptr;
};

/// What the environment does to one body: a force at its CM and a torque about its CM
/// (inertial axes). The forces of all bodies sum to zero: the orbit is not simulated, only the
/// attitude about the system CM (each body also carries its share -m_b/M of the net
/// aerodynamic drag, which turns the drag into its torque alone).
struct BodyLoad {
  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();
};

/// The loads and the three torques about the system CM (inertial axes), at time t.
struct Loads {
  std::vector<BodyLoad> body;
  Eigen::Vector3d gravity_gradient = Eigen::Vector3d::Zero();
  Eigen::Vector3d aerodynamic = Eigen::Vector3d::Zero();
};
/// Gravity gradient (3.11) as the exact first-order tidal field of the point-mass Earth, per
/// body: F = -rate^2 m (r - 3 (u.r) u) and tau = 3 rate^2 u x (I u), u the nadir; summed, it
/// is 3 rate^2 u x (J u) with J about the system CM. Aerodynamics (3.9)-(3.10): each face gets
/// F = -rho v0^2 A max(0, n.v_hat) v_hat at its centre, v_hat along the orbit frame's X.
Loads loads(const EnvironmentSpec& env, double t, const std::vector<BodyPose>& bodies);

}  // namespace ffsr::environment

namespace ffsr::environment {

/// A prescribed hinge angle at time t (HingeProfileSpec), with its first two derivatives.
struct HingeSample {
  double angle = 0, rate = 0, acceleration = 0;  // rad, rad/s, rad/s^2
};
HingeSample hinge_profile(const HingeProfileSpec& profile, double t);

}  // namespace ffsr::environment

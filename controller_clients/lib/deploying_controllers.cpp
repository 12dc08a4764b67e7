// The Chapter 3 attitude laws: conventional SMC, TASMC (CIMSMC / TVIMSMC), SQC2S (see deploying.hpp).
#include <algorithm>
#include <cmath>

#include "ffsr/capture_model.hpp"
#include "ffsr/deploying_control.hpp"
#include "ffsr/sliding_mode.hpp"

namespace ffsr::deploying {

using smc::sgn;

// ---------------------------------------------------------------------------------------
// Shared: surface, rate estimate, allocation
// ---------------------------------------------------------------------------------------

AttitudeController::AttitudeController(const AttitudeControlParams& params)
    : p_(params),
      model_(params.model),
      A_w_(params.distribution_matrix ? *params.distribution_matrix : wheel_distribution_matrix(params.wheels.pyramid)),
      A_w_pinv_(wheel_pseudo_inverse(A_w_)),
      rate_bounds_(deployment_inertia_rate_bounds(model_)),
      J_hat_norm_(symmetric_norm(params.inertia_bound)) {}

void AttitudeController::reset() {
  started_ = false;
  omega_ob_prev_.setZero();
  omega_ob_dot_prev_.setZero();
}

void AttitudeController::compute(const AttitudeMeasurement& m, AttitudeCommand& out) {
  SlidingState x;
  x.R_bo = rotation_body_from_orbit(m.q);
  const Eigen::Vector3d orbit_rate_body = x.R_bo * p_.orbit.orbit_rate_in_orbit_frame();
  x.omega_ob = m.omega_ob;
  x.omega = m.omega_ob + orbit_rate_body;  // (3.1)
  const Vector4 q_dot = quaternion_rate(m.q, m.omega_ob);
  x.eps_dot = q_dot.head<3>();
  x.eta_dot = q_dot[3];
  // omega_ob' "assumed available" (seed L2751-2755): the backward difference of the samples.
  x.dt = started_ ? m.time_s - t_prev_ : 0.0;
  x.omega_ob_dot = x.dt > 0 ? Eigen::Vector3d((m.omega_ob - omega_ob_prev_) / x.dt) : omega_ob_dot_prev_;
  // omega' = omega_ob' + R_bo' o_w_io, R_bo' = -S(omega_ob) R_bo (spec §2 [DERIVED]).
  x.omega_dot = x.omega_ob_dot - m.omega_ob.cross(orbit_rate_body);
  x.s = m.omega_ob + p_.lambda * m.q.head<3>();       // (3.22), (3.38)
  x.s_dot = x.omega_ob_dot + p_.lambda * x.eps_dot;   // (3.44)
  x.h = wheel_momentum_body(A_w_, p_.wheels.spin_inertia_kgm2, m.wheel_speed);

  out.s = x.s;
  out.s_dot = x.s_dot;
  law(m, x, out);
  // U = -tau_B - omega x h (3.8) inverted, then (3.12).
  const Eigen::Vector3d tau_B = -out.body_torque_demand - x.omega.cross(x.h);
  out.wheel_torque = A_w_pinv_ * tau_B;

  started_ = true;
  t_prev_ = m.time_s;
  omega_ob_prev_ = m.omega_ob;
  omega_ob_dot_prev_ = x.omega_ob_dot;
}

// (3.49), seed L3455-3469.
double AttitudeController::psi_norm_bound(const SlidingState& x, double J_norm) const {
  const double w = x.omega.norm();
  const double J_d = rate_bounds_.J_d;
  return p_.disturbance_bound_Nm + w * J_norm * w + J_norm * x.omega_ob.norm() * p_.orbit.orbit_rate_rad_s +
         J_d * w + J_norm * p_.lambda * x.eps_dot.norm() + 0.5 * J_d * x.s.norm();
}

// ---------------------------------------------------------------------------------------
// (a) Conventional SMC
// ---------------------------------------------------------------------------------------

// Theorem 3.1 (3.18)-(3.21), seed L2620-2660, in the satellite's form (spec §6.1 [INTERP]).
void ConventionalSmc::law(const AttitudeMeasurement&, const SlidingState& x, AttitudeCommand& out) {
  out.bound = psi_norm_bound(x, J_hat_norm_);
  out.gain.setConstant(out.bound + delta_c_);
  for (int i = 0; i < 3; ++i) out.body_torque_demand[i] = -out.gain[i] * sgn(x.s[i]);
}

// ---------------------------------------------------------------------------------------
// (b), (c) TASMC
// ---------------------------------------------------------------------------------------

TwistingSmc::TwistingSmc(const AttitudeControlParams& params, const TwistingParams& twisting)
    : AttitudeController(params), t_(twisting) {
  U_limit_ = t_.integrator_limit_Nm > 0 ? t_.integrator_limit_Nm
                                        : deliverable_body_torque_box(A_w_pinv_, t_.motor.stall_torque_Nm());
  // TVIMSMC's surplus shape: per entry, the deviation from the stowed J of largest magnitude.
  const DeployProfile& d = model_.params().deploy;
  const Eigen::Matrix3d J0 = model_.inertia(d.start_s).J;
  surplus_extreme_.setZero();
  const int samples = 2001;
  for (int k = 0; k < samples; ++k) {
    const Eigen::Matrix3d dev = model_.inertia(d.start_s + d.duration_s * k / (samples - 1.0)).J - J0;
    for (int i = 0; i < 9; ++i)
      if (std::abs(dev(i)) > std::abs(surplus_extreme_(i))) surplus_extreme_(i) = dev(i);
  }
}

void TwistingSmc::reset() {
  AttitudeController::reset();
  U_.setZero();
}

// Seed L2970-2993 (Fig. 3.8): an additive surplus over the exact J, zero before and after the
// deployment and not constant during it; J itself from the measured deploy angle (Fig. 3.9).
Eigen::Matrix3d TwistingSmc::inertia_estimate(double t, double deploy_angle) const {
  if (t_.inertia == TwistingInertia::Constant) return p_.inertia_bound;
  const double tau = model_.params().deploy.progress(t);
  return model_.inertia_at_angle(deploy_angle) + t_.surplus_fraction * std::sin(kPi * tau) * surplus_extreme_;
}

// (3.35), seed L2940-2963: with ||S(x)|| = |x|, ||R_bo'|| = |omega_ob|, ||R_bo''|| =
// ||-S(omega_ob') + S(omega_ob)^2|| (R_bo orthogonal), ||Xi|| = |q| = 1 and
// ||Xi'|| = ||eta' I + S(eps')|| = sqrt(eta'^2 + |eps'|^2).
double TwistingSmc::gain_bound(const SlidingState& x, double J_hat) const {
  const double w = x.omega.norm(), w_dot = x.omega_dot.norm();
  const double w_ob = x.omega_ob.norm(), w_ob_dot = x.omega_ob_dot.norm();
  const double J_d = rate_bounds_.J_d, J_dd = rate_bounds_.J_dd;
  const Eigen::Matrix3d S_ob = capture::skew(x.omega_ob);
  const Eigen::Matrix3d R_ddot_factor = -capture::skew(x.omega_ob_dot) + S_ob * S_ob;
  const double R_ddot = Eigen::JacobiSVD<Eigen::Matrix3d>(R_ddot_factor).singularValues()[0];
  const double xi_dot = std::sqrt(x.eta_dot * x.eta_dot + x.eps_dot.squaredNorm());
  return w_dot * J_hat * w + w * J_d * w + w * J_hat * w_dot +
         (J_d * w_ob + J_hat * R_ddot) * p_.orbit.orbit_rate_rad_s + J_d * w_ob_dot + J_dd * w +
         p_.disturbance_rate_bound_Nm_s + J_d * w_dot + 0.5 * J_hat * p_.lambda * xi_dot * w_ob +
         0.5 * J_hat * p_.lambda * 1.0 * w_ob_dot;
}

// (3.25), (3.36)-(3.37), seed L2740-2760, L3005-3020.
void TwistingSmc::law(const AttitudeMeasurement& m, const SlidingState& x, AttitudeCommand& out) {
  const double J_hat = t_.inertia == TwistingInertia::Constant
                           ? J_hat_norm_
                           : symmetric_norm(inertia_estimate(m.time_s, m.deploy_angle_rad));
  out.bound = gain_bound(x, J_hat);
  const Eigen::Vector3d M1 = Eigen::Vector3d::Constant(out.bound) + t_.delta_f;
  const Eigen::Vector3d M0 = 2 * M1;
  out.gain = M1;
  for (int i = 0; i < 3; ++i) {
    const double v = -M0[i] * sgn(x.s[i]) - M1[i] * sgn(x.s_dot[i]);
    U_[i] += v * x.dt;
    // The anti-windup the thesis does not state but its results need (spec §13.1; decision in
    // docs/results-chapter3.md): the integrator stops at what the wheels can deliver.
    if (t_.anti_windup == TwistingAntiWindup::Clamp) U_[i] = std::clamp(U_[i], -U_limit_, U_limit_);
  }
  out.body_torque_demand = U_;
}

// ---------------------------------------------------------------------------------------
// (d), (e) SQC2S
// ---------------------------------------------------------------------------------------

// (3.39), (3.48), seed L3083, L3417-3441. With g = s' sgn(s) + |s|^1/2 and Q = |s'| + |s|^1/2 + nu,
// (3.39) is U_i = -k_i sgn(s_i) g_i / Q_i; the printed gain (3.48) makes it
// -sgn(s_i) (||Psi|| + dbar_i |g_i| / Q_i) (spec §6.3.6), written so to avoid the 0/0 at g = 0.
void Sqc2s::law(const AttitudeMeasurement&, const SlidingState& x, AttitudeCommand& out) {
  out.bound = psi_norm_bound(x, J_hat_norm_);
  for (int i = 0; i < 3; ++i) {
    const double root = std::sqrt(std::abs(x.s[i]));
    const double g = x.s_dot[i] * sgn(x.s[i]) + root;
    const double Q = std::abs(x.s_dot[i]) + root + q_.nu;
    if (q_.gain == Sqc2sGain::Printed) {
      out.gain[i] = out.bound + q_.delta_bar[i] * std::abs(g) / Q;  // the relay's height
      out.body_torque_demand[i] = -sgn(x.s[i]) * out.gain[i];
    } else {
      out.gain[i] = out.bound + q_.delta_bar[i];
      out.body_torque_demand[i] = -out.gain[i] * (x.s_dot[i] + root * sgn(x.s[i])) / Q;
    }
  }
}

}  // namespace ffsr::deploying

// The Chapter 3 attitude laws (§3.4-3.5; spec 03 §6): conventional SMC, TASMC as CIMSMC /
// TVIMSMC, SQC2S, on the model of ffsr/deploying.hpp. Pure classes: no I/O, no middleware.
#pragma once

#include <optional>

#include "ffsr/deploying.hpp"

namespace ffsr::deploying {

// ---------------------------------------------------------------------------------------
// Attitude controllers (§3.4-3.5; spec §6)
// ---------------------------------------------------------------------------------------

/// What an attitude controller is given at a control instant (Fig. 3.9, seed L3025-3031: the
/// attitude, the rate, and the measured deploy angle).
struct AttitudeMeasurement {
  double time_s = 0;
  Vector4 q = Vector4(0, 0, 0, 1);          // [eps; eta] of Σ_B w.r.t. Σ_O
  Eigen::Vector3d omega_ob = Eigen::Vector3d::Zero();  // rad/s, body axes
  Vector4 wheel_speed = Vector4::Zero();    // Omega_i relative to the body, rad/s
  double deploy_angle_rad = 0;
};

/// What a controller returns: the body torque demand U of (3.8) and the wheel torque commands
/// tau_wc = A_w+ (-U - omega x h) (3.12), with the sliding variables and gains for the record.
struct AttitudeCommand {
  Eigen::Vector3d body_torque_demand = Eigen::Vector3d::Zero();  // U, N m
  Vector4 wheel_torque = Vector4::Zero();                         // tau_wc, N m
  Eigen::Vector3d s = Eigen::Vector3d::Zero();                    // rad/s
  Eigen::Vector3d s_dot = Eigen::Vector3d::Zero();                // rad/s^2
  Eigen::Vector3d gain = Eigen::Vector3d::Zero();  // K_c (SMC, N m), M1 (TASMC, N m/s), k (SQC2S, N m)
  double bound = 0;  // ||Psi|| (3.49) for SMC / SQC2S, (J F2)_max (3.35) for TASMC
};

/// What every Chapter 3 controller shares: the sliding surface, the wheels, the controller's
/// own model of the satellite and the bounds the gain formulas need.
struct AttitudeControlParams {
  double lambda = 0.1;  // Lambda = Lambda_bar = 0.1 I3 (seed L3633-3637)
  OrbitParams orbit;
  ReactionWheelParams wheels;
  /// The wheels' distribution matrix A_w (column i: wheel i's unit spin axis, body axes) when
  /// the wheels are not the alpha/beta pyramid of `wheels.pyramid` (a scenario's actual axes);
  /// used instead of wheel_distribution_matrix(pyramid) everywhere: A_w+, h, the deliverable box.
  std::optional<Matrix34> distribution_matrix;
  /// The controller's model: J_d, J_dd of (3.35) come from it, TVIMSMC's J(delta) too.
  DeployingSatelliteParams model;
  Eigen::Matrix3d inertia_bound = table_3_1_inertia_bound();  // J_hat
  /// ||D|| <= and ||D'|| <= (D = tau_g + tau_a + tau_u): not given (spec §6.2.5 [INTERP]).
  double disturbance_bound_Nm = 0.07;
  double disturbance_rate_bound_Nm_s = 1e-3;
};

/// The state every law evaluates at a control instant. omega_ob' is not measured: the thesis
/// assumes it available (seed L2751-2755); it is the backward difference of the sampled
/// omega_ob (spec §6 [INTERP]), zero at the first sample.
struct SlidingState {
  Eigen::Matrix3d R_bo;
  Eigen::Vector3d omega;         // inertial rate (3.1), body axes
  Eigen::Vector3d omega_ob;
  Eigen::Vector3d omega_ob_dot;
  Eigen::Vector3d omega_dot;     // omega_ob' - omega_ob x (R_bo o_omega_io)
  Eigen::Vector3d eps_dot;       // Xi omega_ob / 2
  double eta_dot = 0;
  Eigen::Vector3d s, s_dot;      // (3.22) and s' = omega_ob' + Lambda eps'
  Eigen::Vector3d h;             // wheel momentum, body axes
  double dt = 0;                 // time since the previous sample (0 at the first)
};

/// Base of the Chapter 3 laws: the surface, the rate estimate and the allocation. A law is
/// `compute(measurement) -> command`, once per control instant in time order; `reset` forgets
/// the history (the rate estimate and any integrator).
class AttitudeController {
 public:
  explicit AttitudeController(const AttitudeControlParams& params);
  virtual ~AttitudeController() = default;
  void compute(const AttitudeMeasurement& m, AttitudeCommand& out);
  virtual void reset();
  const AttitudeControlParams& params() const { return p_; }
  const Matrix34& A_w() const { return A_w_; }
  const Matrix43& A_w_pinv() const { return A_w_pinv_; }
  const InertiaRateBounds& rate_bounds() const { return rate_bounds_; }
  const DeployingSatellite& model() const { return model_; }

  /// (3.49) with the printed "(omega_ob + Lambda eps)" read as ||s||: ||Psi|| <= ||D|| +
  /// ||S(w)|| ||J|| ||w|| + ||J|| ||R_bo'|| ||o_w_io|| + J_d ||w|| + ||J|| Lambda ||eps'|| + J_d ||s||/2,
  /// with ||J|| = ||J_hat|| and ||J'|| = J_d (spec §6.3.5 [INTERP]).
  double psi_norm_bound(const SlidingState& x, double J_norm) const;

 protected:
  /// The law: U from the sliding state; fills the command's s, s_dot, gain and bound too.
  virtual void law(const AttitudeMeasurement& m, const SlidingState& x, AttitudeCommand& out) = 0;

  AttitudeControlParams p_;
  DeployingSatellite model_;
  Matrix34 A_w_;
  Matrix43 A_w_pinv_;
  InertiaRateBounds rate_bounds_;
  double J_hat_norm_;

 private:
  bool started_ = false;
  double t_prev_ = 0;
  Eigen::Vector3d omega_ob_prev_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega_ob_dot_prev_ = Eigen::Vector3d::Zero();
};

/// (a) Conventional first-order SMC (§3.4.1; its satellite form is not written out, seed
/// L2595-2680): U = -K_c o sgn(s), K_c,i = ||Psi|| + delta_c (spec §6.1 [INTERP]).
class ConventionalSmc : public AttitudeController {
 public:
  ConventionalSmc(const AttitudeControlParams& params, double delta_c_Nm = 0.01)
      : AttitudeController(params), delta_c_(delta_c_Nm) {}

 protected:
  void law(const AttitudeMeasurement& m, const SlidingState& x, AttitudeCommand& out) override;

 private:
  double delta_c_;
};

/// How TASMC keeps its integrator U within what the wheels can deliver (spec §13.1; the thesis
/// is silent, docs/results-chapter3.md "Decisions").
enum class TwistingAntiWindup {
  None,   // U = integral of v as printed (3.37): winds up against the 12 V limit
  Clamp,  // |U_i| <= integrator_limit (integration stops at the limit)
};

/// Which J_hat the twisting gain bound (3.35) uses (§3.4.3, seed L2970-3020).
enum class TwistingInertia {
  Constant,     // CIMSMC: the constant Table 3.1 bound
  TimeVarying,  // TVIMSMC: J_hat(t) = J(delta measured) + surplus(t)
};

struct TwistingParams {
  TwistingInertia inertia = TwistingInertia::Constant;
  Eigen::Vector3d delta_f = Eigen::Vector3d::Constant(0.01);  // N m/s (3.36), spec §6.2.6 [INTERP]
  TwistingAntiWindup anti_windup = TwistingAntiWindup::Clamp;
  /// |U_i| limit for the clamp, N m; <= 0 takes the deliverable box of the stall torque
  /// through A_w+ (`deliverable_body_torque_box`), 0.22 N m for the defaults.
  double integrator_limit_Nm = 0;
  DcMotorParams motor;  // for the default limit
  /// TVIMSMC's surplus: J_hat(t) = J(t) + kappa sin(pi tau) dJ_ext, dJ_ext the signed extreme
  /// deviation of each entry from J(0) over the deployment (spec §4.2 [INTERP]).
  double surplus_fraction = 0.1;
};

/// (b) CIMSMC and (c) TVIMSMC: the twisting algorithm (3.25), (3.33), (3.37):
/// U' = v = -M0 o sgn(s) - M1 o sgn(s'), M1 = (J F2)_max + delta_f, M0 = 2 M1 (3.36), with
/// (J F2)_max of (3.35). U is integrated (explicit Euler over the sample time) inside.
class TwistingSmc : public AttitudeController {
 public:
  TwistingSmc(const AttitudeControlParams& params, const TwistingParams& twisting);
  void reset() override;
  const Eigen::Vector3d& integrator() const { return U_; }
  double integrator_limit() const { return U_limit_; }
  /// The J_hat the gain uses at time t and measured angle (Table 3.1, or J(delta) + surplus).
  Eigen::Matrix3d inertia_estimate(double t, double deploy_angle) const;
  /// (3.35), seed L2940-2963 (terms as the spec reconstructs them).
  double gain_bound(const SlidingState& x, double J_hat_norm) const;

 protected:
  void law(const AttitudeMeasurement& m, const SlidingState& x, AttitudeCommand& out) override;

 private:
  TwistingParams t_;
  double U_limit_;
  Eigen::Matrix3d surplus_extreme_;  // dJ_ext
  Eigen::Vector3d U_ = Eigen::Vector3d::Zero();
};

/// How SQC2S's gain k_i is read (spec §13.2; docs/results-chapter3.md "Decisions").
enum class Sqc2sGain {
  /// (3.48) literally: k_i = ||Psi|| Q_i / g_i +- dbar_i. Algebraically
  /// U_i = -sgn(s_i) (||Psi|| + dbar_i |g_i| / Q_i): a relay of height >= ||Psi||.
  Printed,
  /// k_i = ||Psi|| + dbar_i in (3.39): dbar is the gain margin over the bound, the law stays
  /// the smoothed quasi-continuous one (continuous through the origin thanks to nu).
  Margin,
};

struct Sqc2sParams {
  double nu = 0.1;                                           // seed L3629-3633
  Eigen::Vector3d delta_bar = Eigen::Vector3d::Constant(0.005);  // N m
  Sqc2sGain gain = Sqc2sGain::Margin;
};

/// (d), (e) SQC2S (§3.5, from [151]): U_i = -k_i (s'_i + |s_i|^1/2 sgn s_i)/(|s'_i| + |s_i|^1/2 + nu).
class Sqc2s : public AttitudeController {
 public:
  Sqc2s(const AttitudeControlParams& params, const Sqc2sParams& sqc) : AttitudeController(params), q_(sqc) {}

 protected:
  void law(const AttitudeMeasurement& m, const SlidingState& x, AttitudeCommand& out) override;

 private:
  Sqc2sParams q_;
};

}  // namespace ffsr::deploying

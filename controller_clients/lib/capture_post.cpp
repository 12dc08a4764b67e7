// Post-capture control (spec 05 §4, seed L7336-7410): the Chapter 4 smoothed SMC on the
// updated model, tracking a planned detumbling motion.
#include <cmath>
#include <stdexcept>

#include "ffsr/capture.hpp"
#include "ffsr/sliding_mode.hpp"

namespace ffsr {
namespace {
constexpr double kPi = 3.14159265358979323846;
double wrap(double a) { return std::remainder(a, 2 * kPi); }

/// Link n with the target rigidly attached (the thesis's "system identification" update of
/// (5.49), done here from the known target model at the measured relative pose):
/// mass, CM and central inertia of the pair, in the link frame.
void merge_target(RobotModel& model, const TargetSpec& target, const Eigen::Vector3d& p_T, const Eigen::Matrix3d& R_LT) {
  RobotModel::Body& b = model.bodies.back();
  const double m_l = b.mass_kg, m_t = target.mass_kg, m = m_l + m_t;
  const Eigen::Vector3d tip = b.a_m + b.b_m;
  const Eigen::Vector3d com = (m_l * b.a_m + m_t * p_T) / m;
  auto shift = [](double mass, const Eigen::Vector3d& d) {
    return Eigen::Matrix3d(mass * (d.squaredNorm() * Eigen::Matrix3d::Identity() - d * d.transpose()));
  };
  const Eigen::Matrix3d I_t = R_LT * Eigen::Vector3d(target.inertia_kgm2.data()).asDiagonal() * R_LT.transpose();
  b.inertia_kgm2 = b.inertia_kgm2 + shift(m_l, b.a_m - com) + I_t + shift(m_t, p_T - com);
  b.mass_kg = m;
  b.a_m = com;
  b.b_m = tip - com;
  // (B.10) weights: the base's includes the wheel masses (wheel_mass_in_cm, the plant's physics).
  model.cm_mass_kg = 0;
  for (auto& body : model.bodies) model.cm_mass_kg += body.mass_kg;
  for (auto& body : model.bodies) body.cm_weight = body.mass_kg / model.cm_mass_kg;
}

}  // namespace

RobotModel make_post_capture_model(const Scenario& scenario, const PlantSnapshot& s) {
  if (!scenario.target) throw std::invalid_argument("post-capture model: the scenario has no target");
  ModelOptions options;
  options.wheel_mass_in_cm = true;  // the plant's physics: wheel masses at the base CM
  options.euler_sequence = euler_sequence_from_string(scenario.initial.euler_sequence);
  RobotModel model = make_robot_model(scenario.robot, options);
  const capture::FloatingBaseModel fb = capture::make_floating_base_model(scenario.robot);
  capture::FloatingBaseData fd(fb);
  capture::evaluate(fb, fd, s);
  const Eigen::Matrix3d R_L = fd.R.back();
  const Eigen::Matrix3d R_T = capture::rotation_from_quaternion(s.target_quaternion);
  const Eigen::Vector3d p_T = R_L.transpose() * (capture::to_eigen(s.target_position_m) - fd.joint.back());
  merge_target(model, *scenario.target, p_T, R_L.transpose() * R_T);
  return model;
}

PostCaptureSmc::PostCaptureSmc(const Scenario& scenario, const ControllerSpec& spec)
    : scenario_(scenario), dt_(scenario.dt_s) {
  ParamReader p(scenario, spec);
  p.only({"lambda", "alpha", "epsilon", "pi_bar", "b2", "c2", "tau_max", "model_A_factor", "model_B_factor",
          "boundary_layer", "allocation", "joint_decay_s", "base_ramp_fallback_s", "base_ramp_max_s", "goal_rad"});
  if (!scenario.target) p.fail("lambda", "a scenario with a \"target\"", "none");
  const int n = static_cast<int>(scenario.robot.links.size()), dof = n + 3;
  if (scenario.robot.wheels.size() != 3) p.fail("lambda", "a robot with 3 wheels", std::to_string(scenario.robot.wheels.size()));
  sequence_ = euler_sequence_from_string(scenario.initial.euler_sequence);
  auto vec = [&](const std::string& key, double fallback) {
    const std::vector<double> v = p.vector(key, static_cast<size_t>(dof), std::vector<double>(dof, fallback));
    return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(v.data(), dof));
  };
  lambda_ = vec("lambda", 3);     // Table 5.3 / 5.6
  alpha_ = vec("alpha", 0.01);
  epsilon_ = vec("epsilon", 0.1);
  pi_bar_ = p.scalar("pi_bar", 0.1);
  b2_ = p.scalar("b2", 1.1);
  c2_ = p.scalar("c2", 1.1);
  for (const LinkSpec& l : scenario.robot.links) joint_limits_.push_back(l.torque_limit_Nm);
  for (const WheelSpec& w : scenario.robot.wheels) wheel_limits_.push_back(w.torque_limit_Nm);
  double tau_max2 = 0;  // spec 05 §4 [INTERP]: ||[tau_Jmax 1_n; tau_wmax 1_3]||_2
  for (double l : joint_limits_) tau_max2 += l * l;
  for (double l : wheel_limits_) tau_max2 += l * l;
  tau_max_ = p.scalar("tau_max", std::sqrt(tau_max2));
  a_factor_ = p.scalar("model_A_factor", 1);
  b_factor_ = p.scalar("model_B_factor", 1);
  const std::string layer = p.text("boundary_layer", "implicit");
  if (layer != "implicit" && layer != "plain") p.fail("boundary_layer", "\"implicit\" or \"plain\"", "\"" + layer + "\"");
  implicit_layer_ = layer == "implicit";
  const std::string alloc = p.text("allocation", "wheel_aware");
  if (alloc != "wheel_aware" && alloc != "clip") p.fail("allocation", "\"wheel_aware\" or \"clip\"", "\"" + alloc + "\"");
  aware_allocation_ = alloc == "wheel_aware";
  joint_decay_s_ = p.scalar("joint_decay_s", 5);
  ramp_fallback_s_ = p.scalar("base_ramp_fallback_s", 5);
  ramp_max_s_ = p.scalar("base_ramp_max_s", 60);
  attitude_goal_ = Eigen::Map<const Eigen::Vector3d>(p.vector("goal_rad", 3, {0, 0, 0}).data());
  ramp_is_linear_.assign(3, false);
}

void PostCaptureSmc::plan(double t, const Eigen::VectorXd& q, const Eigen::VectorXd& q_dot) {
  planned_ = true;
  t0_ = t;
  q0_ = q;
  q0_dot_ = q_dot;
  const int n = static_cast<int>(q.size()) - 3;
  for (int i = 0; i < 3; ++i) {
    // Seed L7775-7785: the base rate decays on a linear ramp of "slope" k_i = 2 gamma(6) /
    // gamma'(6); as a time, T = -2 (gamma(6) - gamma_d) / gamma'(6) takes the attitude to its
    // goal exactly (spec 05 §4 [INTERP]). If the signs agree (T <= 0) or T is too long, a
    // cubic from (gamma(6), gamma'(6)) to (gamma_d, 0) over base_ramp_fallback_s instead.
    const double e = wrap(q(n + i) - attitude_goal_(i)), rate = q_dot(n + i);
    const double T = rate != 0 ? -2 * e / rate : -1;
    ramp_is_linear_[i] = T > 0 && T <= ramp_max_s_;
    ramp_len_(i) = ramp_is_linear_[i] ? T : ramp_fallback_s_;
  }
}

PostCaptureSmc::Desired PostCaptureSmc::desired(double t) const {
  const int dof = static_cast<int>(q0_.size()), n = dof - 3;
  Desired d{q0_, Eigen::VectorXd::Zero(dof), Eigen::VectorXd::Zero(dof)};
  const double tau = std::max(0.0, t - t0_);
  // Seed L7771-7775: each joint rate decays on a cosine from its value at the switch to zero
  // at joint_decay_s later; the angles are its integral (no final configuration is imposed).
  const double T = joint_decay_s_, s = std::min(tau, T);
  for (int i = 0; i < n; ++i) {
    const double w0 = q0_dot_(i);
    d.q(i) = q0_(i) + w0 * 0.5 * (s + T / kPi * std::sin(kPi * s / T));
    if (tau < T) {
      d.q_dot(i) = w0 * 0.5 * (1 + std::cos(kPi * tau / T));
      d.q_ddot(i) = -w0 * 0.5 * kPi / T * std::sin(kPi * tau / T);
    }
  }
  for (int i = 0; i < 3; ++i) {
    const int k = n + i;
    const double g0 = q0_(k), w0 = q0_dot_(k), L = ramp_len_(i), goal = g0 - wrap(g0 - attitude_goal_(i));
    if (tau >= L) {
      d.q(k) = goal;
      continue;
    }
    if (ramp_is_linear_[i]) {
      d.q(k) = g0 + w0 * (tau - tau * tau / (2 * L));
      d.q_dot(k) = w0 * (1 - tau / L);
      d.q_ddot(k) = -w0 / L;
    } else {  // cubic Hermite (g0, w0) -> (goal, 0)
      const double x = tau / L, h00 = 2 * x * x * x - 3 * x * x + 1, h10 = x * x * x - 2 * x * x + x,
                   h01 = -2 * x * x * x + 3 * x * x;
      const double d00 = (6 * x * x - 6 * x) / L, d10 = 3 * x * x - 4 * x + 1, d01 = (-6 * x * x + 6 * x) / L;
      const double dd00 = (12 * x - 6) / (L * L), dd10 = (6 * x - 4) / L, dd01 = (-12 * x + 6) / (L * L);
      d.q(k) = h00 * g0 + h10 * L * w0 + h01 * goal;
      d.q_dot(k) = d00 * g0 + d10 * w0 + d01 * goal;
      d.q_ddot(k) = dd00 * g0 + dd10 * w0 + dd01 * goal;
    }
  }
  return d;
}

void PostCaptureSmc::compute(const ControllerInput& in, ControllerOutput& out) {
  const PlantSnapshot& s = *in.plant;
  const int n = static_cast<int>(s.joint_angles_rad.size()), dof = n + 3;
  if (!model_) {
    model_ = std::make_unique<RobotModel>(make_post_capture_model(scenario_, s));
    ws_ = std::make_unique<RobotWorkspace>(*model_);
    aws_ = std::make_unique<smc::AsmcWorkspace>(dof);
    gains_.resize(dof);
  }
  Eigen::VectorXd q, q_dot;
  control_state_from_plant(*model_, s, q, q_dot);
  if (!planned_) plan(in.time_s, q, q_dot);
  const Desired d = desired(in.time_s);

  // (4.7) on the merged model; the nominal A_hat = a A, B_hat = b B (A' = 1.1 A_hat', B' = 0.9 B_hat').
  joint_space_dynamics(*model_, *ws_, q, q_dot);
  const Eigen::MatrixXd A_hat = a_factor_ * ws_->A, B_hat = b_factor_ * ws_->B;
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(A_hat);
  const Eigen::MatrixXd A_inv = lu.inverse();
  const Eigen::VectorXd Bq = B_hat * q_dot;
  const Eigen::VectorXd f_bar = -A_inv * Bq;  // (4.19) f_bar_hat = -A_hat^-1 B_hat (e2 + q_d')

  smc::AsmcBounds bounds;
  bounds.pi_bar = pi_bar_;
  bounds.b2 = b2_;
  bounds.c2 = c2_;
  bounds.tau_max = tau_max_;
  smc::AsmcGains& gains = gains_;
  smc::asmc_gains(bounds, A_hat, A_inv, B_hat, q_dot, alpha_, *aws_, gains);

  // (5.51): tau*_i = -lambda_i e2_i + q_di'' - f_bar_hat_i - (f** + h* + alpha_i) sat(sigma_i).
  // The boundary layer is step-consistent: with the control held over dt, sigma moves by
  // -k dt sat(); sat(sigma / (eps + k dt)) never overshoots the surface within a step.
  Eigen::VectorXd e1 = q - d.q, e2 = q_dot - d.q_dot, sigma(dof), tau_star(dof);
  for (int i = n; i < dof; ++i) e1(i) = wrap(e1(i));
  double sigma_max = 0;
  for (int i = 0; i < dof; ++i) {
    sigma(i) = smc::sliding_variable(lambda_(i), e1(i), e2(i));
    const double eps = implicit_layer_ ? epsilon_(i) + gains.k(i) * dt_ : epsilon_(i);
    tau_star(i) = d.q_ddot(i) - f_bar(i) + smc::smoothed_sliding_mode(lambda_(i), gains.k(i), eps, e1(i), e2(i));
    sigma_max = std::max(sigma_max, std::abs(sigma(i)));
  }
  Eigen::VectorXd tau = A_hat * tau_star;  // (4.12) tau = A_hat tau*

  int wheels_clipped = 0;  // by the allocation below or by the clip after it
  for (int k = 0; k < 3; ++k) wheels_clipped += std::abs(tau(n + k)) > wheel_limits_[k] ? 1 : 0;
  const bool wheel_saturated = wheels_clipped > 0;
  if (wheel_saturated && aware_allocation_) {
    // The wheels cannot deliver the base channels' demand: hold them at their limits and give
    // the joints their own accelerations tau*_J with the base accelerating as it then will.
    Eigen::Vector3d tau_w;
    for (int k = 0; k < 3; ++k) tau_w(k) = std::max(-wheel_limits_[k], std::min(wheel_limits_[k], tau(n + k)));
    const Eigen::MatrixXd A_SS = A_hat.bottomRightCorner(3, 3), A_SJ = A_hat.bottomLeftCorner(3, n);
    const Eigen::Vector3d qdd_S = A_SS.lu().solve(tau_w - Bq.tail(3) - A_SJ * tau_star.head(n));
    tau.head(n) = A_hat.topLeftCorner(n, n) * tau_star.head(n) + A_hat.topRightCorner(n, 3) * qdd_S + Bq.head(n);
    tau.tail(3) = tau_w;
  }
  const int clipped = clip_to_limits(tau.data(), joint_limits_) + wheels_clipped;
  clip_to_limits(tau.data() + n, wheel_limits_);  // a no-op after the wheel-aware allocation

  out.set("joints", std::vector<double>(tau.data(), tau.data() + n));
  out.set("wheels", std::vector<double>(tau.data() + n, tau.data() + dof));
  out.diagnostics.clear();
  for (int i = 0; i < dof; ++i) {
    const std::string name = i < n ? "joint" + std::to_string(i + 1) : std::string(i == n ? "roll" : i == n + 1 ? "pitch" : "yaw");
    out.diagnostics.emplace_back("desired_" + name + " {rad}", d.q(i));
    out.diagnostics.emplace_back("desired_" + name + "_rate {rad/s}", d.q_dot(i));
    out.diagnostics.emplace_back("sigma_" + name + " {rad/s}", sigma(i));
  }
  out.diagnostics.emplace_back("gain {rad/s^2}", gains.k(0));
  out.diagnostics.emplace_back("sigma_max {rad/s}", sigma_max);
  out.diagnostics.emplace_back("wheel_limited {1}", wheel_saturated ? 1.0 : 0.0);
  out.diagnostics.emplace_back("torques_clipped {1}", static_cast<double>(clipped));
}

std::unique_ptr<Controller> make_post_capture_smc(const Scenario& s, const ControllerSpec& c) {
  return std::make_unique<PostCaptureSmc>(s, c);
}

}  // namespace ffsr

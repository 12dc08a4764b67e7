// Hybrid motion and force control during capture (spec 05 §3.2, seed L6886-7301).
#include <cmath>
#include <stdexcept>

#include "ffsr/capture.hpp"

namespace ffsr {
namespace {
constexpr double kPi = 3.14159265358979323846;
using capture::skew;
using capture::to_eigen;
}  // namespace

CaptureHybrid::CaptureHybrid(const Scenario& scenario, const ControllerSpec& spec)
    : model_(capture::make_floating_base_model(scenario.robot)), data_(model_) {
  ParamReader p(scenario, spec);
  p.only({"kp_v", "ki_v", "kd_f", "kp_f", "kp_w", "ki_w", "force_peak_N", "force_duration_s", "spin_rate_peak_rad_s",
          "spin_duration_s", "motion_axes", "task_rows", "velocity_decomposition", "model_A_factor", "model_B_factor",
          "thread_compensation", "loop"});
  const std::string loop = p.text("loop", "both");
  if (loop != "both" && loop != "motion" && loop != "force")
    p.fail("loop", "\"both\", \"motion\" (the arm's part, joints) or \"force\" (the force loop, joint_force)",
           "\"" + loop + "\"");
  loop_ = loop == "motion" ? Loop::Motion : loop == "force" ? Loop::Force : Loop::Both;
  if (!scenario.target) p.fail("force_peak_N", "a scenario with a \"target\"", "none");
  const TargetSpec& t = *scenario.target;
  if (t.contact.model == ContactSpec::Model::HuntCrossley)
    p.fail("force_peak_N", "a target contact with a stiffness_N_m (spring or screw)", "hunt_crossley");
  stiffness_ = t.contact.stiffness_N_m;
  if (t.contact.model == ContactSpec::Model::Screw) {
    const std::string thread = p.text("thread_compensation", "on");
    if (thread != "on" && thread != "off") p.fail("thread_compensation", "\"on\" or \"off\"", "\"" + thread + "\"");
    pitch_ = thread == "on" ? t.contact.pitch_m : 0.0;
  }
  target_mass_ = t.mass_kg;
  target_inertia_ = Eigen::Vector3d(t.inertia_kgm2.data()).asDiagonal();
  a_t_ = Eigen::Vector3d(t.grapple_point_m.data());
  u_n_ = Eigen::Vector3d(t.surface_normal.data());
  kp_v_ = p.scalar("kp_v", 16);
  ki_v_ = p.scalar("ki_v", 64);
  kd_f_ = p.scalar("kd_f", 16);
  kp_f_ = p.scalar("kp_f", 64);
  kp_w_ = p.scalar("kp_w", 16);
  ki_w_ = p.scalar("ki_w", 64);
  force_peak_ = p.scalar("force_peak_N", 2);
  force_duration_ = p.scalar("force_duration_s", 5);
  spin_peak_ = p.scalar("spin_rate_peak_rad_s", 0);
  spin_duration_ = p.scalar("spin_duration_s", force_duration_);
  a_factor_ = p.scalar("model_A_factor", 1);
  b_factor_ = p.scalar("model_B_factor", 1);
  if (!(a_factor_ > 0) || !(b_factor_ > 0)) p.fail("model_A_factor", "positive model factors", "a non-positive one");
  const std::string decomposition = p.text("velocity_decomposition", "printed");
  if (decomposition != "printed" && decomposition != "exact")
    p.fail("velocity_decomposition", "\"printed\" or \"exact\"", "\"" + decomposition + "\"");
  printed_ = decomposition == "printed";

  // Motion axes tS_v: 3 numbers per axis, target frame, each normal to the surface normal.
  const auto it = spec.params.find("motion_axes");
  std::vector<double> axes = it == spec.params.end() ? std::vector<double>{0, 1, 0} : it->second;
  if (axes.empty() || axes.size() % 3 != 0 || axes.size() > 6)
    p.fail("motion_axes", "1 or 2 axes of 3 numbers each (target frame)", std::to_string(axes.size()) + " numbers");
  S_v_.resize(3, static_cast<Eigen::Index>(axes.size() / 3));
  for (Eigen::Index j = 0; j < S_v_.cols(); ++j) {
    S_v_.col(j) = Eigen::Vector3d(axes[3 * j], axes[3 * j + 1], axes[3 * j + 2]);
    if (S_v_.col(j).norm() == 0 || std::abs(S_v_.col(j).normalized().dot(u_n_)) > 1e-9)
      p.fail("motion_axes", "non-zero axes normal to target.surface_normal", "an axis that is not");
    S_v_.col(j).normalize();
  }

  // Task rows of [tip linear acceleration (x, y, z); link-n angular acceleration (x, y, z)],
  // inertial: one per joint. The planar arms of the thesis: Ex1 {v_x, v_y, w_z}, Ex2 {v_x,
  // v_y, w_x, w_z} (spec 05 §3.2).
  const int n = model_.n();
  const auto given = spec.params.find("task_rows");
  const std::vector<double> rows = given != spec.params.end() ? given->second
                                   : n == 3                   ? std::vector<double>{0, 1, 5}
                                   : n == 4                   ? std::vector<double>{0, 1, 3, 5}
                                                              : std::vector<double>{0, 1, 2, 3, 4, 5};
  if (rows.empty() || rows.size() > 6)
    p.fail("task_rows", "1 to 6 row indices", std::to_string(rows.size()) + " numbers");
  for (double r : rows) {
    if (r < 0 || r > 5 || r != std::floor(r)) p.fail("task_rows", "indices 0..5 of [v_x, v_y, v_z, w_x, w_y, w_z]", std::to_string(r));
    rows_.push_back(static_cast<int>(r));
  }
  for (const LinkSpec& l : scenario.robot.links) limits_.push_back(l.torque_limit_Nm);
}

void CaptureHybrid::compute(const ControllerInput& in, ControllerOutput& out) {
  const PlantSnapshot& s = *in.plant;
  const int n = model_.n(), nu = model_.nu();
  capture::evaluate(model_, data_, s);
  const Eigen::Matrix3d R = capture::rotation_from_quaternion(s.target_quaternion);  // Ra_t
  const Eigen::Matrix3d R_e = capture::rotation_from_quaternion(s.end_effector_quaternion);
  if (!started_) {
    started_ = true;
    t0_ = in.time_s;
    R_rel0_ = R.transpose() * R_e;  // keep the initial relative posture (seed L7574-7578)
  }
  const double t = in.time_s - t0_;

  const Eigen::Vector3d r_t = to_eigen(s.target_position_m), v_t = to_eigen(s.target_linear_velocity_m_s);
  const Eigen::Vector3d w_t = to_eigen(s.target_angular_velocity_rad_s);
  const Eigen::Vector3d r_e = data_.tip, v_e = data_.tip_velocity, w_e = data_.ee_angular_velocity;
  const Eigen::Vector3d F_e = to_eigen(s.contact_force_N), T_c = to_eigen(s.contact_torque_Nm);
  const Eigen::Vector3d r = r_e - r_t;

  // The target's motion (5.1), (5.4) from its known model and the measured contact wrench
  // (the force acts at the tip's location, the plant's convention).
  const Eigen::Matrix3d I_t = R * target_inertia_ * R.transpose();
  const Eigen::Vector3d a_tgt = F_e / target_mass_;
  const Eigen::Vector3d wdot_t = I_t.ldlt().solve(r.cross(F_e) + T_c - w_t.cross(I_t * w_t));

  // Force subspace: tF_ef = tS_f^+ tF_e, and (5.45) tF_ef' ~ k (tv_e - tr_tf').
  const Eigen::Vector3d n_G = R * u_n_;
  const double F_ef = n_G.dot(F_e);
  // Screw: f_n = k (delta + h), so the force also grows as the thread advances, h' = dtheta'
  // p / 2 pi (spec 05 §2.4.2); (5.45) and (5.41) count delta only. With thread_compensation
  // (default) the estimate and the feedforward add the thread's advance.
  const double lead = pitch_ / (2 * kPi);
  const double h_dot = lead * n_G.dot(w_e - w_t);
  const double Fdot_ef = stiffness_ * (n_G.dot(v_e - v_t - w_t.cross(R * a_t_)) + h_dot);
  const Pulse fd = Pulse::at(t, force_peak_, force_duration_);
  const double F_d = -fd.value, Fd_dot = -fd.rate, Fd_ddot = -fd.accel;  // negative = push

  // Motion subspace: (5.37) tr_ev = tS_v^+ tR_a (r_e - r_t), held at tS_v^+ ta_t; (5.38) tv_ev.
  const Eigen::Vector3d p_T = R.transpose() * r;
  const Eigen::VectorXd e_rv = S_v_.transpose() * (p_T - a_t_);
  const Eigen::VectorXd v_ev = S_v_.transpose() * (R.transpose() * (v_e - v_t - w_t.cross(r)));
  const Eigen::MatrixXd aS_v = R * S_v_;
  const Eigen::MatrixXd aSdot_v = skew(w_t) * aS_v;
  const Eigen::Vector3d aS_f = R * u_n_ / stiffness_;  // Ra_t tC tS_f, tC = diag(1/k_delta) (5.34)
  const Eigen::Vector3d aSdot_f = w_t.cross(aS_f);

  // h_v' of (5.42). h_v = v_t - Ra_t tS_v tS_v^+ tR_a' (r_e - r_t) as printed in (5.41); the
  // exact decomposition keeps the whole target-rotation term, h_v = v_t + w_t x (r_e - r_t).
  const Eigen::Vector3d wr = w_t.cross(r);
  const Eigen::Vector3d wr_dot = wdot_t.cross(r) + w_t.cross(v_e - v_t);
  Eigen::Vector3d hv_dot;
  if (printed_) {
    const Eigen::Matrix3d P = aS_v * aS_v.transpose();
    const Eigen::Matrix3d P_dot = skew(w_t) * P - P * skew(w_t);
    hv_dot = a_tgt + P_dot * wr + P * wr_dot;
  } else {
    hv_dot = a_tgt + wr_dot;
  }
  // (5.43)-(5.44), with tv_evd = 0 and the integral of tv_ev taken as the position error.
  const Eigen::Vector3d alpha_vs = aSdot_v * v_ev - kp_v_ * aS_v * v_ev - ki_v_ * aS_v * e_rv;
  const Eigen::Vector3d alpha_fs =
      aSdot_f * Fdot_ef + aS_f * Fd_ddot - kd_f_ * aS_f * (Fdot_ef - Fd_dot) - kp_f_ * aS_f * (F_ef - F_d);
  // The thread's part of the EE motion along the normal, -Ra_t u_n h', differentiated (with
  // h'' from the desired spin acceleration, which the orientation loop tracks).
  const Pulse spin = Pulse::at(t, spin_peak_, spin_duration_);
  const Eigen::Vector3d alpha_thread = -w_t.cross(n_G) * h_dot - n_G * lead * spin.rate;
  const Eigen::Vector3d alpha_v = hv_dot + alpha_vs + alpha_fs + alpha_thread;

  // (5.46) with w_ed = Ra_t (tw_t + u_n dtheta_d') (Ex2; dtheta_d = 0 in Ex1). The integral
  // of (w_e - w_ed) is the orientation error from the initial relative posture, taken
  // geometrically (drift-free, identical to first order).
  const Eigen::Vector3d w_ed = w_t + n_G * spin.value;
  const Eigen::Vector3d wdot_ed = wdot_t + w_t.cross(n_G) * spin.value + n_G * spin.rate;
  const Eigen::Matrix3d R_ed = R * Eigen::AngleAxisd(spin.integral, u_n_).toRotationMatrix() * R_rel0_;
  const Eigen::Vector3d e_w = capture::rotation_vector(R_e * R_ed.transpose());
  const Eigen::Vector3d beta_w = wdot_ed - kp_w_ * (w_e - w_ed) - ki_w_ * e_w;

  // (5.32): the joint torques that realise [alpha_v; beta_w] on the task rows. Nominal
  // model M_hat = a M, c_hat = b c (the thesis's A_F = 1.1 A_hat, B_F = 0.9 B_hat).
  Eigen::VectorXd Q_known = -data_.c * b_factor_;
  Q_known += capture::tip_generalized_force(data_, -F_e, -T_c);  // the contact wrench on the EE
  for (int k = 0; k < model_.m(); ++k) Q_known(6 + n + k) += s.applied_wheel_torque_Nm[k];
  const Eigen::LDLT<Eigen::MatrixXd> M_hat((a_factor_ * data_.M).eval());
  Eigen::MatrixXd S_J = Eigen::MatrixXd::Zero(nu, n);
  for (int i = 0; i < n; ++i) S_J(6 + i, i) = 1;
  const Eigen::MatrixXd MinvS = M_hat.solve(S_J);
  const Eigen::VectorXd u_free = M_hat.solve(Q_known);
  const int nr = static_cast<int>(rows_.size());
  Eigen::MatrixXd G(nr, n);
  Eigen::VectorXd rhs(nr);
  Eigen::Matrix<double, 6, 1> a_des, bias, a_force = Eigen::Matrix<double, 6, 1>::Zero();
  a_des << alpha_v, beta_w;
  bias << data_.tip_bias_acceleration, data_.ee_bias_angular_acceleration;
  a_force.head<3>() = alpha_fs;  // the force loop's part of the task acceleration (5.44)
  for (int k = 0; k < nr; ++k) {
    const int row = rows_[k];
    const Eigen::RowVectorXd J = row < 3 ? data_.J_tip.row(row) : data_.J_ee_angular.row(row - 3);
    G.row(k) = J * MinvS;
    switch (loop_) {
      case Loop::Both: rhs(k) = a_des(row) - bias(row) - J.dot(u_free); break;
      case Loop::Motion: rhs(k) = a_des(row) - a_force(row) - bias(row) - J.dot(u_free); break;
      case Loop::Force: rhs(k) = a_force(row); break;  // linear: no bias, no known forces
    }
  }
  Eigen::VectorXd tau = nr == n ? Eigen::VectorXd(G.fullPivLu().solve(rhs)) : Eigen::VectorXd(G.completeOrthogonalDecomposition().solve(rhs));
  const int clipped = clip_to_limits(tau.data(), limits_);

  out.set(channels().front(), std::vector<double>(tau.data(), tau.data() + tau.size()));
  out.diagnostics = {{"force {N}", F_ef},
                     {"force_desired {N}", F_d},
                     {"force_error {N}", F_ef - F_d},
                     {"force_rate_estimate {N/s}", Fdot_ef},
                     {"motion_error_1 {m}", e_rv(0)},
                     {"motion_error_2 {m}", e_rv.size() > 1 ? e_rv(1) : 0.0},
                     {"orientation_error {rad}", e_w.norm()},
                     {"spin_angle_desired {rad}", spin.integral},
                     {"spin_rate_desired {rad/s}", spin.value},
                     {"torques_clipped {1}", static_cast<double>(clipped)}};
}

std::unique_ptr<Controller> make_capture_hybrid(const Scenario& s, const ControllerSpec& c) {
  return std::make_unique<CaptureHybrid>(s, c);
}

}  // namespace ffsr

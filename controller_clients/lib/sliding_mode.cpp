// Shared sliding-mode machinery (see sliding_mode.hpp).
#include "ffsr/sliding_mode.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace ffsr::smc {

// (4.25), seed L4700-4708.
double sat(double sigma, double epsilon) {
  if (std::abs(sigma) > epsilon) return sgn(sigma);
  return sigma / epsilon;
}

// (4.24), seed L4690: the channel part of tau*_i = -lambda e2 + q_d'' - f_bar_hat - k sat(sigma).
double smoothed_sliding_mode(double lambda, double gain, double epsilon, double e1, double e2) {
  return -lambda * e2 - gain * sat(sliding_variable(lambda, e1, e2), epsilon);
}

// ---------------------------------------------------------------------------------------
// ASMC
// ---------------------------------------------------------------------------------------

void AsmcGains::resize(int channels) {
  f_star2.setZero(channels);
  h_star.setZero(channels);
  k.setZero(channels);
}

AsmcWorkspace::AsmcWorkspace(int channels) : gram(channels, channels), eig(channels) {}

namespace {
/// Largest and smallest singular values of M, from the eigenvalues of M^T M.
void singular_extremes(const Eigen::MatrixXd& M, AsmcWorkspace& ws, double& largest, double& smallest) {
  ws.gram.noalias() = M.transpose() * M;
  ws.eig.compute(ws.gram, Eigen::EigenvaluesOnly);
  const auto& ev = ws.eig.eigenvalues();  // ascending
  largest = std::sqrt(std::max(ev[ev.size() - 1], 0.0));
  smallest = std::sqrt(std::max(ev[0], 0.0));
}
}  // namespace

// (4.19)-(4.20), seed L4504-4560; k_ri of (4.22), seed L4590.
void asmc_gains(const AsmcBounds& b, const Eigen::MatrixXd& A_hat, const Eigen::MatrixXd& A_hat_inv,
                const Eigen::MatrixXd& B_hat, const Eigen::VectorXd& x_dot, const Eigen::VectorXd& alpha,
                AsmcWorkspace& ws, AsmcGains& out) {
  double a_max = 0, a_min = 0, b_max = 0, b_min = 0;
  singular_extremes(A_hat, ws, a_max, a_min);
  singular_extremes(B_hat, ws, b_max, b_min);
  out.norm_A = a_max;
  out.norm_A_inv = a_min > 0 ? 1.0 / a_min : std::numeric_limits<double>::infinity();
  out.norm_B = b_max;
  const double rate = x_dot.norm();  // ||e2 + x_d'||
  // f** = (b2 c2 + 1) ||A^-1|| ||B|| ||x'||; h* = c2 pi ||A^-1|| ||A|| ||A^-1|| tau_max.
  const double f_common = b.f_scale * (b.b2 * b.c2 + 1.0) * out.norm_B * rate;
  const double h_common = b.c2 * b.pi_bar * out.norm_A * out.norm_A_inv * b.tau_max;
  for (Eigen::Index i = 0; i < x_dot.size(); ++i) {
    // The leading ||A^-1||: the printed scalar (every channel alike), or channel i's row of
    // A^-1 (what maps a torque error into channel i's acceleration; spec §3.2 option (b)).
    const double lead = b.norm == AsmcBounds::Norm::Spectral ? out.norm_A_inv : A_hat_inv.row(i).norm();
    out.f_star2[i] = lead * f_common;
    out.h_star[i] = lead * h_common;
    out.k[i] = out.f_star2[i] + out.h_star[i] + alpha[i];
  }
}

// ---------------------------------------------------------------------------------------
// AVSC
// ---------------------------------------------------------------------------------------

// (4.30)/(4.52), seed L4790, L5080: e1' - |(-2 kappa e1)^0.5| for e1 < 0, e1' + |(2 kappa e1)^0.5|
// otherwise.
double AvscChannel::switching_curve(double kappa, double e1, double e2) {
  return e1 < 0 ? e2 - std::sqrt(-2.0 * kappa * e1) : e2 + std::sqrt(2.0 * kappa * e1);
}

double AvscChannel::step(double e1, double e2) {
  sigma_bar_ = switching_curve(p_.kappa(), e1, e2);
  sigma_ = sliding_variable(p_.lambda, e1, e2);
  const bool near_origin = std::abs(e1) < p_.mu1 && std::abs(e2) < p_.mu2;  // Phase III entry, seed L5212
  if (!started_) {
    started_ = true;
    phase_ = near_origin ? Phase::Constrained : Phase::Reaching;
    reach_sign_ = sgn(sigma_bar_);
    kappa_c_ = kappa_m_ = 0;
    M_ = 0;
  }

  if (phase_ == Phase::Reaching) {
    if (near_origin) {
      phase_ = Phase::Constrained;
    } else if (reach_sign_ == 0 || sgn(sigma_bar_) != reach_sign_) {
      // The first sample on or past sigma_bar = 0 starts Phase II (seed L4873-4880), with
      // M(0) = +-M_max by the sign of e1 (4.37): decelerate along the parabola.
      phase_ = Phase::Convergence;
      converge_sign_ = sgn(e1);
      M_ = p_.M_max * converge_sign_;
      e1_prev_ = e1;
      e2_prev_ = e2;
      since_update_ = 0;
      kappa_c_ = kappa_m_ = M_;
      return M_;
    } else {
      return -p_.M_max * sgn(sigma_bar_);  // (4.53), seed L5090: bang-bang onto the parabola
    }
  }

  if (phase_ == Phase::Convergence) {
    // Phase II holds only in quadrants II and IV of the error plane (4.66); a state that crosses
    // e1 = 0 or stops short of the origin has left it: the sliding mode takes over
    // [INTERP: the thesis has no such exit; it never arises when the adaptation works].
    if (near_origin || sgn(e1) != converge_sign_ || e1 * e2 > 0) {
      phase_ = Phase::Constrained;
    } else {
      if (++since_update_ >= p_.update_every) {
        since_update_ = 0;
        // (4.49), seed L5010: the acceleration measured over the last sampling interval.
        if (std::abs(e1 - e1_prev_) >= p_.delta) kappa_m_ = (e2 * e2 - e2_prev_ * e2_prev_) / (2.0 * (e1 - e1_prev_));
        // (4.48): the acceleration of the parabola through the present point and the origin.
        if (std::abs(e1) >= p_.delta) kappa_c_ = e2 * e2 / (2.0 * e1);
        // (4.47), seed L5004: h ~ kappa_m - M(t - T), so M(t) = kappa_c - h.
        M_ = kappa_c_ - kappa_m_ + M_;
        e1_prev_ = e1;
        e2_prev_ = e2;
      }
      return M_;  // (4.57): M held between samples
    }
  }

  return smoothed_sliding_mode(p_.lambda, p_.M_max, p_.epsilon, e1, e2);  // (4.67), seed L5215
}

// ---------------------------------------------------------------------------------------
// Figures of merit, references
// ---------------------------------------------------------------------------------------

double settling_time(const std::vector<double>& t, const std::vector<double>& e, double band, double dt) {
  if (t.empty() || t.size() != e.size()) throw std::invalid_argument("settling_time: t and e must have the same non-zero size");
  for (std::size_t k = e.size(); k-- > 0;) {
    if (std::abs(e[k]) > band) {
      if (k + 1 == e.size()) return std::numeric_limits<double>::infinity();
      return t[k] + dt;
    }
  }
  return t.front();
}

// (4.75), seed L5752-5764: q_d = q0 + (15 t^4 - 6 t^5 - 10 t^3)(q0 - q_f) = q0 + s (q_f - q0).
Quintic Quintic::at(double t, double t0, double duration) {
  Quintic r;
  if (!(duration > 0)) throw std::invalid_argument("Quintic: duration must be > 0");
  const double u = (t - t0) / duration;
  if (u <= 0) return r;
  if (u >= 1) {
    r.s = 1;
    return r;
  }
  const double u2 = u * u, u3 = u2 * u;
  r.s = u3 * (10 - 15 * u + 6 * u2);
  r.s_dot = 30 * u2 * (1 - 2 * u + u2) / duration;
  r.s_ddot = 60 * u * (1 - 3 * u + 2 * u2) / (duration * duration);
  return r;
}

// ---------------------------------------------------------------------------------------
// Nominal model and decoupling
// ---------------------------------------------------------------------------------------

namespace {
RobotModel build_model(const RobotSpec& robot, const NominalModelOptions& o) {
  ModelOptions m;
  m.wheel_mass_in_cm = o.wheel_mass_in_cm;
  m.euler_sequence = o.euler_sequence;
  m.mass_scale = o.mass_scale;
  m.inertia_scale = o.inertia_scale;
  m.body_mass_scale = o.body_mass_scale;
  m.body_inertia_scale = o.body_inertia_scale;
  return make_robot_model(robot, m);
}
}  // namespace

NominalModel::NominalModel(const RobotSpec& robot, const NominalModelOptions& options, Space space)
    : model_(build_model(robot, options)),
      ws_(model_),
      space_(space),
      js_M_(options.jacobian_scale_M),
      js_S_(options.jacobian_scale_S),
      coriolis_scale_(options.coriolis_scale) {
  if (space == Space::Task && model_.n_joints != 3)
    throw std::invalid_argument("task space X = [Phi_S; P_e] needs exactly 3 joints, the robot has " +
                                std::to_string(model_.n_joints));
  if (!(js_M_ > 0) || !(js_S_ > 0)) throw std::invalid_argument("Jacobian scales must be > 0");
  if (!std::isfinite(coriolis_scale_)) throw std::invalid_argument("coriolis_scale must be finite");
  const int d = model_.dof();
  q_.setZero(d);
  q_dot_.setZero(d);
  X_.setZero(d);
  X_dot_.setZero(d);
  A_.setZero(d, d);
  B_.setZero(d, d);
  A_inv_.setZero(d, d);
  identity_.setIdentity(d, d);
  f_bar_.setZero(d);
  tmp_.setZero(d);
  lu_ = Eigen::PartialPivLU<Eigen::MatrixXd>(d);
  N_t_.setZero();
  N_t_inv_.setZero();
  N_t_dot_.setZero();
}

void NominalModel::task_map(const Eigen::VectorXd& q, const Eigen::VectorXd& q_dot) {
  task_space_map(model_, ws_, q, q_dot);
  // Table 4.4: the nominal Jacobians are the true ones divided by the posed error, so the
  // scales multiply J_M, J_S (and their rates) inside N~ (4.68)-(4.69).
  N_t_ = ws_.N_tilde;
  N_t_.bottomLeftCorner<3, 3>() *= js_M_;
  N_t_.bottomRightCorner<3, 3>() *= js_S_;
  N_t_dot_ = ws_.N_tilde_dot;
  N_t_dot_.bottomLeftCorner<3, 3>() *= js_M_;
  N_t_dot_.bottomRightCorner<3, 3>() *= js_S_;
  const Eigen::Matrix3d J_M_inv = N_t_.bottomLeftCorner<3, 3>().inverse();
  N_t_inv_.setZero();
  N_t_inv_.topLeftCorner<3, 3>().noalias() = -J_M_inv * N_t_.bottomRightCorner<3, 3>();
  N_t_inv_.topRightCorner<3, 3>() = J_M_inv;
  N_t_inv_.bottomLeftCorner<3, 3>().setIdentity();
}

void NominalModel::evaluate(const PlantSnapshot& snapshot) {
  control_state_from_plant(model_, snapshot, q_, q_dot_);
  joint_space_dynamics(model_, ws_, q_, q_dot_);
  if (space_ == Space::Task) {
    task_map(q_, q_dot_);
    // Direct end-point control feeds back the measured end-effector (seed L5834-5836).
    X_.head<3>() = q_.tail<3>();
    X_dot_.head<3>() = q_dot_.tail<3>();
    for (int k = 0; k < 3; ++k) {
      X_[3 + k] = snapshot.end_effector_position_m[k];
      X_dot_[3 + k] = snapshot.end_effector_velocity_m_s[k];
    }
  }
  finish();
}

void NominalModel::evaluate(const Eigen::VectorXd& q, const Eigen::VectorXd& q_dot) {
  q_ = q;
  q_dot_ = q_dot;
  joint_space_dynamics(model_, ws_, q_, q_dot_);
  if (space_ == Space::Task) {
    task_map(q_, q_dot_);  // also the nominal P_e
    X_.head<3>() = q_.tail<3>();
    X_.tail<3>() = ws_.P_e;
    X_dot_.noalias() = N_t_ * q_dot_;
  }
  finish();
}

void NominalModel::finish() {
  if (space_ == Space::Joint) {
    A_ = ws_.A;
    B_ = coriolis_scale_ * ws_.B;
  } else {
    // (4.71)-(4.72), Table 4.4: A~_hat = A_hat N~^-1, B~_hat = B_hat N~^-1 - A_hat N~^-1 N~' N~^-1.
    // Fixed 6 x 6 (task space is n = 3 only): small products on the stack, no heap.
    using Mat6 = Eigen::Matrix<double, 6, 6>;
    const Mat6 A = ws_.A, B = coriolis_scale_ * ws_.B;
    const Mat6 A_t = A * N_t_inv_;
    const Mat6 NdN = N_t_dot_ * N_t_inv_;
    A_ = A_t;
    B_ = B * N_t_inv_ - A_t * NdN;
  }
  lu_.compute(A_);
  A_inv_ = lu_.solve(identity_);  // (lu_.inverse() allocates; solving against I does not)
  tmp_.noalias() = B_ * x_dot();
  f_bar_.noalias() = -A_inv_ * tmp_;  // f_bar_hat = -A_hat^-1 B_hat x' (4.19)
}

void NominalModel::decouple(const Eigen::VectorXd& x_ddot_desired, const Eigen::VectorXd& v, Eigen::VectorXd& tau_star,
                            Eigen::VectorXd& tau) const {
  tau_star = x_ddot_desired - f_bar_ + v;  // (4.21)/(4.24): -f_i = x_d''_i - f_bar_hat_i
  tau.noalias() = A_ * tau_star;           // (4.12): tau = A_hat tau*
}

}  // namespace ffsr::smc

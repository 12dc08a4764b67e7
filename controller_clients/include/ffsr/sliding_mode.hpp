// Sliding-mode machinery shared by every decoupled (computed-torque + per-channel) controller of
// the thesis: Chapter 4's CSMC / ASMC / AVSC and task-space control, and Chapter 5's post-capture
// SMC. Pure functions and small value classes; no I/O, no middleware, no allocation per step.
//
// The idea (thesis §4.3.1-4.3.2, seed L4206-4385): with the control coordinates x (joint space
// q = [Phi_M; Phi_S], or task space X = [Phi_S; P_e]) and the model A x'' + B x' = tau, the virtual
// input tau* = A^-1 tau turns the plant into one unit-gain double integrator per channel,
//     e1_i' = e2_i,   e2_i' = f_i + tau*_i + h_i                                    (4.13)
// with e1 = x - x_d, e2 = x' - x_d', f = f_bar - x_d'' and f_bar = -A^-1 B x' the known part,
// h the lumped model error. Writing tau*_i = x_d''_i - f_bar_hat_i + v_i leaves
//     e1_i'' = v_i + h_i
// so every channel law below is a law for a double integrator: it returns the *error
// acceleration command* v_i, and `NominalModel::decouple` turns the vector v into
// tau = A_hat tau*. Units: v, gains and accelerations in the channel's unit per s^2 (rad/s^2 for
// angles, m/s^2 for end-effector coordinates); sigma in the unit per s.
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Dense>

#include "ffsr/plant_state.hpp"
#include "ffsr/robot_model.hpp"
#include "ffsr/scenario.hpp"
#include "ffsr/small_math.hpp"

namespace ffsr::smc {

// ---------------------------------------------------------------------------------------
// Channel laws
// ---------------------------------------------------------------------------------------

using ffsr::sgn;  // -1, 0 or +1 (ffsr/small_math.hpp)

/// Boundary-layer saturation (4.25), seed L4700-4708: sgn(sigma) outside |sigma| <= epsilon,
/// sigma/epsilon inside. (The thesis prints "sigma > eps_r"; the absolute value is intended.)
double sat(double sigma, double epsilon);

/// Sliding variable of order p = 2 (4.10), seed L4240: sigma = lambda e1 + e2.
inline double sliding_variable(double lambda, double e1, double e2) { return lambda * e1 + e2; }

/// The thinnest boundary layer a law sampled every dt can hold: max(epsilon, gain dt). Inside the
/// layer sigma' = -(gain/epsilon) sigma, which under a zero-order hold diverges into step-rate
/// chattering once gain dt / epsilon > 2; the floor keeps it deadbeat. (The thesis simulated in
/// continuous time; this only matters when gain dt > epsilon.)
inline double sampled_boundary_layer(double epsilon, double gain, double dt) {
  return epsilon > gain * dt ? epsilon : gain * dt;
}

/// The smoothed sliding-mode law (4.24) as an error acceleration: v = -lambda e2 - k sat(sigma, eps).
/// With k = M (constant) it is CSMC; with k = f**_i + h*_i + alpha_i it is ASMC; it is also
/// AVSC's Phase III (4.67).
double smoothed_sliding_mode(double lambda, double gain, double epsilon, double e1, double e2);

// ---------------------------------------------------------------------------------------
// ASMC gain (4.18)-(4.24)
// ---------------------------------------------------------------------------------------

/// The uncertainty bounds of (4.18) and the choices the thesis leaves open (spec UNSURE-5/6).
struct AsmcBounds {
  double pi_bar = 0.1;            // ||A - A_hat|| <= pi_bar ||A_hat||
  double b2 = 1.1, c2 = 1.1;      // upper bounds on ||B|| / ||B_hat|| and ||A^-1|| / ||A_hat^-1||
  /// ||tau|| <= tau_max in h* (4.19); the thesis never gives it (UNSURE-6).
  double tau_max = 0.1;
  /// Leading ||A_hat^-1|| factor of f** and h*: the matrix 2-norm, the same for every channel
  /// (the printed scalar form), or row i of A_hat^-1 for channel i (spec §3.2 option (b)).
  enum class Norm { Spectral, Row } norm = Norm::Spectral;
  double f_scale = 1.0;           // multiplies f** (1 = as printed; §8's calibration knob)
};

/// Per-step results of `asmc_gains`. Sized once (`resize`), then reused.
struct AsmcGains {
  Eigen::VectorXd f_star2;        // f**_i (4.20)
  Eigen::VectorXd h_star;         // h*_i  (4.19)
  Eigen::VectorXd k;              // k_ri = f**_i + h*_i + alpha_i (4.22)
  double norm_A = 0, norm_A_inv = 0, norm_B = 0;  // spectral norms of A_hat, A_hat^-1, B_hat
  void resize(int channels);
};

/// Workspace of `asmc_gains` (eigen-solvers sized once).
struct AsmcWorkspace {
  explicit AsmcWorkspace(int channels);
  Eigen::MatrixXd gram;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig;
};

/// (4.19)-(4.20), (4.22) seed L4504-4560, L4590: f** = f_scale (b2 c2 + 1) ||A_hat^-1|| ||B_hat||
/// ||x'||, h* = c2 pi_bar ||A_hat^-1|| ||A_hat|| ||A_hat^-1|| tau_max, k = f** + h* + alpha, with
/// the leading ||A_hat^-1|| per `bounds.norm` and x' = e2 + x_d' the measured rate.
void asmc_gains(const AsmcBounds& bounds, const Eigen::MatrixXd& A_hat, const Eigen::MatrixXd& A_hat_inv,
                const Eigen::MatrixXd& B_hat, const Eigen::VectorXd& x_dot, const Eigen::VectorXd& alpha,
                AsmcWorkspace& ws, AsmcGains& out);

// ---------------------------------------------------------------------------------------
// AVSC, one channel (§4.4, (4.30)-(4.67), after ref. [20])
// ---------------------------------------------------------------------------------------

struct AvscParams {
  double M_max = 0.15;     // Phase I gain, and Phase III's sliding-mode gain (spec §3.4 [INTERP])
  double h_max = 0.0525;   // uncertainty bound; kappa = M_max - h_max (4.54)
  double lambda = 2.5;     // Phase III sliding slope (4.67)
  double epsilon = 0.1 * 3.14159265358979323846 / 180;  // Phase III boundary layer
  double mu1 = 0.05 * 3.14159265358979323846 / 180;     // Phase III entry: |e1| < mu1 and
  double mu2 = 0.05 * 3.14159265358979323846 / 180;     //                  |e1'| < mu2
  int update_every = 1;    // the sampling time T in control steps: M(t) is updated every T
  double delta = 1e-9;     // guards: hold kappa_m if |e1(t) - e1(t-T)| < delta, kappa_c if |e1| < delta
  double kappa() const { return M_max - h_max; }
};

/// The three-phase adaptive variable structure law of one decoupled channel. Internal state
/// only: its phase, the previous sample and the adaptive gain M(t). `step` is called once per
/// control step with that step's errors and returns the error acceleration command v.
class AvscChannel {
 public:
  enum class Phase { Reaching = 1, Convergence = 2, Constrained = 3 };

  AvscChannel() = default;
  explicit AvscChannel(const AvscParams& params) : p_(params) {}

  /// Forget the history: the next `step` starts over (Phase I, or Phase III if already inside
  /// the mu band). Also what a new set-point does (seed L5250-5262).
  void reset() { started_ = false; }

  /// One control step at errors (e1, e2 = e1'). Returns v.
  double step(double e1, double e2);

  Phase phase() const { return phase_; }
  /// The gain in use: M_max in Phases I and III, the adaptive M(t) in Phase II.
  double gain() const { return phase_ == Phase::Convergence ? M_ : p_.M_max; }
  double kappa_c() const { return kappa_c_; }
  double kappa_m() const { return kappa_m_; }
  /// Switching curve (4.30)/(4.52) at the last step.
  double sigma_bar() const { return sigma_bar_; }
  /// Sliding variable (4.10) at the last step.
  double sigma() const { return sigma_; }
  const AvscParams& params() const { return p_; }

  /// (4.30): sigma_bar = e1' + sgn(e1) sqrt(2 kappa |e1|) (zero on the decelerating parabola).
  static double switching_curve(double kappa, double e1, double e2);

 private:
  AvscParams p_;
  bool started_ = false;
  Phase phase_ = Phase::Reaching;
  double reach_sign_ = 0;       // sgn(sigma_bar) when Phase I began
  double converge_sign_ = 0;    // sgn(e1) when Phase II began
  double M_ = 0;                // M(t)
  double e1_prev_ = 0, e2_prev_ = 0;
  int since_update_ = 0;
  double kappa_c_ = 0, kappa_m_ = 0, sigma_bar_ = 0, sigma_ = 0;
};

// ---------------------------------------------------------------------------------------
// Figures of merit and references
// ---------------------------------------------------------------------------------------

/// Settling time (spec §5.1, seed L5494): the last sample time at which |e| > band, plus one
/// step dt; t[0] if |e| never leaves the band; +infinity if the last sample is outside it.
double settling_time(const std::vector<double>& t, const std::vector<double>& e, double band, double dt);

/// The quintic rest-to-rest profile (4.75), seed L5752-5764: s(t_n) = 10 t_n^3 - 15 t_n^4 + 6 t_n^5
/// with t_n = (t - t0)/duration, clamped to [0, 1]; x_d = x0 + s (x_f - x0).
struct Quintic {
  double s = 0, s_dot = 0, s_ddot = 0;  // s and its time derivatives (1/s, 1/s^2)
  static Quintic at(double t, double t0, double duration);
};

// ---------------------------------------------------------------------------------------
// The controller's nominal model and the decoupling (4.12)
// ---------------------------------------------------------------------------------------

/// How a controller's nominal model differs from the plant: the thesis's uncertainty cases are
/// posed as parameter errors of the model against the true (Simbody) plant. A = 1.1 A_hat means
/// mass_scale = inertia_scale = 1/1.1 (H, A, B all scale with a uniform scale; seed L5560 and
/// Table 4.4). The Jacobian scales multiply the nominal J_M and J_S of N~ (Table 4.4: J_M =
/// 1.03 J_M_hat means jacobian_scale_M = 1/1.03); they touch task-space quantities only.
/// coriolis_scale multiplies the nominal B_hat after the scaled model is evaluated: a model
/// error that no physical parameter set gives, such as the thesis's B = -0.95 B_hat (seed
/// L5560) on top of A = 1.1 A_hat: B_hat = B / 1.1 from the scales, so coriolis_scale =
/// -1.1 / 0.95 makes B = -0.95 B_hat.
struct NominalModelOptions {
  double mass_scale = 1, inertia_scale = 1;
  std::vector<double> body_mass_scale, body_inertia_scale;  // ModelOptions' (empty: all 1)
  bool wheel_mass_in_cm = true;   // the plant's physics (the wheels are point masses at the base CM)
  EulerSequence euler_sequence = EulerSequence::XYZ;
  double jacobian_scale_M = 1, jacobian_scale_S = 1;
  double coriolis_scale = 1;
};

/// The nominal model a decoupled controller carries, evaluated at the measured state, and the
/// decoupling tau = A_hat tau*. Coordinates are joint space (q, A_hat, B_hat of (4.7)) or task
/// space (X = [Phi_S; P_e], A~_hat, B~_hat of (4.72) with the nominal N~_hat; n = 3 only).
/// One object per controller; nothing allocates after construction.
class NominalModel {
 public:
  enum class Space { Joint, Task };

  NominalModel(const RobotSpec& robot, const NominalModelOptions& options, Space space);

  Space space() const { return space_; }
  int channels() const { return model_.dof(); }
  const RobotModel& model() const { return model_; }
  RobotWorkspace& workspace() { return ws_; }

  /// Reads the state from a published snapshot and evaluates the model there: q, q' always;
  /// in task space also X (attitude, and the measured end-effector position from the system CM)
  /// and X' (attitude rate, measured end-effector velocity). Then A, B (the space's), A^-1 and
  /// f_bar_hat = -A^-1 B x'.
  void evaluate(const PlantSnapshot& snapshot);
  /// Same from q, q' directly (joint rates, Euler rates); task space takes X, X' from the nominal
  /// kinematics (exact when the Jacobian scales are 1).
  void evaluate(const Eigen::VectorXd& q, const Eigen::VectorXd& q_dot);

  const Eigen::VectorXd& q() const { return q_; }
  const Eigen::VectorXd& q_dot() const { return q_dot_; }
  /// The controlled coordinates: q (joint space) or X (task space), and their rates.
  const Eigen::VectorXd& x() const { return space_ == Space::Joint ? q_ : X_; }
  const Eigen::VectorXd& x_dot() const { return space_ == Space::Joint ? q_dot_ : X_dot_; }
  const Eigen::MatrixXd& A() const { return A_; }        // A_hat or A~_hat
  const Eigen::MatrixXd& B() const { return B_; }        // B_hat or B~_hat
  const Eigen::MatrixXd& A_inv() const { return A_inv_; }
  const Eigen::VectorXd& f_bar() const { return f_bar_; }  // f_bar_hat = -A^-1 B x'
  /// Nominal N~_hat (with the Jacobian scales) and its inverse and derivative at the last
  /// evaluation (task space only).
  const Eigen::Matrix<double, 6, 6>& N_tilde() const { return N_t_; }
  const Eigen::Matrix<double, 6, 6>& N_tilde_inv() const { return N_t_inv_; }
  const Eigen::Matrix<double, 6, 6>& N_tilde_dot() const { return N_t_dot_; }

  /// (4.12)-(4.13), (4.21): tau* = x_d'' - f_bar_hat + v and tau = A_hat tau*, so that channel i
  /// becomes e1_i'' = v_i (+ its share of the model error).
  void decouple(const Eigen::VectorXd& x_ddot_desired, const Eigen::VectorXd& v, Eigen::VectorXd& tau_star,
                Eigen::VectorXd& tau) const;

  /// The nominal task-space map at (q, q') (with the Jacobian scales): N~_hat, N~_hat^-1 and
  /// N~_hat' into the accessors above. Used by `evaluate` and by reference generators.
  void task_map(const Eigen::VectorXd& q, const Eigen::VectorXd& q_dot);

 private:
  void finish();
  RobotModel model_;
  RobotWorkspace ws_;
  Space space_;
  double js_M_, js_S_, coriolis_scale_;
  Eigen::VectorXd q_, q_dot_, X_, X_dot_;
  Eigen::MatrixXd A_, B_, A_inv_, identity_;
  Eigen::VectorXd f_bar_, tmp_;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu_;
  Eigen::Matrix<double, 6, 6> N_t_, N_t_inv_, N_t_dot_;
};

}  // namespace ffsr::smc

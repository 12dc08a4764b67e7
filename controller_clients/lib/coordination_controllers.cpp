// The thesis's Chapter 4 coordination controllers: each drives the arm joints AND the reaction
// wheels together through the decoupling tau = A_hat tau* (§4.3.2), one law per channel:
//   csmc             smoothed sliding mode, constant gain M_i            (4.24) with k = M
//   asmc             smoothed sliding mode, adaptive gain f** + h* + alpha (4.19)-(4.24)
//   avsc             adaptive variable structure control, three phases    (4.30)-(4.67)
//   task_space_csmc  CSMC on X = [Phi_S; P_e] (direct end-point control)  (4.68)-(4.74)
// Joint-space controllers track a set-point, a quintic (4.75), or a quintic end-effector path
// mapped into joint space through the nominal kinematics (indirect end-point control, Fig 4.5).
// Parameters and defaults: the table in docs/results-chapter4.md (Table 4.2, spec UNSURE-1..15).
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "ffsr/controller.hpp"
#include "ffsr/robot_model.hpp"
#include "ffsr/sliding_mode.hpp"

namespace ffsr {
namespace {

using smc::NominalModel;
using Space = NominalModel::Space;
constexpr double kPi = 3.14159265358979323846;
constexpr double kRadPerDeg = kPi / 180;

/// Table 4.2 values for the three-link robot, in the order of the space's channels
/// (joint space [phi1 phi2 phi3 alpha beta gamma], task space [alpha beta gamma x y z]).
std::vector<double> table(Space space, int n, std::vector<double> joint_or_ee, std::vector<double> attitude) {
  if (n != 3) return {};  // no thesis default for another arm: the key is then required
  std::vector<double> v;
  if (space == Space::Joint) {
    v = joint_or_ee;
    v.insert(v.end(), attitude.begin(), attitude.end());
  } else {
    v = attitude;
    v.insert(v.end(), joint_or_ee.begin(), joint_or_ee.end());
  }
  return v;
}

/// Parameter access on top of ParamReader: typed checks that name controllers[i].params.KEY.
class Params {
 public:
  Params(const Scenario& scenario, const ControllerSpec& spec) : reader_(scenario, spec), spec_(spec) {}
  const ParamReader& reader() const { return reader_; }

  std::vector<double> positive(const std::string& key, size_t size, std::vector<double> fallback) const {
    numeric_only(key);
    if (fallback.empty() && !spec_.params.count(key)) reader_.fail(key, std::to_string(size) + " numbers", "missing");
    auto v = reader_.vector(key, size, std::move(fallback));
    for (double x : v)
      if (!(x > 0)) reader_.fail(key, "numbers > 0", number(x));
    return v;
  }
  std::vector<double> any(const std::string& key, size_t size, std::vector<double> fallback) const {
    numeric_only(key);
    if (fallback.empty() && !spec_.params.count(key)) reader_.fail(key, std::to_string(size) + " numbers", "missing");
    return reader_.vector(key, size, std::move(fallback));
  }
  double scalar(const std::string& key, double fallback, double min_exclusive) const {
    numeric_only(key);
    const double x = reader_.scalar(key, fallback);
    if (!(x > min_exclusive)) reader_.fail(key, "a number > " + number(min_exclusive), number(x));
    return x;
  }
  double non_negative(const std::string& key, double fallback) const {
    numeric_only(key);
    const double x = reader_.scalar(key, fallback);
    if (!(x >= 0)) reader_.fail(key, "a number >= 0", number(x));
    return x;
  }
  double any_scalar(const std::string& key, double fallback) const {
    numeric_only(key);
    return reader_.scalar(key, fallback);
  }
  static std::string number(double x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", x);
    return buf;
  }
  std::string choice(const std::string& key, const std::vector<std::string>& options, const std::string& fallback) const {
    if (spec_.params.count(key)) reader_.fail(key, "a string", "a number");
    const std::string v = reader_.text(key, fallback);
    for (const auto& o : options)
      if (v == o) return v;
    std::string list;
    for (const auto& o : options) list += (list.empty() ? "" : ", ") + o;
    reader_.fail(key, "one of " + list, "\"" + v + "\"");
  }
  bool has(const std::string& key) const { return spec_.params.count(key) || spec_.string_params.count(key); }

 private:
  void numeric_only(const std::string& key) const {
    if (spec_.string_params.count(key)) reader_.fail(key, "a number or an array of numbers", "a string");
  }
  ParamReader reader_;
  const ControllerSpec& spec_;
};

/// x_d(t), x_d'(t), x_d''(t) in the controller's coordinates.
class Reference {
 public:
  enum class Kind { Setpoint, Quintic, Table };

  static Reference setpoint(Eigen::VectorXd goal) {
    Reference r;
    r.kind_ = Kind::Setpoint;
    r.goal_ = std::move(goal);
    return r;
  }
  static Reference quintic(Eigen::VectorXd start, Eigen::VectorXd goal, double t0, double duration) {
    Reference r;
    r.kind_ = Kind::Quintic;
    r.start_ = std::move(start);
    r.goal_ = std::move(goal);
    r.t0_ = t0;
    r.duration_ = duration;
    return r;
  }
  /// Samples at t0 + k dt (columns); held at the ends with zero rate.
  static Reference sampled(Eigen::MatrixXd x, Eigen::MatrixXd v, Eigen::MatrixXd a, double t0, double dt) {
    Reference r;
    r.kind_ = Kind::Table;
    r.x_ = std::move(x);
    r.v_ = std::move(v);
    r.a_ = std::move(a);
    r.t0_ = t0;
    r.dt_ = dt;
    return r;
  }

  void at(double t, Eigen::VectorXd& x, Eigen::VectorXd& v, Eigen::VectorXd& a) const {
    switch (kind_) {
      case Kind::Setpoint:
        x = goal_;
        v.setZero();
        a.setZero();
        return;
      case Kind::Quintic: {
        const auto s = smc::Quintic::at(t, t0_, duration_);  // (4.75)
        x = start_ + s.s * (goal_ - start_);
        v = s.s_dot * (goal_ - start_);
        a = s.s_ddot * (goal_ - start_);
        return;
      }
      case Kind::Table: {
        const long last = static_cast<long>(x_.cols()) - 1;
        const long k = std::lround((t - t0_) / dt_);
        const long c = k < 0 ? 0 : (k > last ? last : k);
        x = x_.col(c);
        if (k < 0 || k > last) {
          v.setZero();
          a.setZero();
        } else {
          v = v_.col(c);
          a = a_.col(c);
        }
        return;
      }
    }
  }

 private:
  Kind kind_ = Kind::Setpoint;
  Eigen::VectorXd start_, goal_;
  double t0_ = 0, duration_ = 1, dt_ = 0.01;
  Eigen::MatrixXd x_, v_, a_;
};

/// Indirect end-point control (Fig 4.5, spec §5.3 (a)): the desired joint motion of a desired
/// task-space motion X_d(t) through the NOMINAL kinematics, q_d' = N~_hat^-1 X_d',
/// q_d'' = N~_hat^-1 (X_d'' - N~_hat' q_d'), q_d = integral of q_d' from q(0) (RK4 at dt).
/// Computed once, before the run.
Reference joint_reference_of_task_path(NominalModel& nominal, const Eigen::VectorXd& q0, const Eigen::VectorXd& X0,
                                       const Eigen::VectorXd& X_goal, double t0, double duration, double dt) {
  const long samples = static_cast<long>(std::ceil(duration / dt - 1e-9)) + 1;
  const int d = nominal.channels();
  Eigen::MatrixXd xs(d, samples), vs(d, samples), as(d, samples);
  const Eigen::VectorXd span = X_goal - X0;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(d);
  auto rate = [&](double t, const Eigen::VectorXd& q) -> Eigen::VectorXd {
    nominal.task_map(q, zero);
    return nominal.N_tilde_inv() * (smc::Quintic::at(t, t0, duration).s_dot * span);
  };
  Eigen::VectorXd q = q0;
  for (long k = 0; k < samples; ++k) {
    const double t = t0 + k * dt;
    const auto s = smc::Quintic::at(t, t0, duration);
    nominal.task_map(q, zero);
    const Eigen::VectorXd q_dot = nominal.N_tilde_inv() * (s.s_dot * span);
    nominal.task_map(q, q_dot);
    xs.col(k) = q;
    vs.col(k) = q_dot;
    as.col(k) = nominal.N_tilde_inv() * (s.s_ddot * span - nominal.N_tilde_dot() * q_dot);
    const Eigen::VectorXd k1 = rate(t, q), k2 = rate(t + dt / 2, q + dt / 2 * k1), k3 = rate(t + dt / 2, q + dt / 2 * k2),
                          k4 = rate(t + dt, q + dt * k3);
    q += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return Reference::sampled(std::move(xs), std::move(vs), std::move(as), t0, dt);
}

const std::vector<std::string> kCommonKeys = {
    "mass_scale", "inertia_scale", "body_mass_scale", "body_inertia_scale", "wheel_mass_in_cm", "jacobian_scale_M", "jacobian_scale_S", "coriolis_scale", "lambda",
    "epsilon_r_rad_s", "epsilon_attitude_rad_s", "epsilon_ee_m_s", "reference", "goal_rad", "start_rad",
    "duration_s", "start_time_s", "ee_goal_m", "attitude_goal_rad"};

smc::NominalModelOptions model_options(const Params& p, const Scenario& scenario) {
  smc::NominalModelOptions o;
  o.mass_scale = p.scalar("mass_scale", 1.0, 0.0);
  o.inertia_scale = p.scalar("inertia_scale", 1.0, 0.0);
  // Per body (base, link 1..n), on top of the two above: each body's own model error.
  const size_t bodies = scenario.robot.links.size() + 1;
  o.body_mass_scale = p.positive("body_mass_scale", bodies, std::vector<double>(bodies, 1.0));
  o.body_inertia_scale = p.positive("body_inertia_scale", bodies, std::vector<double>(bodies, 1.0));
  // Table 4.1's platform mass includes the wheels, which sit at the base CM: counting them in
  // the system CM is the plant's physics and gives the thesis's P_e(0) exactly.
  o.wheel_mass_in_cm = p.choice("wheel_mass_in_cm", {"true", "false"}, "true") == "true";
  o.euler_sequence = euler_sequence_from_string(scenario.initial.euler_sequence);
  o.jacobian_scale_M = p.scalar("jacobian_scale_M", 1.0, 0.0);
  o.jacobian_scale_S = p.scalar("jacobian_scale_S", 1.0, 0.0);
  o.coriolis_scale = p.any_scalar("coriolis_scale", 1.0);
  return o;
}

Eigen::VectorXd to_vector(const std::vector<double>& v) { return Eigen::Map<const Eigen::VectorXd>(v.data(), v.size()); }

/// Common frame of the decoupled controllers: reads the state, evaluates the nominal model,
/// forms the errors against the reference, asks the law for v (one error acceleration per
/// channel), decouples, and publishes torques and diagnostics.
class DecoupledController : public Controller {
 public:
  std::vector<std::string> channels() const override { return {"joints", "wheels"}; }

  void compute(const ControllerInput& in, ControllerOutput& out) final {
    nominal_.evaluate(*in.plant);
    reference_.at(in.time_s, x_d_, x_d_dot_, x_d_ddot_);
    e1_ = nominal_.x() - x_d_;
    e2_ = nominal_.x_dot() - x_d_dot_;
    const bool restarted = in.step != last_step_ + 1;  // first call, or back after a gap (swap)
    last_step_ = in.step;
    law(restarted);
    nominal_.decouple(x_d_ddot_, v_, tau_star_, tau_);
    const int n = nominal_.model().n_joints;
    out.set_values("joints", tau_.data(), static_cast<size_t>(n));
    out.set_values("wheels", tau_.data() + n, 3);
    for (int i = 0; i < d_; ++i) {
      signal_[x_d_slot_ + i] = x_d_[i];
      signal_[e1_slot_ + i] = e1_[i];
      signal_[e2_slot_ + i] = e2_[i];
      signal_[tau_star_slot_ + i] = tau_star_[i];
    }
    out.set_diagnostics(signal_names_, signal_.data());
  }

 protected:
  DecoupledController(const Scenario& scenario, const ControllerSpec& spec, Space space,
                      const std::vector<std::string>& law_keys)
      : nominal_(scenario.robot, model_options(Params(scenario, spec), scenario), space) {
    Params p(scenario, spec);
    std::vector<std::string> known = kCommonKeys;
    known.insert(known.end(), law_keys.begin(), law_keys.end());
    p.reader().only(known);
    d_ = nominal_.channels();
    n_ = nominal_.model().n_joints;
    dt_ = scenario.dt_s;
    for (int i = 0; i < d_; ++i) {
      const bool angle = space == Space::Joint || i < 3;
      unit_.push_back(angle ? "rad" : "m");
      if (space == Space::Joint)
        name_.push_back(i < n_ ? "phi" + std::to_string(i + 1) : std::vector<std::string>{"alpha", "beta", "gamma"}[i - n_]);
      else
        name_.push_back(std::vector<std::string>{"alpha", "beta", "gamma", "x", "y", "z"}[i]);
    }
    lambda_ = to_vector(p.positive("lambda", d_, table(space, n_, {4, 6, 4}, {2.5, 2.5, 3.5})));  // Table 4.2
    // UNSURE-7: Table 4.2's eps_r = 0.1 read as 0.1 deg/s (sigma in degrees), which reproduces
    // Table 4.3; write epsilon_r_rad_s: 0.1 for the other reading.
    const double eps_deg = 0.1 * kRadPerDeg;
    if (space == Space::Joint) {
      if (p.has("epsilon_attitude_rad_s") || p.has("epsilon_ee_m_s"))
        p.reader().fail(p.has("epsilon_ee_m_s") ? "epsilon_ee_m_s" : "epsilon_attitude_rad_s",
                        "a task-space parameter only (use epsilon_r_rad_s)", "it on a joint-space controller");
      epsilon_ = to_vector(p.positive("epsilon_r_rad_s", d_, std::vector<double>(d_, eps_deg)));
    } else {
      if (p.has("epsilon_r_rad_s"))
        p.reader().fail("epsilon_r_rad_s", "epsilon_attitude_rad_s and epsilon_ee_m_s in task space", "epsilon_r_rad_s");
      const auto ea = p.positive("epsilon_attitude_rad_s", 3, {eps_deg, eps_deg, eps_deg});
      // UNSURE-13: the end-effector errors are in metres. Not the spec's example 1e-3 m/s: with
      // M = 0.25 m/s^2 that makes M dt / eps = 2.5 > 2 at dt = 0.01 s, and the sampled layer
      // chatters at the step rate; 2e-3 m/s keeps it near the angle channels' 1.15-1.43.
      const auto ee = p.positive("epsilon_ee_m_s", 3, {2e-3, 2e-3, 2e-3});
      epsilon_.resize(6);
      epsilon_ << ea[0], ea[1], ea[2], ee[0], ee[1], ee[2];
    }
    reference_ = make_reference(p, scenario, space);

    x_d_.setZero(d_);
    x_d_dot_.setZero(d_);
    x_d_ddot_.setZero(d_);
    e1_.setZero(d_);
    e2_.setZero(d_);
    v_.setZero(d_);
    tau_star_.setZero(d_);
    tau_.setZero(d_);
    x_d_slot_ = add_signal("x_d", "");
    e1_slot_ = add_signal("e1", "");
    e2_slot_ = add_signal("e2", "/s");
    tau_star_slot_ = add_signal("tau_star", "/s^2");
  }

  /// Fills v_ from e1_, e2_ (and the nominal model); `restarted` after a gap in the steps.
  virtual void law(bool restarted) = 0;

  /// Adds one diagnostic per channel, "NAME_<channel> {<unit><suffix>}"; returns its first slot.
  size_t add_signal(const std::string& name, const std::string& unit_suffix, bool unitless = false) {
    const size_t first = signal_names_.size();
    for (int i = 0; i < d_; ++i)
      signal_names_.push_back(name + "_" + name_[i] + " {" + (unitless ? std::string("1") : unit_[i] + unit_suffix) + "}");
    signal_.resize(signal_names_.size(), 0.0);
    return first;
  }
  size_t add_scalar_signal(const std::string& name_with_unit) {
    signal_names_.push_back(name_with_unit);
    signal_.push_back(0.0);
    return signal_names_.size() - 1;
  }

  NominalModel nominal_;
  int d_ = 0, n_ = 0;
  double dt_ = 0.01;
  Eigen::VectorXd lambda_, epsilon_;
  Eigen::VectorXd x_d_, x_d_dot_, x_d_ddot_, e1_, e2_, v_, tau_star_, tau_;
  std::vector<double> signal_;

 private:
  Reference make_reference(const Params& p, const Scenario& scenario, Space space) {
    // q(0) and X(0) of the scenario's initial state (the thesis starts every reference there).
    Eigen::VectorXd q0(d_);
    for (int j = 0; j < n_; ++j) q0[j] = scenario.initial.joint_angles_rad.empty() ? 0.0 : scenario.initial.joint_angles_rad[j];
    for (int k = 0; k < 3; ++k) q0[n_ + k] = scenario.initial.base_attitude_rad[k];
    const double t0 = p.any_scalar("start_time_s", 0.0);
    const double duration = p.scalar("duration_s", 30.0, 0.0);  // t_f = 30 s (seed L5762)
    const std::string kind = p.choice("reference", space == Space::Joint
                                                       ? std::vector<std::string>{"setpoint", "quintic", "endpoint_quintic"}
                                                       : std::vector<std::string>{"setpoint", "quintic"},
                                      space == Space::Joint ? "setpoint" : "quintic");
    const bool task_goal = space == Space::Task || kind == "endpoint_quintic";
    for (const char* key : {"goal_rad", "start_rad"})
      if (task_goal && p.has(key))
        p.reader().fail(key, "ee_goal_m / attitude_goal_rad for a task-space goal", key);
    for (const char* key : {"ee_goal_m", "attitude_goal_rad"})
      if (!task_goal && p.has(key))
        p.reader().fail(key, "goal_rad for a joint-space reference (or reference: endpoint_quintic)", key);
    if (!task_goal) {
      const Eigen::VectorXd goal = to_vector(p.any("goal_rad", d_, {}));
      if (kind == "setpoint") return Reference::setpoint(goal);
      const Eigen::VectorXd start = to_vector(p.any("start_rad", d_, std::vector<double>(q0.data(), q0.data() + d_)));
      return Reference::quintic(start, goal, t0, duration);
    }
    // A goal in task space: X = [attitude; end-effector], the attitude held by default.
    Eigen::VectorXd X0(6), X_goal(6);
    X0 << q0.tail<3>(), end_effector_position(nominal_.model(), nominal_.workspace(), q0.head(n_), q0.tail<3>());
    const auto att = p.any("attitude_goal_rad", 3, {q0[n_], q0[n_ + 1], q0[n_ + 2]});
    const auto ee = p.any("ee_goal_m", 3, {});
    X_goal << att[0], att[1], att[2], ee[0], ee[1], ee[2];
    if (space == Space::Task) {
      if (kind == "setpoint") return Reference::setpoint(X_goal);
      return Reference::quintic(X0, X_goal, t0, duration);
    }
    NominalModel kin(scenario.robot, model_options(p, scenario), Space::Task);
    return joint_reference_of_task_path(kin, q0, X0, X_goal, t0, duration, dt_);
  }

  Reference reference_;
  std::vector<std::string> name_, unit_, signal_names_;
  size_t x_d_slot_ = 0, e1_slot_ = 0, e2_slot_ = 0, tau_star_slot_ = 0;
  long last_step_ = -2;
};

/// CSMC: (4.24) with the constant gain M_i (seed L5436-5440); Table 4.2 M = 0.25 (joints),
/// 0.2 (attitude). In task space (direct end-point control) M = 0.2 (attitude), 0.25 m/s^2 (EE).
class Csmc : public DecoupledController {
 public:
  Csmc(const Scenario& s, const ControllerSpec& c, Space space) : DecoupledController(s, c, space, {"M"}) {
    Params p(s, c);
    M_ = to_vector(p.positive("M", d_, table(space, n_, {0.25, 0.25, 0.25}, {0.2, 0.2, 0.2})));
    sigma_slot_ = add_signal("sigma", "/s");
    gain_slot_ = add_signal("gain", "/s^2");
  }

 private:
  void law(bool) override {
    for (int i = 0; i < d_; ++i) {
      v_[i] = smc::smoothed_sliding_mode(lambda_[i], M_[i], epsilon_[i], e1_[i], e2_[i]);
      signal_[sigma_slot_ + i] = smc::sliding_variable(lambda_[i], e1_[i], e2_[i]);
      signal_[gain_slot_ + i] = M_[i];
    }
  }
  Eigen::VectorXd M_;
  size_t sigma_slot_ = 0, gain_slot_ = 0;
};

/// ASMC: (4.24) with k_ri = f**_i + h*_i + alpha_ri from the bounds (4.18)-(4.20).
/// form "literal": spectral norms, f** as printed, tau_max = 0.1 N m (spec §8's first run).
/// form "calibrated" (spec §8 recommendation): row-wise leading norm, tau_max and f_scale set so
/// that the gains are of the size Table 4.3 implies. Every choice can be overridden.
class Asmc : public DecoupledController {
 public:
  Asmc(const Scenario& s, const ControllerSpec& c)
      : DecoupledController(s, c, Space::Joint,
                            {"alpha", "pi_bar", "a1", "a2", "b1", "b2", "c1", "c2", "form", "norm", "tau_max_Nm", "f_scale",
                             "sampled_boundary_layer"}),
        ws_(d_) {
    Params p(s, c);
    alpha_ = to_vector(p.positive("alpha", d_, std::vector<double>(d_, 0.001)));  // Table 4.2
    const std::string form = p.choice("form", {"literal", "calibrated"}, "literal");
    const bool calibrated = form == "calibrated";
    bounds_.pi_bar = p.non_negative("pi_bar", 0.1);
    const double a1 = p.scalar("a1", 0.9, 0.0), a2 = p.scalar("a2", 1.1, 0.0);
    const double b1 = p.scalar("b1", 0.9, 0.0), c1 = p.scalar("c1", 0.9, 0.0);
    bounds_.b2 = p.scalar("b2", 1.1, 0.0);
    bounds_.c2 = p.scalar("c2", 1.1, 0.0);
    // The lower bounds of (4.18) do not enter k; they are checked for consistency only.
    if (a1 > a2) p.reader().fail("a1", "a1 <= a2", Params::number(a1));
    if (b1 > bounds_.b2) p.reader().fail("b1", "b1 <= b2", Params::number(b1));
    if (c1 > bounds_.c2) p.reader().fail("c1", "c1 <= c2", Params::number(c1));
    bounds_.norm = p.choice("norm", {"spectral", "row"}, calibrated ? "row" : "spectral") == "row"
                       ? smc::AsmcBounds::Norm::Row
                       : smc::AsmcBounds::Norm::Spectral;
    bounds_.tau_max = p.non_negative("tau_max_Nm", calibrated ? kCalibratedTauMax : 0.1);
    bounds_.f_scale = p.non_negative("f_scale", calibrated ? kCalibratedFScale : 1.0);
    sampled_layer_ = p.choice("sampled_boundary_layer", {"true", "false"}, calibrated ? "true" : "false") == "true";
    gains_.resize(d_);
    sigma_slot_ = add_signal("sigma", "/s");
    gain_slot_ = add_signal("gain", "/s^2");
    f_slot_ = add_signal("f_star2", "/s^2");
    h_slot_ = add_signal("h_star", "/s^2");
    normA_slot_ = add_scalar_signal("norm_A_hat {1}");
    normAi_slot_ = add_scalar_signal("norm_A_hat_inv {1}");
    normB_slot_ = add_scalar_signal("norm_B_hat {1}");
  }

  // The calibrated option's defaults (spec §8); docs/results-chapter4.md says how they were set.
  static constexpr double kCalibratedTauMax = 0.35;
  static constexpr double kCalibratedFScale = 0.3;

 private:
  void law(bool) override {
    smc::asmc_gains(bounds_, nominal_.A(), nominal_.A_inv(), nominal_.B(), nominal_.x_dot(), alpha_, ws_, gains_);
    for (int i = 0; i < d_; ++i) {
      // A law sampled every dt cannot hold sigma inside a layer thinner than its quasi-sliding
      // band k dt (the adaptive k reaches several rad/s^2; CSMC's M dt / eps is 1.15-1.43).
      const double eps = sampled_layer_ ? smc::sampled_boundary_layer(epsilon_[i], gains_.k[i], dt_) : epsilon_[i];
      v_[i] = smc::smoothed_sliding_mode(lambda_[i], gains_.k[i], eps, e1_[i], e2_[i]);  // (4.24)
      signal_[sigma_slot_ + i] = smc::sliding_variable(lambda_[i], e1_[i], e2_[i]);
      signal_[gain_slot_ + i] = gains_.k[i];
      signal_[f_slot_ + i] = gains_.f_star2[i];
      signal_[h_slot_ + i] = gains_.h_star[i];
    }
    signal_[normA_slot_] = gains_.norm_A;
    signal_[normAi_slot_] = gains_.norm_A_inv;
    signal_[normB_slot_] = gains_.norm_B;
  }
  smc::AsmcBounds bounds_;
  bool sampled_layer_ = false;
  smc::AsmcWorkspace ws_;
  smc::AsmcGains gains_;
  Eigen::VectorXd alpha_;
  size_t sigma_slot_ = 0, gain_slot_ = 0, f_slot_ = 0, h_slot_ = 0, normA_slot_ = 0, normAi_slot_ = 0, normB_slot_ = 0;
};

/// AVSC (§4.4.2): per channel Phase I bang-bang onto the parabola (4.53), Phase II gain
/// adaptation (4.57)-(4.58), Phase III boundary-layer SMC (4.67). Table 4.2 M_max = 0.2 (joints),
/// 0.15 (attitude); UNSURE-8 defaults h_max = 0.35 M_max (kappa = 0.65 M_max), mu_1 = 0.05 deg,
/// mu_2 = 0.05 deg/s, T = 0.01 s.
class Avsc : public DecoupledController {
 public:
  Avsc(const Scenario& s, const ControllerSpec& c)
      : DecoupledController(s, c, Space::Joint, {"M_max", "h_max", "mu1_rad", "mu2_rad_s", "T_s", "delta_rad"}) {
    Params p(s, c);
    const auto M_max = p.positive("M_max", d_, table(Space::Joint, n_, {0.2, 0.2, 0.2}, {0.15, 0.15, 0.15}));
    std::vector<double> h_default(d_);
    for (int i = 0; i < d_; ++i) h_default[i] = 0.35 * M_max[i];
    const auto h_max = p.any("h_max", d_, h_default);
    const double mu1 = p.scalar("mu1_rad", 0.05 * kRadPerDeg, 0.0);
    const double mu2 = p.scalar("mu2_rad_s", 0.05 * kRadPerDeg, 0.0);
    const double T = p.scalar("T_s", s.dt_s, 0.0);
    const double steps = T / s.dt_s;
    if (std::abs(steps - std::round(steps)) > 1e-9 || std::round(steps) < 1)
      p.reader().fail("T_s", "a whole multiple of dt_s (" + Params::number(s.dt_s) + " s)", Params::number(T));
    const double delta = p.scalar("delta_rad", 1e-9, 0.0);
    for (int i = 0; i < d_; ++i) {
      if (!(h_max[i] >= 0 && h_max[i] < M_max[i]))
        p.reader().fail("h_max", "0 <= h_max < M_max in every channel (kappa = M_max - h_max > 0, (4.54))",
                        Params::number(h_max[i]));
      smc::AvscParams a;
      a.M_max = M_max[i];
      a.h_max = h_max[i];
      a.lambda = lambda_[i];
      a.epsilon = epsilon_[i];
      a.mu1 = mu1;
      a.mu2 = mu2;
      a.update_every = static_cast<int>(std::round(steps));
      a.delta = delta;
      channel_.emplace_back(a);
    }
    previous_goal_.setZero(d_);
    sigma_slot_ = add_signal("sigma", "/s");
    sigma_bar_slot_ = add_signal("sigma_bar", "/s");
    gain_slot_ = add_signal("gain", "/s^2");
    phase_slot_ = add_signal("phase", "", true);
    kc_slot_ = add_signal("kappa_c", "/s^2");
    km_slot_ = add_signal("kappa_m", "/s^2");
  }

 private:
  void law(bool restarted) override {
    for (int i = 0; i < d_; ++i) {
      // A new set-point (a jump of the reference beyond the settling band) restarts the channel
      // at Phase I (seed L5250-5262); a smooth trajectory does not (seed L5265-5272).
      if (restarted || std::abs(x_d_[i] - previous_goal_[i]) > channel_[i].params().mu1) channel_[i].reset();
      previous_goal_[i] = x_d_[i];
      v_[i] = channel_[i].step(e1_[i], e2_[i]);
      signal_[sigma_slot_ + i] = channel_[i].sigma();
      signal_[sigma_bar_slot_ + i] = channel_[i].sigma_bar();
      signal_[gain_slot_ + i] = channel_[i].gain();
      signal_[phase_slot_ + i] = static_cast<double>(static_cast<int>(channel_[i].phase()));
      signal_[kc_slot_ + i] = channel_[i].kappa_c();
      signal_[km_slot_ + i] = channel_[i].kappa_m();
    }
  }
  std::vector<smc::AvscChannel> channel_;
  Eigen::VectorXd previous_goal_;
  size_t sigma_slot_ = 0, sigma_bar_slot_ = 0, gain_slot_ = 0, phase_slot_ = 0, kc_slot_ = 0, km_slot_ = 0;
};

}  // namespace

namespace {
/// Model errors (a robot the model cannot represent, task space without 3 joints) as scenario
/// errors naming the controller.
template <class Make>
std::unique_ptr<Controller> build(const Scenario& s, const ControllerSpec& c, Make make) {
  try {
    return make();
  } catch (const std::invalid_argument& e) {
    size_t index = 0;
    for (size_t i = 0; i < s.controllers.size(); ++i)
      if (s.controllers[i].id == c.id) index = i;
    throw ScenarioError(s.file + ": controllers[" + std::to_string(index) + "]: expected a robot the " + c.type +
                        " model can represent, got " + e.what());
  }
}
}  // namespace

std::unique_ptr<Controller> make_csmc(const Scenario& s, const ControllerSpec& c) {
  return build(s, c, [&] { return std::make_unique<Csmc>(s, c, Space::Joint); });
}
std::unique_ptr<Controller> make_asmc(const Scenario& s, const ControllerSpec& c) {
  return build(s, c, [&] { return std::make_unique<Asmc>(s, c); });
}
std::unique_ptr<Controller> make_avsc(const Scenario& s, const ControllerSpec& c) {
  return build(s, c, [&] { return std::make_unique<Avsc>(s, c); });
}
std::unique_ptr<Controller> make_task_space_csmc(const Scenario& s, const ControllerSpec& c) {
  return build(s, c, [&] { return std::make_unique<Csmc>(s, c, Space::Task); });
}

}  // namespace ffsr

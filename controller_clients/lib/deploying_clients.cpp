// The Chapter 3 laws as factory controllers (docs/interface.md "Chapter 3 controllers"):
// ch3_smc, ch3_cimsmc, ch3_tvimsmc, ch3_sqc2s on the `wheels` channel and magnetic_unloading
// on `magnetorquers`. Each reads the spacecraft block of the PlantSnapshot and wraps one core
// class of ffsr/deploying_control.hpp (or MagneticUnloading's law (3.16)) unchanged.
#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "ffsr/controller.hpp"
#include "ffsr/deploying_control.hpp"

namespace ffsr {
namespace {

using deploying::Matrix34;
using deploying::Vector4;

/// The scenario's wheels as the Chapter 3 laws need them: exactly four, one spin inertia, and
/// their actual axes as A_w (not the alpha/beta pyramid).
struct FourWheels {
  Matrix34 A_w;
  double spin_inertia_kgm2 = 0;
};

[[noreturn]] void fail_scenario(const Scenario& s, const std::string& key, const std::string& expected,
                                const std::string& got) {
  throw ScenarioError(s.file + ": " + key + ": expected " + expected + ", got " + got);
}

FourWheels four_wheels(const Scenario& s) {
  const auto& wheels = s.robot.wheels;
  if (wheels.size() != 4)
    fail_scenario(s, "robot.wheels", "4 wheels (the Chapter 3 laws allocate over a 4-wheel pyramid)",
                  std::to_string(wheels.size()));
  FourWheels w;
  w.spin_inertia_kgm2 = wheels[0].spin_inertia_kgm2;
  if (!(w.spin_inertia_kgm2 > 0))
    fail_scenario(s, "robot.wheels", "a spin_inertia_kgm2 > 0", std::to_string(w.spin_inertia_kgm2));
  for (int i = 0; i < 4; ++i) {
    if (wheels[i].spin_inertia_kgm2 != w.spin_inertia_kgm2)
      fail_scenario(s, "robot.wheels", "one spin_inertia_kgm2 for all 4 wheels (the laws take one J_w)",
                    std::to_string(wheels[i].spin_inertia_kgm2) + " at wheel " + std::to_string(i + 1));
    w.A_w.col(i) = Eigen::Vector3d(wheels[i].axis.data());
  }
  if (Eigen::FullPivLU<Matrix34>(w.A_w).rank() < 3)
    fail_scenario(s, "robot.wheels", "wheel axes spanning 3-D", "a rank-deficient set");
  return w;
}

/// The plant's spacecraft block as the thesis's measurement (Fig. 3.9).
void read_measurement(const ControllerInput& in, deploying::AttitudeMeasurement& m) {
  const PlantSnapshot& s = *in.plant;
  if (s.wheel_speeds_rad_s.size() != 4)
    throw std::runtime_error("Chapter 3 controller: the state has " + std::to_string(s.wheel_speeds_rad_s.size()) +
                             " wheel speeds, expected 4");
  m.time_s = in.time_s;
  const auto& q = s.orbit_quaternion;  // w, x, y, z; the thesis's [eps; eta] = [x, y, z, w]
  m.q = Vector4(q[1], q[2], q[3], q[0]);
  m.omega_ob = Eigen::Vector3d(s.orbit_angular_velocity_rad_s.data());
  m.wheel_speed = Eigen::Map<const Vector4>(s.wheel_speeds_rad_s.data());
  m.deploy_angle_rad = s.hinge_angles_rad.empty() ? 0.0 : s.hinge_angles_rad[0];
}

/// Writes `values` into the output's channel, reusing its storage once it has the size.
void write_channel(ControllerOutput& out, const char* channel, const double* values, size_t n) {
  for (auto& [name, v] : out.channels)
    if (name == channel) {
      v.assign(values, values + n);
      return;
    }
  out.channels.emplace_back(channel, std::vector<double>(values, values + n));
}

/// Fixed diagnostics per controller: the names once, the values every step (no allocation
/// once the output holds the list).
void write_diagnostics(ControllerOutput& out, const std::vector<std::string>& names, const double* values) {
  bool same = out.diagnostics.size() == names.size();
  for (size_t k = 0; same && k < names.size(); ++k) same = out.diagnostics[k].first == names[k];
  if (!same) {
    out.diagnostics.clear();
    for (const auto& name : names) out.diagnostics.emplace_back(name, 0.0);
  }
  for (size_t k = 0; k < names.size(); ++k) out.diagnostics[k].second = values[k];
}

std::vector<std::string> axis_names(const std::string& base, const std::string& unit) {
  return {base + "_x {" + unit + "}", base + "_y {" + unit + "}", base + "_z {" + unit + "}"};
}

double non_negative(const ParamReader& p, const std::string& key, double fallback) {
  const double v = p.scalar(key, fallback);
  if (!(v >= 0)) p.fail(key, "a number >= 0", std::to_string(v));
  return v;
}

Eigen::Vector3d non_negative3(const ParamReader& p, const std::string& key, double fallback) {
  const std::vector<double> v = p.vector(key, 3, std::vector<double>(3, fallback));
  for (double x : v)
    if (!(x >= 0)) p.fail(key, "numbers >= 0", std::to_string(x));
  return Eigen::Vector3d(v.data());
}

/// A string parameter with a fixed set of values.
std::string choice(const ParamReader& p, const std::string& key, const std::vector<std::string>& values) {
  const std::string v = p.text(key, values.front());
  for (const auto& allowed : values)
    if (v == allowed) return v;
  std::string list;
  for (const auto& allowed : values) list += (list.empty() ? "\"" : ", \"") + allowed + "\"";
  p.fail(key, "one of " + list, "\"" + v + "\"");
}

const std::vector<std::string> kCommonKeys = {"lambda", "disturbance_bound_Nm", "disturbance_rate_bound_Nm_s",
                                              "inertia_bound_kgm2"};

/// What ch3_smc, ch3_cimsmc, ch3_tvimsmc and ch3_sqc2s share: the 4 wheels, the orbit rate, the
/// surface and the bounds. The controller's satellite model stays DeployingSatelliteParams{}.
deploying::AttitudeControlParams attitude_params(const Scenario& s, const ParamReader& p,
                                                 const std::vector<std::string>& law_keys) {
  std::vector<std::string> known = kCommonKeys;
  known.insert(known.end(), law_keys.begin(), law_keys.end());
  p.only(known);
  const FourWheels w = four_wheels(s);
  deploying::AttitudeControlParams a;
  a.distribution_matrix = w.A_w;
  a.wheels.spin_inertia_kgm2 = w.spin_inertia_kgm2;
  if (s.environment.orbit) {
    const OrbitSpec& o = *s.environment.orbit;
    a.orbit.altitude_m = o.altitude_m;
    a.orbit.earth_radius_m = o.earth_radius_m;
    a.orbit.inclination_rad = o.inclination_rad;
    a.orbit.orbit_rate_rad_s = o.rate_rad_s;
    a.orbit.time_since_ascending_node_at_start_s = o.time_since_ascending_node_s;
  }
  a.lambda = p.scalar("lambda", a.lambda);
  if (!(a.lambda > 0)) p.fail("lambda", "a number > 0", std::to_string(a.lambda));
  a.disturbance_bound_Nm = non_negative(p, "disturbance_bound_Nm", a.disturbance_bound_Nm);
  a.disturbance_rate_bound_Nm_s = non_negative(p, "disturbance_rate_bound_Nm_s", a.disturbance_rate_bound_Nm_s);
  const Eigen::Matrix3d& J = a.inertia_bound;
  const std::vector<double> j =
      p.vector("inertia_bound_kgm2", 6, {J(0, 0), J(1, 1), J(2, 2), J(0, 1), J(0, 2), J(1, 2)});
  a.inertia_bound << j[0], j[3], j[4],  //
      j[3], j[1], j[5],                 //
      j[4], j[5], j[2];
  return a;
}

/// One Chapter 3 attitude law on the `wheels` channel: measurement in, tau_wc out (unclipped:
/// the DC motors limit the torque in the plant).
class DeployingAttitudeClient : public Controller {
 public:
  DeployingAttitudeClient(std::unique_ptr<deploying::AttitudeController> law, const std::string& gain_unit,
                          const std::string& bound_unit)
      : law_(std::move(law)) {
    for (const auto& group : {axis_names("s", "rad/s"), axis_names("s_dot", "rad/s^2"), axis_names("gain", gain_unit)})
      names_.insert(names_.end(), group.begin(), group.end());
    names_.push_back("bound {" + bound_unit + "}");
    for (const auto& name : axis_names("U", "N m")) names_.push_back(name);
  }
  std::vector<std::string> channels() const override { return {"wheels"}; }
  void compute(const ControllerInput& in, ControllerOutput& out) override {
    read_measurement(in, m_);
    law_->compute(m_, cmd_);
    write_channel(out, "wheels", cmd_.wheel_torque.data(), 4);
    double v[13];
    for (int i = 0; i < 3; ++i) {
      v[i] = cmd_.s[i];
      v[3 + i] = cmd_.s_dot[i];
      v[6 + i] = cmd_.gain[i];
      v[10 + i] = cmd_.body_torque_demand[i];
    }
    v[9] = cmd_.bound;
    write_diagnostics(out, names_, v);
  }

 private:
  std::unique_ptr<deploying::AttitudeController> law_;
  std::vector<std::string> names_;
  deploying::AttitudeMeasurement m_;
  deploying::AttitudeCommand cmd_;
};

std::unique_ptr<Controller> make_twisting(const Scenario& s, const ControllerSpec& spec,
                                          deploying::TwistingInertia inertia) {
  using deploying::TwistingInertia;
  ParamReader p(s, spec);
  std::vector<std::string> keys = {"delta_f_Nm_s", "anti_windup", "integrator_limit_Nm"};
  if (inertia == TwistingInertia::TimeVarying) keys.push_back("surplus_fraction");
  const deploying::AttitudeControlParams a = attitude_params(s, p, keys);
  deploying::TwistingParams t;
  t.inertia = inertia;
  t.delta_f = non_negative3(p, "delta_f_Nm_s", 0.01);
  t.anti_windup = choice(p, "anti_windup", {"clamp", "none"}) == "clamp" ? deploying::TwistingAntiWindup::Clamp
                                                                          : deploying::TwistingAntiWindup::None;
  t.integrator_limit_Nm = non_negative(p, "integrator_limit_Nm", 0);
  if (inertia == TwistingInertia::TimeVarying) t.surplus_fraction = non_negative(p, "surplus_fraction", 0.1);
  // The clamp's default limit: the stall torque of wheel 1's motor (J_m stays the default).
  if (const auto& m = s.robot.wheels[0].motor) {
    t.motor.resistance_ohm = m->resistance_ohm;
    t.motor.inductance_H = m->inductance_H;
    t.motor.torque_constant_Nm_A = m->torque_constant_Nm_A;
    t.motor.velocity_constant_V_s = m->velocity_constant_V_s;
    t.motor.damping_Nms = m->damping_Nms;
    t.motor.voltage_limit_V = m->voltage_limit_V;
    t.motor.current_loop_bandwidth_hz = m->current_loop_bandwidth_hz;
    t.motor.acr_anti_windup = m->acr_anti_windup;
  }
  return std::make_unique<DeployingAttitudeClient>(std::make_unique<deploying::TwistingSmc>(a, t), "N m/s", "N m/s");
}

/// The cross-product unloading law (3.16) on the `magnetorquers` channel, with the scenario's
/// wheel axes for dH (MagneticUnloading itself takes the pyramid only): the same expression,
/// so with the pyramid's axes it gives MagneticUnloading::dipole bit for bit.
class MagneticUnloadingClient : public Controller {
 public:
  MagneticUnloadingClient(const Scenario& s, const ControllerSpec& spec) : law_(make_law(s, spec)) {
    names_ = axis_names("dH", "N m s");
  }
  std::vector<std::string> channels() const override { return {kMagnetorquerChannel}; }
  void compute(const ControllerInput& in, ControllerOutput& out) override {
    const PlantSnapshot& s = *in.plant;
    if (s.wheel_speeds_rad_s.size() != 4)
      throw std::runtime_error("magnetic_unloading: the state has " + std::to_string(s.wheel_speeds_rad_s.size()) +
                               " wheel speeds, expected 4");
    const Vector4 speed = Eigen::Map<const Vector4>(s.wheel_speeds_rad_s.data());
    const Eigen::Vector3d B(s.magnetic_field_T.data());
    const Eigen::Vector3d M = law_.dipole(speed, B);
    const Eigen::Vector3d dH = law_.excess_momentum(speed);
    write_channel(out, kMagnetorquerChannel, M.data(), 3);
    write_diagnostics(out, names_, dH.data());
  }

 private:
  static deploying::MagneticUnloading make_law(const Scenario& s, const ControllerSpec& spec) {
    ParamReader p(s, spec);
    p.only({"gain", "dipole_limit_A_m2", "nominal_momentum_Nms"});
    if (!s.robot.magnetorquers)
      fail_scenario(s, "robot.magnetorquers", "magnetorquers (magnetic_unloading drives the magnetorquers channel)",
                    "none");
    const FourWheels w = four_wheels(s);
    deploying::MagneticUnloadingParams u;
    u.gain = non_negative(p, "gain", 0.001);
    const double limit = non_negative(p, "dipole_limit_A_m2", 0);
    u.dipole_limit_A_m2 = limit > 0 ? limit : std::numeric_limits<double>::infinity();
    u.nominal_momentum_Nms = Eigen::Map<const Vector4>(p.vector("nominal_momentum_Nms", 4, {0, 0, 0, 0}).data());
    return deploying::MagneticUnloading(u, w.A_w, w.spin_inertia_kgm2);
  }

  deploying::MagneticUnloading law_;
  std::vector<std::string> names_;
};

}  // namespace

std::unique_ptr<Controller> make_ch3_smc(const Scenario& s, const ControllerSpec& spec) {
  ParamReader p(s, spec);
  const deploying::AttitudeControlParams a = attitude_params(s, p, {"delta_c_Nm"});
  const double delta_c = non_negative(p, "delta_c_Nm", 0.01);
  return std::make_unique<DeployingAttitudeClient>(std::make_unique<deploying::ConventionalSmc>(a, delta_c), "N m",
                                                   "N m");
}

std::unique_ptr<Controller> make_ch3_cimsmc(const Scenario& s, const ControllerSpec& spec) {
  return make_twisting(s, spec, deploying::TwistingInertia::Constant);
}

std::unique_ptr<Controller> make_ch3_tvimsmc(const Scenario& s, const ControllerSpec& spec) {
  return make_twisting(s, spec, deploying::TwistingInertia::TimeVarying);
}

std::unique_ptr<Controller> make_ch3_sqc2s(const Scenario& s, const ControllerSpec& spec) {
  ParamReader p(s, spec);
  const deploying::AttitudeControlParams a = attitude_params(s, p, {"delta_bar_Nm", "nu", "gain"});
  deploying::Sqc2sParams q;
  q.delta_bar = non_negative3(p, "delta_bar_Nm", 0.005);
  q.nu = p.scalar("nu", 0.1);
  if (!(q.nu > 0)) p.fail("nu", "a number > 0", std::to_string(q.nu));
  q.gain = choice(p, "gain", {"margin", "printed"}) == "margin" ? deploying::Sqc2sGain::Margin
                                                                 : deploying::Sqc2sGain::Printed;
  return std::make_unique<DeployingAttitudeClient>(std::make_unique<deploying::Sqc2s>(a, q), "N m", "N m");
}

std::unique_ptr<Controller> make_magnetic_unloading(const Scenario& s, const ControllerSpec& spec) {
  return std::make_unique<MagneticUnloadingClient>(s, spec);
}

}  // namespace ffsr

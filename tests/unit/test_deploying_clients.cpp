// The Chapter 3 factory controllers (deploying_clients.cpp): ch3_smc, ch3_cimsmc, ch3_tvimsmc,
// ch3_sqc2s and magnetic_unloading. They are built from a Scenario, refuse what the laws cannot
// run, read the spacecraft block with the core's conventions (the same torques as the core
// classes fed directly), allocate with the scenario's actual wheel axes, and do not allocate per
// step.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "ffsr/controller.hpp"
#include "ffsr/deploying_control.hpp"

namespace ffsr {
namespace {

using deploying::Matrix34;
using deploying::Vector4;

const std::vector<std::string> kLaws = {"ch3_smc", "ch3_cimsmc", "ch3_tvimsmc", "ch3_sqc2s"};
const std::vector<std::string> kAll = {"ch3_smc", "ch3_cimsmc", "ch3_tvimsmc", "ch3_sqc2s", "magnetic_unloading"};

/// A Chapter 3 spacecraft: 4 wheels on the axes of `A_w` in the order `order` (scenario wheel i
/// spins about column order[i]), J_w = 0.1, magnetorquers, and one controller.
Scenario scenario(const std::string& type, std::map<std::string, std::vector<double>> params = {},
                  std::map<std::string, std::string> strings = {}, std::vector<int> order = {0, 1, 2, 3}) {
  Scenario s;
  s.file = "ch3.json";
  const Matrix34 A_w = deploying::wheel_distribution_matrix({});
  for (int i : order) {
    WheelSpec w;
    w.axis = {A_w(0, i), A_w(1, i), A_w(2, i)};
    w.spin_inertia_kgm2 = 0.1;
    w.motor = DcMotorSpec{};
    s.robot.wheels.push_back(w);
  }
  s.robot.magnetorquers = MagnetorquerSpec{};
  s.controllers.push_back(ControllerSpec{"ctl", type, std::move(params), std::move(strings)});
  return s;
}

std::string error_of(const Scenario& s) {
  try {
    make_controller(s, s.controllers[0]);
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "";
}

/// A varied, deterministic measurement at sample k (10 Hz).
deploying::AttitudeMeasurement measurement(int k) {
  deploying::AttitudeMeasurement m;
  m.time_s = 0.1 * k;
  m.q = deploying::quaternion_from_euler_321(Eigen::Vector3d(5, 3, -5) * deploying::kDeg * std::cos(0.1 * k));
  m.omega_ob = Eigen::Vector3d(0.01 * std::sin(k), -0.02 * std::cos(0.7 * k), 0.005 * k);
  m.wheel_speed = Vector4(10 + k, -5, 3 * k, -2 - 0.5 * k);
  m.deploy_angle_rad = 0.3 * k;
  return m;
}

/// The spacecraft block the plant publishes for `m` (wheel i of the scenario = entry order[i]).
PlantSnapshot snapshot(const deploying::AttitudeMeasurement& m, std::vector<int> order = {0, 1, 2, 3}) {
  PlantSnapshot s;
  s.has_spacecraft = true;
  s.orbit_quaternion = {m.q[3], m.q[0], m.q[1], m.q[2]};
  s.orbit_angular_velocity_rad_s = {m.omega_ob[0], m.omega_ob[1], m.omega_ob[2]};
  for (int i : order) s.wheel_speeds_rad_s.push_back(m.wheel_speed[i]);
  s.hinge_angles_rad = {m.deploy_angle_rad};
  return s;
}

const std::vector<double>& channel(const ControllerOutput& out, const std::string& name) {
  for (const auto& [n, v] : out.channels)
    if (n == name) return v;
  throw std::runtime_error("no channel " + name);
}

double diagnostic(const ControllerOutput& out, const std::string& name) {
  for (const auto& [n, v] : out.diagnostics)
    if (n == name) return v;
  throw std::runtime_error("no diagnostic " + name);
}

TEST(DeployingClients, EachTypeBuildsAndRefusesUnknownParameters) {
  for (const auto& type : kAll) {
    SCOPED_TRACE(type);
    const Scenario s = scenario(type);
    const auto c = make_controller(s, s.controllers[0]);
    EXPECT_EQ(c->channels(), std::vector<std::string>{type == "magnetic_unloading" ? "magnetorquers" : "wheels"});
    const std::string e = error_of(scenario(type, {{"kp", {1}}}));
    EXPECT_NE(e.find("ch3.json: controllers[0].params.kp: expected one of"), std::string::npos) << e;
  }
  // surplus_fraction is TVIMSMC's only.
  EXPECT_EQ(error_of(scenario("ch3_tvimsmc", {{"surplus_fraction", {0.2}}})), "");
  EXPECT_NE(error_of(scenario("ch3_cimsmc", {{"surplus_fraction", {0.2}}})).find("params.surplus_fraction"),
            std::string::npos);
  // The string choices.
  EXPECT_EQ(error_of(scenario("ch3_cimsmc", {}, {{"anti_windup", "none"}})), "");
  EXPECT_NE(error_of(scenario("ch3_cimsmc", {}, {{"anti_windup", "soft"}})).find("params.anti_windup"),
            std::string::npos);
  EXPECT_EQ(error_of(scenario("ch3_sqc2s", {}, {{"gain", "printed"}})), "");
  EXPECT_NE(error_of(scenario("ch3_sqc2s", {}, {{"gain", "big"}})).find("params.gain"), std::string::npos);
  // Sizes and ranges.
  EXPECT_NE(error_of(scenario("ch3_smc", {{"inertia_bound_kgm2", {1, 2, 3}}})).find("params.inertia_bound_kgm2"),
            std::string::npos);
  EXPECT_NE(error_of(scenario("ch3_sqc2s", {{"nu", {0}}})).find("params.nu"), std::string::npos);
  EXPECT_NE(error_of(scenario("ch3_smc", {{"lambda", {-1}}})).find("params.lambda"), std::string::npos);
}

TEST(DeployingClients, ThreeWheelsUnequalWheelsAndNoMagnetorquersAreRefused) {
  for (const auto& type : kAll) {
    SCOPED_TRACE(type);
    Scenario s = scenario(type);
    s.robot.wheels.pop_back();
    EXPECT_EQ(error_of(s),
              "ch3.json: robot.wheels: expected 4 wheels (the Chapter 3 laws allocate over a 4-wheel pyramid), got 3");
    s = scenario(type);
    s.robot.wheels[2].spin_inertia_kgm2 = 0.2;
    EXPECT_NE(error_of(s).find("ch3.json: robot.wheels: expected one spin_inertia_kgm2"), std::string::npos);
    s = scenario(type);
    s.robot.wheels[3].axis = s.robot.wheels[0].axis;
    s.robot.wheels[2].axis = s.robot.wheels[1].axis;
    EXPECT_NE(error_of(s).find("robot.wheels: expected wheel axes spanning 3-D"), std::string::npos);
  }
  Scenario s = scenario("magnetic_unloading");
  s.robot.magnetorquers.reset();
  EXPECT_NE(error_of(s).find("ch3.json: robot.magnetorquers: expected magnetorquers"), std::string::npos);
  s.controllers[0].type = "ch3_smc";  // the attitude laws do not need them
  EXPECT_EQ(error_of(s), "");
}

/// One law and the core class it must match, with the same (non-default) parameters.
struct LawCase {
  std::string type;
  std::map<std::string, std::vector<double>> params;
  std::map<std::string, std::string> strings;
  std::function<std::unique_ptr<deploying::AttitudeController>(const deploying::AttitudeControlParams&)> core;
};

std::vector<LawCase> law_cases() {
  using namespace deploying;
  DcMotorParams motor;
  motor.voltage_limit_V = 10;  // wheel 1's motor below: the clamp's default limit follows it
  return {
      {"ch3_smc", {{"delta_c_Nm", {0.02}}, {"lambda", {0.2}}}, {},
       [](const AttitudeControlParams& a) { return std::make_unique<ConventionalSmc>(a, 0.02); }},
      {"ch3_cimsmc", {{"delta_f_Nm_s", {1.0, 0.5, 0.02}}, {"lambda", {0.2}}}, {},
       [motor](const AttitudeControlParams& a) {
         TwistingParams t;
         t.delta_f = Eigen::Vector3d(1.0, 0.5, 0.02);
         t.motor = motor;
         return std::make_unique<TwistingSmc>(a, t);
       }},
      {"ch3_tvimsmc", {{"surplus_fraction", {0.3}}, {"lambda", {0.2}}, {"integrator_limit_Nm", {0.05}}},
       {{"anti_windup", "clamp"}},
       [](const AttitudeControlParams& a) {
         TwistingParams t;
         t.inertia = TwistingInertia::TimeVarying;
         t.surplus_fraction = 0.3;
         t.integrator_limit_Nm = 0.05;
         return std::make_unique<TwistingSmc>(a, t);
       }},
      {"ch3_sqc2s", {{"delta_bar_Nm", {0.01}}, {"nu", {0.2}}, {"lambda", {0.2}}}, {{"gain", "printed"}},
       [](const AttitudeControlParams& a) {
         Sqc2sParams q;
         q.delta_bar.setConstant(0.01);
         q.nu = 0.2;
         q.gain = Sqc2sGain::Printed;
         return std::make_unique<Sqc2s>(a, q);
       }},
  };
}

TEST(DeployingClients, SnapshotGivesTheCoreClassesTorquesExactly) {
  for (const LawCase& c : law_cases()) {
    SCOPED_TRACE(c.type);
    Scenario s = scenario(c.type, c.params, c.strings);
    s.robot.wheels[0].motor->voltage_limit_V = 10;
    s.environment.orbit = OrbitSpec{};
    s.environment.orbit->rate_rad_s = 0.0015;
    const auto client = make_controller(s, s.controllers[0]);
    deploying::AttitudeControlParams a;
    a.lambda = 0.2;
    a.orbit.orbit_rate_rad_s = 0.0015;
    const auto core = c.core(a);
    ControllerOutput out;
    int clamped = 0;
    for (int k = 0; k < 8; ++k) {
      const deploying::AttitudeMeasurement m = measurement(k);
      const PlantSnapshot snap = snapshot(m);
      client->compute(ControllerInput{k, m.time_s, "deploy", &snap}, out);
      deploying::AttitudeCommand cmd;
      core->compute(m, cmd);
      const std::vector<double>& tau = channel(out, "wheels");
      ASSERT_EQ(tau.size(), 4u);
      for (int i = 0; i < 4; ++i) EXPECT_EQ(tau[i], cmd.wheel_torque[i]) << "step " << k << " wheel " << i;
      EXPECT_EQ(diagnostic(out, "U_x {N m}"), cmd.body_torque_demand[0]);
      EXPECT_EQ(diagnostic(out, "s_dot_z {rad/s^2}"), cmd.s_dot[2]);
      EXPECT_EQ(out.diagnostics.size(), 13u);
      if (c.type == "ch3_cimsmc") {
        const double limit = static_cast<const deploying::TwistingSmc&>(*core).integrator_limit();
        for (const char* name : {"U_x {N m}", "U_y {N m}", "U_z {N m}"})
          if (std::abs(diagnostic(out, name)) == limit) ++clamped;
      }
    }
    EXPECT_NE(channel(out, "wheels")[0], 0.0);
    if (c.type == "ch3_cimsmc") {  // the integrator ran into the clamp of the 10 V motor
      EXPECT_GT(clamped, 0);
      EXPECT_LT(static_cast<const deploying::TwistingSmc&>(*core).integrator_limit(), 0.22 * 10 / 12 + 1e-3);
    }
  }
}

TEST(DeployingClients, PermutedWheelAxesPermuteTheTorques) {
  const std::vector<int> order = {2, 0, 3, 1};
  for (const LawCase& c : law_cases()) {
    SCOPED_TRACE(c.type);
    const Scenario straight = scenario(c.type, c.params, c.strings);
    const Scenario permuted = scenario(c.type, c.params, c.strings, order);
    const auto a = make_controller(straight, straight.controllers[0]);
    const auto b = make_controller(permuted, permuted.controllers[0]);
    ControllerOutput out_a, out_b;
    for (int k = 0; k < 6; ++k) {
      const deploying::AttitudeMeasurement m = measurement(k);
      const PlantSnapshot snap_a = snapshot(m), snap_b = snapshot(m, order);
      a->compute(ControllerInput{k, m.time_s, "deploy", &snap_a}, out_a);
      b->compute(ControllerInput{k, m.time_s, "deploy", &snap_b}, out_b);
      const auto &ta = channel(out_a, "wheels"), &tb = channel(out_b, "wheels");
      for (int i = 0; i < 4; ++i)
        EXPECT_NEAR(tb[i], ta[order[i]], 1e-12 * (1 + std::abs(ta[order[i]]))) << "step " << k << " wheel " << i;
    }
    // Not trivially so: the pyramid's allocation on the permuted speeds would differ.
    EXPECT_NE(channel(out_b, "wheels")[0], channel(out_a, "wheels")[0]);
  }
}

TEST(DeployingClients, UnloadingDipoleIsTheCoreLaw) {
  deploying::MagneticUnloadingParams p;
  p.gain = 0.002;
  p.dipole_limit_A_m2 = 5;
  p.nominal_momentum_Nms = Vector4(0.5, -0.2, 0.1, 0);
  const deploying::MagneticUnloading core(p, deploying::ReactionWheelParams{});
  const Scenario s = scenario("magnetic_unloading",
                              {{"gain", {0.002}}, {"dipole_limit_A_m2", {5}}, {"nominal_momentum_Nms", {0.5, -0.2, 0.1, 0}}});
  const auto client = make_controller(s, s.controllers[0]);
  const std::vector<int> order = {3, 1, 0, 2};
  // H_N is per wheel too: wheel i of the permuted scenario is wheel order[i] of the pyramid.
  const Scenario sp = scenario(
      "magnetic_unloading", {{"gain", {0.002}}, {"dipole_limit_A_m2", {5}}, {"nominal_momentum_Nms", {0, -0.2, 0.5, 0.1}}},
      {}, order);
  const auto permuted = make_controller(sp, sp.controllers[0]);
  ControllerOutput out, out_p;
  int scaled = 0;
  for (int k = 0; k < 10; ++k) {
    const deploying::AttitudeMeasurement m = measurement(k);
    PlantSnapshot snap = snapshot(m), snap_p = snapshot(m, order);
    const Eigen::Vector3d B = Eigen::Vector3d(2e-5 * std::cos(k), -1e-5, 3e-5 * std::sin(0.3 * k)) * (k == 4 ? 0 : 1);
    snap.magnetic_field_T = snap_p.magnetic_field_T = {B[0], B[1], B[2]};
    client->compute(ControllerInput{k, m.time_s, "deploy", &snap}, out);
    permuted->compute(ControllerInput{k, m.time_s, "deploy", &snap_p}, out_p);
    const Eigen::Vector3d M = core.dipole(m.wheel_speed, B);
    const Eigen::Vector3d dH = core.excess_momentum(m.wheel_speed);
    const auto& got = channel(out, "magnetorquers");
    ASSERT_EQ(got.size(), 3u);
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(got[i], M[i]) << "step " << k;
      EXPECT_NEAR(channel(out_p, "magnetorquers")[i], M[i], 1e-12 * (1 + M.norm()));
    }
    EXPECT_EQ(diagnostic(out, "dH_y {N m s}"), dH[1]);
    if (std::abs(M.cwiseAbs().maxCoeff() - 5) < 1e-12) ++scaled;
  }
  EXPECT_GT(scaled, 0);  // the limit was exercised
}

TEST(DeployingClients, StepsAreDeterministicAndDoNotAllocate) {
  for (const auto& type : kAll) {
    SCOPED_TRACE(type);
    const Scenario s = scenario(type);
    const auto a = make_controller(s, s.controllers[0]);
    const auto b = make_controller(s, s.controllers[0]);
    ControllerOutput out_a, out_b;
    long allocations = 0;
    for (int k = 0; k < 20; ++k) {
      PlantSnapshot snap = snapshot(measurement(k));
      snap.magnetic_field_T = {1e-5, 2e-5, -3e-5};
      const ControllerInput in{k, 0.1 * k, "deploy", &snap};
      g_allocations = 0;
      g_counting = true;
      a->compute(in, out_a);
      g_counting = false;
      if (k > 0) allocations += g_allocations;
      b->compute(in, out_b);
      ASSERT_EQ(out_a.channels, out_b.channels);
      ASSERT_EQ(out_a.diagnostics, out_b.diagnostics);
    }
    EXPECT_EQ(allocations, 0);
  }
}

}  // namespace
}  // namespace ffsr

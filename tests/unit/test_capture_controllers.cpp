// The Chapter 5 controllers without middleware: their floating-base and post-capture models
// against the Simbody plant, the desired profiles, the base law, and the laws in a loop with
// the plant in-process.
#include <gtest/gtest.h>

#include <cmath>

#include "ffsr/capture.hpp"
#include "ffsr/capture_model.hpp"
#include "ffsr/controller.hpp"
#include "ffsr/robot_model.hpp"
#include "plant_model.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;

ffsr::Scenario without_disturbance(const char* file) {
  ffsr::Scenario s = ffsr::load_scenario(file);
  s.plant.base_disturbance_torque_Nm = {0, 0, 0};
  return s;
}

Eigen::Vector3d v3(const std::array<double, 3>& a) { return Eigen::Vector3d(a[0], a[1], a[2]); }

/// A moving state away from the target (no contact), set on the plant.
void set_moving_state(ffsr::PlantModel& plant, std::size_t n, double phase) {
  ffsr::PlantModel::GeneralizedState g;
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.3 + phase, Eigen::Vector3d(0.2, -0.3, 1).normalized()));
  g.base_quaternion = {q.w(), q.x(), q.y(), q.z()};
  g.base_position_m = {3, -0.5, 0.2};
  g.base_angular_velocity_rad_s = {0.05, -0.03, 0.2};
  g.base_linear_velocity_m_s = {0.02, -0.01, 0.03};
  for (std::size_t i = 0; i < n; ++i) {
    g.joint_angles_rad.push_back(0.4 * std::sin(i + phase) + 1.0);
    g.joint_rates_rad_s.push_back(0.3 * std::cos(2 * i + phase));
  }
  g.wheel_angles_rad = {0.1, 0.2, 0.3};
  g.wheel_speeds_rad_s = {5, -3, 8};
  plant.set_state(g);
}

}  // namespace

TEST(CaptureModel, FloatingBaseDynamicsMatchTheSimbodyPlant) {
  for (const char* file : {"configs/ch5_ex1_capture.json", "configs/ch5_ex2_screw_k400.json"}) {
    ffsr::Scenario sc = without_disturbance(file);
    sc.target->grapple_at_end_effector = false;
    sc.target->position_m = {-30, 0, 0};  // far: no contact
    ffsr::PlantModel plant(sc);
    const std::size_t n = sc.robot.links.size();
    const ffsr::capture::FloatingBaseModel model = ffsr::capture::make_floating_base_model(sc.robot);
    ffsr::capture::FloatingBaseData data(model);
    for (double phase : {0.0, 0.7, 1.9}) {
      set_moving_state(plant, n, phase);
      const ffsr::PlantSnapshot s = plant.snapshot();
      ffsr::capture::evaluate(model, data, s);
      EXPECT_LT((data.tip - v3(s.end_effector_position_m)).norm(), 1e-12) << file;
      EXPECT_LT((data.tip_velocity - v3(s.end_effector_velocity_m_s)).norm(), 1e-12) << file;
      EXPECT_LT((data.ee_angular_velocity - v3(s.end_effector_angular_velocity_rad_s)).norm(), 1e-12) << file;
      std::vector<double> tj(n), tw(3);
      for (std::size_t i = 0; i < n; ++i) tj[i] = std::sin(3.0 * i + phase);
      for (std::size_t k = 0; k < 3; ++k) tw[k] = 0.5 * std::cos(k + phase);
      const auto a = plant.accelerations(tj, tw);
      Eigen::VectorXd Q = Eigen::VectorXd::Zero(model.nu());
      for (std::size_t i = 0; i < n; ++i) Q(6 + i) = tj[i];
      for (std::size_t k = 0; k < 3; ++k) Q(6 + n + k) = tw[k];
      const Eigen::VectorXd ud = ffsr::capture::forward_dynamics(data, Q);
      EXPECT_LT((ud.segment<3>(0) - v3(a.base_angular_acceleration_rad_s2)).norm(), 1e-9) << file;
      EXPECT_LT((ud.segment<3>(3) - v3(a.base_linear_acceleration_m_s2)).norm(), 1e-9) << file;
      for (std::size_t i = 0; i < n; ++i) EXPECT_NEAR(ud(6 + i), a.joint_accelerations_rad_s2[i], 1e-9) << file;
      for (std::size_t k = 0; k < 3; ++k) EXPECT_NEAR(ud(6 + n + k), a.wheel_accelerations_rad_s2[k], 1e-8) << file;
    }
  }
}

TEST(CaptureModel, ContactForceEntersThroughTheTipJacobian) {
  // In contact, the plant's accelerations are the model's with -F_e at the tip.
  ffsr::Scenario sc = without_disturbance("configs/ch5_ex1_capture.json");
  ffsr::PlantModel plant(sc);
  for (int k = 0; k < 300; ++k) {  // press in
    plant.set_torques({0, 0, -1}, {0, 0, 0});
    plant.advance_to(plant.time_s() + 0.001);
  }
  const ffsr::PlantSnapshot s = plant.snapshot();
  ASSERT_LT(s.contact_normal_force_N, -0.01);
  const ffsr::capture::FloatingBaseModel model = ffsr::capture::make_floating_base_model(sc.robot);
  ffsr::capture::FloatingBaseData data(model);
  ffsr::capture::evaluate(model, data, s);
  const auto a = plant.accelerations({0.2, -0.1, 0.3}, {0, 0, 0.5});
  Eigen::VectorXd Q = Eigen::VectorXd::Zero(model.nu());
  Q(6) = 0.2, Q(7) = -0.1, Q(8) = 0.3, Q(11) = 0.5;
  Q += ffsr::capture::tip_generalized_force(data, -v3(s.contact_force_N), -v3(s.contact_torque_Nm));
  const Eigen::VectorXd ud = ffsr::capture::forward_dynamics(data, Q);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(ud(6 + i), a.joint_accelerations_rad_s2[i], 1e-9);
  EXPECT_LT((ud.segment<3>(0) - v3(a.base_angular_acceleration_rad_s2)).norm(), 1e-9);
}

TEST(CaptureControllers, PulseIsSmoothAndHasTheStatedPeakAndArea) {
  const double T = 5, peak = 2;
  EXPECT_EQ(ffsr::Pulse::at(0, peak, T).value, 0);
  EXPECT_NEAR(ffsr::Pulse::at(2.5, peak, T).value, peak, 1e-12);
  EXPECT_EQ(ffsr::Pulse::at(5.5, peak, T).value, 0);
  EXPECT_NEAR(ffsr::Pulse::at(7, peak, T).integral, peak * T / 2, 1e-12);
  // 2880 deg/s peak -> 7200 deg = 20 turns = 30 mm at 1.5 mm pitch (spec 05 §9).
  EXPECT_NEAR(ffsr::Pulse::at(5, 2880 * kPi / 180, T).integral * 0.0015 / (2 * kPi), 0.030, 1e-12);
  const double h = 1e-6;
  for (double t : {0.3, 1.7, 4.2}) {
    const auto p = ffsr::Pulse::at(t, peak, T), a = ffsr::Pulse::at(t - h, peak, T), b = ffsr::Pulse::at(t + h, peak, T);
    EXPECT_NEAR(p.rate, (b.value - a.value) / (2 * h), 1e-6);
    EXPECT_NEAR(p.accel, (b.rate - a.rate) / (2 * h), 1e-5);
    EXPECT_NEAR(p.value, (b.integral - a.integral) / (2 * h), 1e-6);
  }
}

TEST(CaptureControllers, BaseLawTurnsTheBaseTowardItsGoalWithinTheWheelLimit) {
  const ffsr::Scenario sc = ffsr::load_scenario("configs/ch5_ex1_capture.json");
  ffsr::CaptureBaseAttitude law(sc, sc.controllers[1]);
  ffsr::PlantModel plant(sc);
  Eigen::Vector3d e;
  const Eigen::VectorXd tau = law.wheel_torques(plant.snapshot(), &e);
  EXPECT_NEAR(e(2), -10 * kPi / 180, 1e-9);  // gamma(0) = -10 deg
  // The base feels -tau_w: it must turn +z, so the z wheel is driven -z, at the 5 N m limit.
  EXPECT_DOUBLE_EQ(tau(2), -5.0);
  EXPECT_NEAR(tau(0), 0, 1e-9);
  EXPECT_NEAR(tau(1), 0, 1e-9);
}

/// The three laws of a Chapter 5 scenario in a loop with the plant, no middleware; returns the
/// worst force error (N) and y_T error (m) over the capture window.
struct LoopResult {
  double force_error = 0, motion_error = 0, min_force = 0, max_force = -1;
};
LoopResult capture_loop(ffsr::Scenario sc, double seconds) {
  ffsr::PlantModel plant(sc);
  auto hybrid = ffsr::make_controller(sc, sc.controllers[0]);
  auto base = ffsr::make_controller(sc, sc.controllers[1]);
  LoopResult r;
  const int steps = static_cast<int>(std::lround(seconds / sc.dt_s));
  for (int k = 0; k < steps; ++k) {
    const ffsr::PlantSnapshot s = plant.snapshot();
    ffsr::ControllerInput in{k, k * sc.dt_s, "capture", &s};
    ffsr::ControllerOutput oj, ow;
    hybrid->compute(in, oj);
    base->compute(in, ow);
    for (const auto& [name, value] : oj.diagnostics) {
      if (name == "force_error {N}") r.force_error = std::max(r.force_error, std::abs(value));
      if (name == "motion_error_1 {m}") r.motion_error = std::max(r.motion_error, std::abs(value));
      if (name == "force {N}") {
        r.min_force = std::min(r.min_force, value);
        r.max_force = std::max(r.max_force, value);
      }
    }
    plant.set_torques(oj.channels[0].second, ow.channels[0].second);
    plant.advance_to((k + 1) * sc.dt_s);
  }
  return r;
}

TEST(CaptureControllers, HybridLawTracksForceAndMotionExactlyWithAnExactModel) {
  ffsr::Scenario sc = ffsr::load_scenario("configs/ch5_ex1_capture.json");
  for (int c : {0, 1}) {
    sc.controllers[c].params["model_A_factor"] = {1.0};
    sc.controllers[c].params["model_B_factor"] = {1.0};
  }
  sc.controllers[0].string_params["velocity_decomposition"] = "exact";
  sc.plant.base_disturbance_torque_Nm = {0, 0, 0};
  const LoopResult r = capture_loop(sc, 2.5);
  // (5.43)-(5.46) with the exact (5.41) and an exact model: only the integrator's error and the
  // one-step wheel-torque prediction remain (spec 05 §12: "near perfect").
  EXPECT_LT(r.force_error, 0.002 * 2);
  EXPECT_LT(r.motion_error, 2e-5);
  EXPECT_LT(r.min_force, -1.9);  // the pulse peaks at -2 N at 2.5 s
  EXPECT_LE(r.max_force, 0);
}

TEST(CaptureControllers, HybridLawAsPrintedWithTheThesisMismatchStaysWithinThreePercent) {
  const ffsr::Scenario sc = ffsr::load_scenario("configs/ch5_ex1_capture.json");  // printed (5.41), 1.1 / 0.9
  const LoopResult r = capture_loop(sc, 2.5);
  EXPECT_LT(r.force_error, 0.03 * 2);  // Fig 5.8: within 3 % of the 2 N amplitude
  EXPECT_LT(r.motion_error, 1e-3);     // Fig 5.9: of the order of 1e-4 m
  EXPECT_LE(r.max_force, 0);           // pushing
}

TEST(CaptureControllers, PostCaptureModelIsThePlantAfterTheRigidConnection) {
  ffsr::Scenario sc = without_disturbance("configs/ch5_ex1_capture.json");
  ffsr::PlantModel plant(sc);
  for (int k = 0; k < 500; ++k) {  // tumble the target a little
    plant.set_torques({0.4, -0.4, -1}, {0, 0, 0.3});
    plant.advance_to(plant.time_s() + 0.001);
  }
  plant.attach_target();
  const ffsr::PlantSnapshot s = plant.snapshot();
  ffsr::RobotModel model = ffsr::make_post_capture_model(sc, s);
  ffsr::RobotWorkspace ws(model);
  Eigen::VectorXd q, q_dot;
  ffsr::control_state_from_plant(model, s, q, q_dot);
  const std::vector<double> tj = {0.7, -0.5, 0.3}, tw = {0, 0, -0.8};
  Eigen::VectorXd tau(6);
  tau << 0.7, -0.5, 0.3, 0, 0, -0.8;
  const Eigen::VectorXd qdd = ffsr::forward_dynamics(model, ws, q, q_dot, tau);
  const auto a = plant.accelerations(tj, tw);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(qdd(i), a.joint_accelerations_rad_s2[i], 1e-8);
  // Planar: the yaw acceleration is the base's z angular acceleration.
  EXPECT_NEAR(qdd(5), a.base_angular_acceleration_rad_s2[2], 1e-8);
}

TEST(CaptureControllers, PostCapturePlanStartsAtTheSwitchAndComesToRest) {
  const ffsr::Scenario sc = ffsr::load_scenario("configs/ch5_ex1_capture.json");
  ffsr::PostCaptureSmc smc(sc, sc.controllers[2]);
  ffsr::PlantModel plant(sc);
  for (int k = 0; k < 300; ++k) {
    plant.set_torques({0.3, -0.3, -0.6}, {0, 0, -1});
    plant.advance_to(plant.time_s() + 0.001);
  }
  plant.attach_target();
  const ffsr::PlantSnapshot s = plant.snapshot();
  ffsr::ControllerInput in{300, 0.3, "post_capture", &s};
  ffsr::ControllerOutput out;
  smc.compute(in, out);
  ASSERT_EQ(out.channels.size(), 2u);
  for (const auto& ch : out.channels)
    for (double v : ch.second) EXPECT_TRUE(std::isfinite(v));
  const auto d0 = smc.desired(0.3);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(d0.q(i), s.joint_angles_rad[i], 1e-12);
    EXPECT_NEAR(d0.q_dot(i), s.joint_rates_rad_s[i], 1e-12);
  }
  const auto d_end = smc.desired(0.3 + 5.0);  // seed L7771: joint rates reach zero 5 s later
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(d_end.q_dot(i), 0, 1e-12);
  const auto d_late = smc.desired(0.3 + 70.0);
  EXPECT_NEAR(d_late.q(5), 0, 1e-12);  // the base ends at its goal
  EXPECT_EQ(d_late.q_dot(5), 0);
}

// Unit tests of the Simbody plant (plant_server/plant_model.cpp) on the three-link space
// robot of the thesis, Table 4.1 (spec 04 §1.3 and §4). Scenarios are built directly as
// structs, so these tests do not depend on the scenario loader.
#include "plant_model.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

namespace {

using ffsr::PlantModel;
using ffsr::PlantSnapshot;
using ffsr::Scenario;

constexpr double kDeg = M_PI / 180.0;
constexpr double kDt = 0.01;

/// The Table 4.1 robot, zero-momentum start at Φ_M = [5, 5, -10] deg, RKM at 1e-9.
Scenario table41_scenario() {
  Scenario sc;
  sc.name = "table41";
  sc.dt_s = kDt;
  ffsr::RobotSpec& r = sc.robot;
  r.base.mass_kg = 100;
  r.base.inertia_kgm2 = {30, 30, 30};
  r.base.joint1_from_com_m = {0, -0.75, 0};
  for (const ffsr::Vec3& axis : {ffsr::Vec3{1, 0, 0}, ffsr::Vec3{0, 1, 0}, ffsr::Vec3{0, 0, 1}}) {
    ffsr::WheelSpec w;
    w.axis = axis;
    w.mass_kg = 5;
    w.spin_inertia_kgm2 = 0.3;
    w.transverse_inertia_kgm2 = 0.3;
    w.torque_limit_Nm = 5;
    w.speed_limit_rad_s = 600;
    r.wheels.push_back(w);
  }
  ffsr::LinkSpec l1;
  l1.name = "link1";
  l1.joint_axis = {0, 1, 0};
  l1.com_from_joint_m = {0, -0.25, 0};
  l1.distal_from_com_m = {0, -0.25, 0};
  l1.mass_kg = 8;
  l1.inertia_kgm2 = {0.2, 0.0064, 0.2};
  l1.torque_limit_Nm = 10;
  ffsr::LinkSpec l2;
  l2.name = "link2";
  l2.joint_axis = {0, 0, 1};
  l2.com_from_joint_m = {-0.5, 0, 0};
  l2.distal_from_com_m = {-0.5, 0, 0};
  l2.mass_kg = 10;
  l2.inertia_kgm2 = {0.008, 0.8, 0.8};
  l2.torque_limit_Nm = 10;
  ffsr::LinkSpec l3 = l2;
  l3.name = "link3";
  r.links = {l1, l2, l3};

  sc.initial.joint_angles_rad = {5 * kDeg, 5 * kDeg, -10 * kDeg};
  sc.initial.joint_rates_rad_s = {0, 0, 0};
  sc.initial.wheel_speeds_rad_s = {0, 0, 0};
  sc.initial.zero_total_momentum = true;
  sc.plant.integrator = ffsr::IntegratorKind::RungeKuttaMerson;
  sc.plant.accuracy = 1e-9;
  return sc;
}

Eigen::Vector3d v3(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }

/// Independent forward kinematics of the robot from a snapshot (Eigen, not Simbody), with
/// the layout of spec 04 §1.3: link frames parallel to the parent at zero angle, link i
/// turning about joint_axis_i.
struct Kinematics {
  Eigen::Matrix3d R0;
  Eigen::Vector3d r0;
  std::vector<Eigen::Matrix3d> R;        // link frames in ground
  std::vector<Eigen::Vector3d> joint;    // joint i location, ground
  std::vector<Eigen::Vector3d> axis;     // joint i axis, ground
  std::vector<Eigen::Vector3d> com;      // link i CM, ground
  Eigen::Vector3d ee;
};

Kinematics kinematics(const ffsr::RobotSpec& robot, const PlantSnapshot& s) {
  Kinematics k;
  const auto& q = s.base_quaternion;
  k.R0 = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  k.r0 = v3(s.base_position_m);
  Eigen::Matrix3d R_parent = k.R0;
  Eigen::Vector3d p = k.r0 + k.R0 * v3(robot.base.joint1_from_com_m);
  for (std::size_t i = 0; i < robot.links.size(); ++i) {
    const ffsr::LinkSpec& l = robot.links[i];
    const Eigen::Vector3d u = v3(l.joint_axis).normalized();
    const Eigen::Matrix3d Ri = R_parent * Eigen::AngleAxisd(s.joint_angles_rad[i], u).toRotationMatrix();
    k.joint.push_back(p);
    k.axis.push_back(R_parent * u);
    k.R.push_back(Ri);
    k.com.push_back(p + Ri * v3(l.com_from_joint_m));
    p = k.com.back() + Ri * v3(l.distal_from_com_m);
    R_parent = Ri;
  }
  k.ee = p;
  return k;
}

Eigen::Vector3d system_cm(const ffsr::RobotSpec& robot, const Kinematics& k) {
  double m = robot.base.mass_kg;
  Eigen::Vector3d mr = robot.base.mass_kg * k.r0;
  for (const auto& w : robot.wheels) {
    m += w.mass_kg;
    mr += w.mass_kg * k.r0;
  }
  for (std::size_t i = 0; i < robot.links.size(); ++i) {
    m += robot.links[i].mass_kg;
    mr += robot.links[i].mass_kg * k.com[i];
  }
  return mr / m;
}

bool bits_equal(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

template <class C>
bool bits_equal(const C& a, const C& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!bits_equal(static_cast<double>(a[i]), static_cast<double>(b[i]))) return false;
  return true;
}

/// Every field of two snapshots, bit for bit.
void expect_bit_identical(const PlantSnapshot& a, const PlantSnapshot& b) {
  EXPECT_TRUE(bits_equal(a.base_quaternion, b.base_quaternion));
  EXPECT_TRUE(bits_equal(a.base_position_m, b.base_position_m));
  EXPECT_TRUE(bits_equal(a.base_angular_velocity_rad_s, b.base_angular_velocity_rad_s));
  EXPECT_TRUE(bits_equal(a.base_linear_velocity_m_s, b.base_linear_velocity_m_s));
  EXPECT_TRUE(bits_equal(a.joint_angles_rad, b.joint_angles_rad));
  EXPECT_TRUE(bits_equal(a.joint_rates_rad_s, b.joint_rates_rad_s));
  EXPECT_TRUE(bits_equal(a.wheel_angles_rad, b.wheel_angles_rad));
  EXPECT_TRUE(bits_equal(a.wheel_speeds_rad_s, b.wheel_speeds_rad_s));
  EXPECT_TRUE(bits_equal(a.end_effector_position_m, b.end_effector_position_m));
  EXPECT_TRUE(bits_equal(a.end_effector_velocity_m_s, b.end_effector_velocity_m_s));
  EXPECT_TRUE(bits_equal(a.angular_momentum_Nms, b.angular_momentum_Nms));
  EXPECT_TRUE(bits_equal(a.linear_momentum_Ns, b.linear_momentum_Ns));
  EXPECT_TRUE(bits_equal(a.kinetic_energy_J, b.kinetic_energy_J));
  EXPECT_TRUE(bits_equal(a.max_body_angular_momentum_Nms, b.max_body_angular_momentum_Nms));
  EXPECT_TRUE(bits_equal(a.max_body_linear_momentum_Ns, b.max_body_linear_momentum_Ns));
  EXPECT_TRUE(bits_equal(a.applied_joint_torque_Nm, b.applied_joint_torque_Nm));
  EXPECT_TRUE(bits_equal(a.applied_wheel_torque_Nm, b.applied_wheel_torque_Nm));
  EXPECT_EQ(a.joint_torque_saturated, b.joint_torque_saturated);
  EXPECT_EQ(a.wheel_torque_saturated, b.wheel_torque_saturated);
  EXPECT_EQ(a.wheel_speed_saturated, b.wheel_speed_saturated);
}

/// Seeded torque sequence: joints within ±joint_max, wheels within ±wheel_max.
struct RandomTorques {
  explicit RandomTorques(unsigned seed, double joint_max = 2.0, double wheel_max = 1.0)
      : rng(seed), joint(-joint_max, joint_max), wheel(-wheel_max, wheel_max) {}
  void next(std::vector<double>& tj, std::vector<double>& tw) {
    for (double& t : tj) t = joint(rng);
    for (double& t : tw) t = wheel(rng);
  }
  std::mt19937 rng;
  std::uniform_real_distribution<double> joint, wheel;
};

// ---------------------------------------------------------------------------------------

// 1. Internal torques only: linear and angular momentum are conserved to integration accuracy.
TEST(PlantModel, MomentumConservedUnderRandomTorques) {
  const Scenario sc = table41_scenario();
  PlantModel plant(sc);
  const PlantSnapshot s0 = plant.snapshot();
  const Eigen::Vector3d L0 = v3(s0.angular_momentum_Nms), P0 = v3(s0.linear_momentum_Ns);

  RandomTorques rnd(20240601u);
  std::vector<double> tj(3), tw(3);
  double worst_L = 0, worst_P = 0, max_joint_travel = 0, max_wheel_speed = 0, max_base_rate = 0;
  const int steps = 1000;  // 10 s
  for (int k = 1; k <= steps; ++k) {
    rnd.next(tj, tw);
    plant.set_torques(tj, tw);
    plant.advance_to(k * kDt);
    const PlantSnapshot s = plant.snapshot();
    ASSERT_GT(s.max_body_angular_momentum_Nms, 0);
    ASSERT_GT(s.max_body_linear_momentum_Ns, 0);
    const double eL = (v3(s.angular_momentum_Nms) - L0).norm() / s.max_body_angular_momentum_Nms;
    const double eP = (v3(s.linear_momentum_Ns) - P0).norm() / s.max_body_linear_momentum_Ns;
    worst_L = std::max(worst_L, eL);
    worst_P = std::max(worst_P, eP);
    ASSERT_LT(eL, 1e-8) << "step " << k;
    ASSERT_LT(eP, 1e-8) << "step " << k;
    for (int i = 0; i < 3; ++i) {
      max_joint_travel = std::max(max_joint_travel, std::abs(s.joint_angles_rad[i] - s0.joint_angles_rad[i]));
      max_wheel_speed = std::max(max_wheel_speed, std::abs(s.wheel_speeds_rad_s[i]));
    }
    max_base_rate = std::max(max_base_rate, v3(s.base_angular_velocity_rad_s).norm());
    // The torques requested are within the limits, so they are applied as given.
    ASSERT_EQ(s.applied_joint_torque_Nm, tj);
    ASSERT_EQ(s.applied_wheel_torque_Nm, tw);
  }
  std::printf("  worst |dL|/max body L = %.3g, worst |dP|/max body P = %.3g\n", worst_L, worst_P);
  std::printf("  max joint travel %.3g rad, max wheel speed %.3g rad/s, max base rate %.3g rad/s\n",
              max_joint_travel, max_wheel_speed, max_base_rate);
  EXPECT_NEAR(plant.time_s(), steps * kDt, 1e-12);
  // The test is only meaningful if things really move.
  EXPECT_GT(max_joint_travel, 0.05);
  EXPECT_GT(max_wheel_speed, 0.5);
  EXPECT_GT(max_base_rate, 1e-3);
}

// 2. The zero-momentum start: |L| = |P| = 0 with the arm and wheels moving, and the system
// CM at the inertial origin, where it stays.
TEST(PlantModel, ZeroMomentumStartAndFixedSystemCm) {
  Scenario sc = table41_scenario();
  sc.initial.base_attitude_rad = {0.1, -0.2, 0.3};
  sc.initial.joint_rates_rad_s = {0.2, -0.3, 0.4};
  sc.initial.wheel_speeds_rad_s = {10, -20, 30};
  PlantModel plant(sc);
  const PlantSnapshot s0 = plant.snapshot();

  EXPECT_GT(s0.max_body_angular_momentum_Nms, 0.5);
  EXPECT_GT(s0.max_body_linear_momentum_Ns, 0.5);
  EXPECT_LT(v3(s0.angular_momentum_Nms).norm(), 1e-12 * s0.max_body_angular_momentum_Nms);
  EXPECT_LT(v3(s0.linear_momentum_Ns).norm(), 1e-12 * s0.max_body_linear_momentum_Ns);
  EXPECT_GT(v3(s0.base_angular_velocity_rad_s).norm(), 1e-3);  // the base counter-rotates
  for (int i = 0; i < 3; ++i) {
    EXPECT_DOUBLE_EQ(s0.joint_rates_rad_s[i], sc.initial.joint_rates_rad_s[i]);
    EXPECT_DOUBLE_EQ(s0.wheel_speeds_rad_s[i], sc.initial.wheel_speeds_rad_s[i]);
    EXPECT_DOUBLE_EQ(s0.joint_angles_rad[i], sc.initial.joint_angles_rad[i]);
  }

  // CM from an independent forward kinematics of the snapshot.
  const Eigen::Vector3d cm0 = system_cm(sc.robot, kinematics(sc.robot, s0));
  EXPECT_LT(cm0.norm(), 1e-12) << cm0.transpose();
  EXPECT_GT(v3(s0.base_position_m).norm(), 0.05);  // the base CM itself is not at the origin

  RandomTorques rnd(7u);
  std::vector<double> tj(3), tw(3);
  double worst = 0;
  for (int k = 1; k <= 300; ++k) {
    rnd.next(tj, tw);
    plant.set_torques(tj, tw);
    plant.advance_to(k * kDt);
    const PlantSnapshot s = plant.snapshot();
    worst = std::max(worst, system_cm(sc.robot, kinematics(sc.robot, s)).norm());
    // The kinematics of the snapshot agree with Simbody's end-effector station.
    ASSERT_LT((kinematics(sc.robot, s).ee - v3(s.end_effector_position_m)).norm(), 1e-12);
  }
  std::printf("  max |system CM| over 3 s: %.3g m\n", worst);
  EXPECT_LT(worst, 1e-9);
}

// 3. Geometry: the thesis's P_e(0) (system CM as origin, wheel masses excluded).
TEST(PlantModel, EndEffectorMatchesThesisInitialPosition) {
  Scenario sc = table41_scenario();
  for (auto& w : sc.robot.wheels) w.mass_kg = 0;
  PlantModel plant(sc);
  const PlantSnapshot s = plant.snapshot();
  const Eigen::Vector3d expected(-1.8297, -0.9854, 0.1601);
  EXPECT_LT((v3(s.end_effector_position_m) - expected).cwiseAbs().maxCoeff(), 1e-4)
      << v3(s.end_effector_position_m).transpose();
  // At rest: the EE and everything else is still.
  EXPECT_LT(v3(s.end_effector_velocity_m_s).norm(), 1e-15);
  EXPECT_EQ(s.kinetic_energy_J, 0.0);
  EXPECT_EQ(s.base_quaternion[0], 1.0);

  // With the 3 x 5 kg wheels included the origin moves (the thesis excludes them): the
  // plant honours the wheel masses, so P_e(0) differs by ~0.03 m.
  PlantModel with_wheels(table41_scenario());
  const double d = (v3(with_wheels.snapshot().end_effector_position_m) - expected).norm();
  EXPECT_GT(d, 0.01);
  EXPECT_LT(d, 0.05);
}

// Euler sequences: [roll, pitch, yaw] = [a, b, c]; "XYZ" is Rx(a)Ry(b)Rz(c), "ZYX" Rz(c)Ry(b)Rx(a).
TEST(PlantModel, BaseAttitudeFromEulerAngles) {
  const double a = 0.3, b = -0.2, c = 0.5;
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Ry = Eigen::AngleAxisd(b, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(c, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (const char* seq : {"XYZ", "ZYX"}) {
    Scenario sc = table41_scenario();
    sc.initial.base_attitude_rad = {a, b, c};
    sc.initial.euler_sequence = seq;
    PlantModel plant(sc);
    const auto q = plant.snapshot().base_quaternion;
    const Eigen::Matrix3d R = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
    const Eigen::Matrix3d expected = std::string(seq) == "XYZ" ? Eigen::Matrix3d(Rx * Ry * Rz) : Eigen::Matrix3d(Rz * Ry * Rx);
    EXPECT_LT((R - expected).cwiseAbs().maxCoeff(), 1e-14) << seq;
    EXPECT_NEAR(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3], 1.0, 1e-15);
  }
  Scenario bad = table41_scenario();
  bad.initial.euler_sequence = "ZXZ";
  EXPECT_THROW(PlantModel{bad}, std::invalid_argument);
}

// Given (not solved) base velocities: the base angular velocity is given in the base frame.
TEST(PlantModel, GivenBaseVelocities) {
  Scenario sc = table41_scenario();
  sc.initial.zero_total_momentum = false;
  sc.initial.base_attitude_rad = {0, 0, M_PI / 2};  // base x -> ground y
  sc.initial.base_angular_velocity_rad_s = {0.1, 0, 0};
  sc.initial.base_linear_velocity_m_s = {0, 0, 0.2};
  PlantModel plant(sc);
  const PlantSnapshot s = plant.snapshot();
  EXPECT_NEAR(s.base_angular_velocity_rad_s[0], 0, 1e-15);
  EXPECT_NEAR(s.base_angular_velocity_rad_s[1], 0.1, 1e-15);
  EXPECT_NEAR(s.base_angular_velocity_rad_s[2], 0, 1e-15);
  EXPECT_NEAR(s.base_linear_velocity_m_s[2], 0.2, 1e-15);
  EXPECT_GT(v3(s.angular_momentum_Nms).norm(), 1.0);
}

// 4. Torque and speed limits, and what the snapshot reports.
TEST(PlantModel, TorqueAndSpeedLimits) {
  Scenario sc = table41_scenario();
  PlantModel plant(sc);
  PlantSnapshot s = plant.snapshot();
  EXPECT_EQ(s.applied_joint_torque_Nm, std::vector<double>(3, 0.0));
  EXPECT_EQ(s.applied_wheel_torque_Nm, std::vector<double>(3, 0.0));
  EXPECT_EQ(s.joint_torque_saturated, std::vector<uint8_t>(3, 0));

  plant.set_torques({50, 3, -50}, {9, -9, 2});
  // Reported for the step that ends at the next instant, not before.
  EXPECT_EQ(plant.snapshot().applied_joint_torque_Nm, std::vector<double>(3, 0.0));
  plant.advance_to(kDt);
  s = plant.snapshot();
  EXPECT_EQ(s.applied_joint_torque_Nm, (std::vector<double>{10, 3, -10}));
  EXPECT_EQ(s.joint_torque_saturated, (std::vector<uint8_t>{1, 0, 1}));
  EXPECT_EQ(s.applied_wheel_torque_Nm, (std::vector<double>{5, -5, 2}));
  EXPECT_EQ(s.wheel_torque_saturated, (std::vector<uint8_t>{1, 1, 0}));
  EXPECT_EQ(s.wheel_speed_saturated, (std::vector<uint8_t>{0, 0, 0}));

  // Flags clear again once the command is within the limits.
  plant.set_torques({1, 1, 1}, {1, 1, 1});
  plant.advance_to(2 * kDt);
  s = plant.snapshot();
  EXPECT_EQ(s.joint_torque_saturated, std::vector<uint8_t>(3, 0));
  EXPECT_EQ(s.wheel_torque_saturated, std::vector<uint8_t>(3, 0));

  // A command a controller already clipped to the limit (or a rounding below it) is at the
  // limit too: the flag says so, whoever clipped. Just inside it is not.
  plant.set_torques({10, -10 * (1 - 1e-12), 9.99}, {5, -5 * (1 - 1e-12), 4.99});
  plant.advance_to(3 * kDt);
  s = plant.snapshot();
  EXPECT_EQ(s.applied_joint_torque_Nm, (std::vector<double>{10, -10 * (1 - 1e-12), 9.99}));
  EXPECT_EQ(s.joint_torque_saturated, (std::vector<uint8_t>{1, 1, 0}));
  EXPECT_EQ(s.wheel_torque_saturated, (std::vector<uint8_t>{1, 1, 0}));

  // Wheels at (and just below) the speed limit: torque that would spin them further is cut,
  // braking torque is allowed.
  Scenario fast = table41_scenario();
  fast.initial.wheel_speeds_rad_s = {600, -600, 599};
  {
    PlantModel at_limit(fast);
    at_limit.set_torques({0, 0, 0}, {1, -1, 1});
    at_limit.advance_to(kDt);
    s = at_limit.snapshot();
    EXPECT_EQ(s.applied_wheel_torque_Nm, (std::vector<double>{0, 0, 1}));
    EXPECT_EQ(s.wheel_speed_saturated, (std::vector<uint8_t>{1, 1, 0}));
    EXPECT_EQ(s.wheel_torque_saturated, (std::vector<uint8_t>{0, 0, 0}));
  }
  {
    PlantModel at_limit(fast);
    at_limit.set_torques({0, 0, 0}, {-1, 1, -1});  // braking, all allowed
    at_limit.advance_to(kDt);
    s = at_limit.snapshot();
    EXPECT_EQ(s.applied_wheel_torque_Nm, (std::vector<double>{-1, 1, -1}));
    EXPECT_EQ(s.wheel_speed_saturated, (std::vector<uint8_t>{0, 0, 0}));
    // Braked: the wheels are now below the limit in magnitude.
    EXPECT_LT(s.wheel_speeds_rad_s[0], 600);
    EXPECT_GT(s.wheel_speeds_rad_s[1], -600);
  }
  {
    // Torque limit and speed limit together: -9 is clipped to -5, then cut to 0.
    Scenario one = table41_scenario();
    one.initial.wheel_speeds_rad_s = {0, -600, 0};
    PlantModel at_limit(one);
    at_limit.set_torques({0, 0, 0}, {0, -9, 0});
    at_limit.advance_to(kDt);
    s = at_limit.snapshot();
    EXPECT_EQ(s.applied_wheel_torque_Nm, (std::vector<double>{0, 0, 0}));
    EXPECT_EQ(s.wheel_torque_saturated, (std::vector<uint8_t>{0, 1, 0}));
    EXPECT_EQ(s.wheel_speed_saturated, (std::vector<uint8_t>{0, 1, 0}));
  }

  EXPECT_THROW(plant.set_torques({1, 2}, {0, 0, 0}), std::invalid_argument);
  EXPECT_THROW(plant.advance_to(plant.time_s()), std::invalid_argument);
}

// 5. Determinism: two separate models, same torques, bit-identical snapshots.
/// Steps `a` and `b` over steps first..last, each with its own seeded torque sequence.
static void step_both(PlantModel& a, RandomTorques& ra, PlantModel& b, RandomTorques& rb, int first, int last) {
  std::vector<double> tj(3), tw(3);
  for (int k = first; k <= last; ++k) {
    ra.next(tj, tw);
    a.set_torques(tj, tw);
    a.advance_to(k * kDt);
    rb.next(tj, tw);
    b.set_torques(tj, tw);
    b.advance_to(k * kDt);
  }
}

TEST(PlantModel, DeterministicBitIdentical) {
  PlantModel a(table41_scenario()), b(table41_scenario());
  RandomTorques ra(99u), rb(99u);
  step_both(a, ra, b, rb, 1, 200);
  EXPECT_EQ(a.time_s(), b.time_s());
  expect_bit_identical(a.snapshot(), b.snapshot());
  // For comparing separate runs (processes, builds): a hash of the final state's bits.
  const PlantSnapshot s = a.snapshot();
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a
  auto mix = [&h](double x) {
    unsigned char bytes[sizeof x];
    std::memcpy(bytes, &x, sizeof x);
    for (unsigned char c : bytes) h = (h ^ c) * 1099511628211ull;
  };
  for (double x : s.base_quaternion) mix(x);
  for (double x : s.base_position_m) mix(x);
  for (double x : s.base_angular_velocity_rad_s) mix(x);
  for (double x : s.joint_angles_rad) mix(x);
  for (double x : s.joint_rates_rad_s) mix(x);
  for (double x : s.wheel_speeds_rad_s) mix(x);
  std::printf("  final-state hash after 200 steps: %016llx\n", static_cast<unsigned long long>(h));
  // And the run went somewhere.
  EXPECT_GT(std::abs(a.snapshot().joint_angles_rad[0] - table41_scenario().initial.joint_angles_rad[0]), 1e-3);
}

// 5b. A step integrated and taken back leaves nothing behind: restoring a checkpoint and
// integrating other torques gives bit for bit what restarting there without the detour
// gives, and the held torques (the snapshot's applied torques) come back too.
TEST(PlantModel, CheckpointRestoreLeavesNoTrace) {
  PlantModel a(table41_scenario()), b(table41_scenario());
  RandomTorques ra(7u), rb(7u);
  step_both(a, ra, b, rb, 1, 50);
  const PlantSnapshot before = a.snapshot();
  auto ca = a.checkpoint();
  a.set_torques({9, -9, 9}, {1, -1, 1});  // the detour
  a.advance_to(51 * kDt);
  ASSERT_NE(a.snapshot().joint_rates_rad_s, before.joint_rates_rad_s);
  a.restore(*ca);
  EXPECT_EQ(a.time_s(), 50 * kDt);
  expect_bit_identical(a.snapshot(), before);
  b.restore(*b.checkpoint());  // the same integrator restart, without the detour
  step_both(a, ra, b, rb, 51, 100);
  expect_bit_identical(a.snapshot(), b.snapshot());
}

// 6a. accelerations(): a pure x-wheel torque at rest, arm straight. Total momentum rate
// dL/dt = Σ (I_i α_i + m_i r_i × a_i) and dP/dt = Σ m_i a_i (no velocity terms at rest)
// must vanish, with the body accelerations rebuilt from accelerations()'s outputs.
TEST(PlantModel, AccelerationsConserveMomentum) {
  Scenario sc = table41_scenario();
  sc.initial.joint_angles_rad = {0, 0, 0};
  PlantModel plant(sc);
  const PlantSnapshot s = plant.snapshot();
  const double tau = 2.0;
  const PlantModel::Accelerations acc = plant.accelerations({0, 0, 0}, {tau, 0, 0});

  const Kinematics k = kinematics(sc.robot, s);
  const Eigen::Vector3d alpha0 = v3(acc.base_angular_acceleration_rad_s2);
  const Eigen::Vector3d a0 = v3(acc.base_linear_acceleration_m_s2);
  Eigen::Vector3d dL = Eigen::Vector3d::Zero(), dP = Eigen::Vector3d::Zero();
  // Base.
  dL += k.R0 * v3(sc.robot.base.inertia_kgm2).asDiagonal() * k.R0.transpose() * alpha0 +
        sc.robot.base.mass_kg * k.r0.cross(a0);
  dP += sc.robot.base.mass_kg * a0;
  // Wheels: at the base CM, angular acceleration α_0 + axis ẅ_k.
  for (std::size_t w = 0; w < sc.robot.wheels.size(); ++w) {
    const auto& ws = sc.robot.wheels[w];
    const Eigen::Vector3d u = v3(ws.axis).normalized();
    const Eigen::Matrix3d I_B = ws.transverse_inertia_kgm2 * (Eigen::Matrix3d::Identity() - u * u.transpose()) +
                                ws.spin_inertia_kgm2 * u * u.transpose();
    const Eigen::Vector3d alpha_w = alpha0 + k.R0 * u * acc.wheel_accelerations_rad_s2[w];
    dL += k.R0 * I_B * k.R0.transpose() * alpha_w + ws.mass_kg * k.r0.cross(a0);
    dP += ws.mass_kg * a0;
  }
  // Links: α_i = α_0 + Σ_{j<=i} u_j φ̈_j; a_i = a_0 + α_0 × (r_i - r_0) + Σ_{j<=i} u_j φ̈_j × (r_i - p_j).
  for (std::size_t i = 0; i < sc.robot.links.size(); ++i) {
    const auto& l = sc.robot.links[i];
    Eigen::Vector3d alpha = alpha0, a = a0 + alpha0.cross(k.com[i] - k.r0);
    for (std::size_t j = 0; j <= i; ++j) {
      alpha += k.axis[j] * acc.joint_accelerations_rad_s2[j];
      a += (k.axis[j] * acc.joint_accelerations_rad_s2[j]).cross(k.com[i] - k.joint[j]);
    }
    dL += k.R[i] * v3(l.inertia_kgm2).asDiagonal() * k.R[i].transpose() * alpha + l.mass_kg * k.com[i].cross(a);
    dP += l.mass_kg * a;
  }
  // Scale: the wheel's own angular momentum rate is ~tau.
  EXPECT_LT(dL.norm(), 1e-12 * tau) << dL.transpose();
  EXPECT_LT(dP.norm(), 1e-12 * tau) << dP.transpose();
  // The base reacts about -x, the wheel spins up about +x, faster than the base turns.
  EXPECT_LT(acc.base_angular_acceleration_rad_s2[0], -1e-3);
  EXPECT_GT(acc.wheel_accelerations_rad_s2[0], 1.0);
  // Relative wheel acceleration ≈ tau/I_ws (the rest of the system is much stiffer).
  EXPECT_NEAR(acc.wheel_accelerations_rad_s2[0], tau / 0.3, 0.05 * tau / 0.3);

  // The diagnostic left the plant alone: nothing was applied, time did not move.
  EXPECT_EQ(plant.time_s(), 0.0);
  expect_bit_identical(plant.snapshot(), s);
}

// 6b. accelerations() agrees with what the integrator does right after set_torques(): the
// new torque takes effect at once (no stale derivative from before the change).
// Checked for every integrator: none may keep a derivative from before the torque change.
class AccelerationsMatchIntegration : public ::testing::TestWithParam<ffsr::IntegratorKind> {};

TEST_P(AccelerationsMatchIntegration, NewTorqueActsAtOnce) {
  Scenario sc = table41_scenario();
  sc.plant.integrator = GetParam();
  sc.initial.joint_rates_rad_s = {0.1, -0.2, 0.15};
  sc.initial.wheel_speeds_rad_s = {5, -3, 8};
  PlantModel plant(sc);
  plant.set_torques({0.5, -0.5, 0.2}, {0.1, 0.1, -0.1});
  plant.advance_to(0.05);  // the integrator has a history with the old torques
  const std::vector<double> tj{-2, 1, 1.5}, tw{1, -0.5, 0.3};
  const PlantModel::Accelerations acc = plant.accelerations(tj, tw);
  const PlantSnapshot before = plant.snapshot();
  const double h = 1e-5;
  plant.set_torques(tj, tw);
  plant.advance_to(0.05 + h);
  const PlantSnapshot after = plant.snapshot();
  for (int i = 0; i < 3; ++i) {
    const double fd_j = (after.joint_rates_rad_s[i] - before.joint_rates_rad_s[i]) / h;
    const double fd_w = (after.wheel_speeds_rad_s[i] - before.wheel_speeds_rad_s[i]) / h;
    EXPECT_NEAR(fd_j, acc.joint_accelerations_rad_s2[i], 1e-3 * (1 + std::abs(acc.joint_accelerations_rad_s2[i])));
    EXPECT_NEAR(fd_w, acc.wheel_accelerations_rad_s2[i], 1e-3 * (1 + std::abs(acc.wheel_accelerations_rad_s2[i])));
    const double fd_b = (after.base_angular_velocity_rad_s[i] - before.base_angular_velocity_rad_s[i]) / h;
    EXPECT_NEAR(fd_b, acc.base_angular_acceleration_rad_s2[i], 1e-3 * (1e-3 + std::abs(acc.base_angular_acceleration_rad_s2[i])));
    const double fd_v = (after.base_linear_velocity_m_s[i] - before.base_linear_velocity_m_s[i]) / h;
    EXPECT_NEAR(fd_v, acc.base_linear_acceleration_m_s2[i], 1e-3 * (1e-3 + std::abs(acc.base_linear_acceleration_m_s2[i])));
  }
  // The torques of the step are those set, not those given to accelerations() earlier.
  EXPECT_EQ(after.applied_joint_torque_Nm, tj);
}

INSTANTIATE_TEST_SUITE_P(PlantModel, AccelerationsMatchIntegration,
                         ::testing::Values(ffsr::IntegratorKind::RungeKuttaMerson, ffsr::IntegratorKind::RungeKuttaFeldberg,
                                           ffsr::IntegratorKind::RungeKutta3, ffsr::IntegratorKind::Verlet,
                                           ffsr::IntegratorKind::SemiExplicitEuler2, ffsr::IntegratorKind::ExplicitEuler));

// 6c. Calling accelerations() between steps does not change the integration result.
TEST(PlantModel, AccelerationsDoNotDisturbIntegration) {
  PlantModel a(table41_scenario()), b(table41_scenario());
  RandomTorques ra(5u), rb(5u), junk(6u, 50, 50);
  std::vector<double> tj(3), tw(3), jj(3), jw(3);
  for (int k = 1; k <= 100; ++k) {
    ra.next(tj, tw);
    a.set_torques(tj, tw);
    rb.next(tj, tw);
    b.set_torques(tj, tw);
    junk.next(jj, jw);
    (void)b.accelerations(jj, jw);  // before the step, after set_torques
    a.advance_to(k * kDt);
    b.advance_to(k * kDt);
    (void)b.snapshot();
    junk.next(jj, jw);
    (void)b.accelerations(jj, jw);  // after the step, before the next set_torques
  }
  expect_bit_identical(a.snapshot(), b.snapshot());
}

// set_state(): the snapshot reports what was set; momentum follows from the state given.
TEST(PlantModel, SetStateRoundTrip) {
  PlantModel plant(table41_scenario());
  plant.advance_to(0.1);
  PlantModel::GeneralizedState g;
  const Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()));
  g.base_quaternion = {q.w(), q.x(), q.y(), q.z()};
  g.base_position_m = {0.1, -0.2, 0.3};
  g.base_angular_velocity_rad_s = {0.01, -0.02, 0.03};
  g.base_linear_velocity_m_s = {0.001, 0.002, -0.003};
  g.joint_angles_rad = {0.1, 0.2, -0.3};
  g.joint_rates_rad_s = {0.05, -0.04, 0.03};
  g.wheel_angles_rad = {1, 2, 3};
  g.wheel_speeds_rad_s = {10, 20, -30};
  plant.set_state(g);
  EXPECT_EQ(plant.time_s(), 0.1);
  const PlantSnapshot s = plant.snapshot();
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(s.base_quaternion[i], g.base_quaternion[i], 1e-15);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(s.base_position_m[i], g.base_position_m[i], 1e-15);
    EXPECT_NEAR(s.base_angular_velocity_rad_s[i], g.base_angular_velocity_rad_s[i], 1e-15);
    EXPECT_NEAR(s.base_linear_velocity_m_s[i], g.base_linear_velocity_m_s[i], 1e-15);
    EXPECT_DOUBLE_EQ(s.joint_angles_rad[i], g.joint_angles_rad[i]);
    EXPECT_DOUBLE_EQ(s.joint_rates_rad_s[i], g.joint_rates_rad_s[i]);
    EXPECT_DOUBLE_EQ(s.wheel_angles_rad[i], g.wheel_angles_rad[i]);
    EXPECT_DOUBLE_EQ(s.wheel_speeds_rad_s[i], g.wheel_speeds_rad_s[i]);
  }
  EXPECT_GT(v3(s.angular_momentum_Nms).norm(), 0.1);
  plant.set_torques({0, 0, 0}, {0, 0, 0});
  plant.advance_to(0.2);  // integrates on from the new state
  EXPECT_NEAR(plant.time_s(), 0.2, 1e-15);
}

// Every integrator kind runs and conserves momentum reasonably (not the accuracy test).
TEST(PlantModel, AllIntegratorsRun) {
  using K = ffsr::IntegratorKind;
  for (K kind : {K::RungeKuttaMerson, K::RungeKuttaFeldberg, K::RungeKutta3, K::Verlet, K::SemiExplicitEuler2,
                 K::ExplicitEuler}) {
    for (double fixed : {0.0, 1e-3}) {
      Scenario sc = table41_scenario();
      sc.plant.integrator = kind;
      sc.plant.accuracy = 1e-6;
      sc.plant.fixed_step_s = fixed;
      PlantModel plant(sc);
      RandomTorques rnd(3u);
      std::vector<double> tj(3), tw(3);
      for (int k = 1; k <= 50; ++k) {
        rnd.next(tj, tw);
        plant.set_torques(tj, tw);
        plant.advance_to(k * kDt);
        ASSERT_NEAR(plant.time_s(), k * kDt, 1e-12) << static_cast<int>(kind) << " fixed " << fixed;
      }
      const PlantSnapshot s = plant.snapshot();
      const double eL = v3(s.angular_momentum_Nms).norm() / s.max_body_angular_momentum_Nms;
      const double eP = v3(s.linear_momentum_Ns).norm() / s.max_body_linear_momentum_Ns;
      std::printf("  integrator %d, fixed step %g: |L|/max body L = %.2g, |P|/max body P = %.2g\n",
                  static_cast<int>(kind), fixed, eL, eP);
      EXPECT_LT(eL, 1e-2) << static_cast<int>(kind) << " fixed " << fixed;
      EXPECT_LT(eP, 1e-2) << static_cast<int>(kind) << " fixed " << fixed;
    }
  }
}

// Timing (printed, not asserted): wall time per 10 ms step, torques changing every step.
TEST(PlantModel, TimingPerStep) {
  // Torques: random within ±2/±1 N m (as in the conservation test), and random within
  // the full limits ±10/±5 N m.
  for (double scale : {1.0, 5.0})
  for (double accuracy : {1e-6, 1e-9}) {
    Scenario sc = table41_scenario();
    sc.plant.accuracy = accuracy;
    PlantModel plant(sc);
    RandomTorques rnd(11u, 2.0 * scale, 1.0 * scale);
    std::vector<double> tj(3), tw(3);
    const int steps = 1000;
    using Clock = std::chrono::steady_clock;
    double step_us = 0, snap_us = 0;
    for (int k = 1; k <= steps; ++k) {
      rnd.next(tj, tw);
      const auto t0 = Clock::now();
      plant.set_torques(tj, tw);
      plant.advance_to(k * kDt);
      const auto t1 = Clock::now();
      (void)plant.snapshot();
      const auto t2 = Clock::now();
      step_us += std::chrono::duration<double, std::micro>(t1 - t0).count();
      snap_us += std::chrono::duration<double, std::micro>(t2 - t1).count();
    }
    std::printf("  RungeKuttaMerson accuracy %.0e, torques x%.0f: %.1f us per 10 ms step (set_torques + "
                "advance_to), + %.1f us per snapshot\n",
                accuracy, scale, step_us / steps, snap_us / steps);
  }
}

}  // namespace

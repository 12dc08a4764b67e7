// Cross-validation of the controllers' robot model against the Simbody plant: the same
// parameters, with the wheel masses counted in the system CM (the plant's physics), at random
// zero-momentum states. (a) the momentum relation (4.3), (b) the inertia matrix H through the
// plant's accelerations under unit torques at rest, (c) the full forward dynamics (4.5)/(4.7)
// at speed, including the attitude acceleration from differentiating (4.3).
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "ffsr/robot_model.hpp"
#include "test_robots.hpp"
#include "plant_model.hpp"

namespace ffsr {
namespace {

constexpr double kPi = 3.14159265358979323846;

using test_robots::asymmetric_robot;
using test_robots::thesis_robot;

Scenario scenario_for(const RobotSpec& robot, const std::string& euler_sequence) {
  Scenario s;
  s.file = "test_model_vs_plant";
  s.name = "cross-validation";
  s.robot = robot;
  const std::size_t n = robot.links.size();
  s.initial.joint_angles_rad.assign(n, 0.0);
  s.initial.joint_rates_rad_s.assign(n, 0.0);
  s.initial.wheel_speeds_rad_s.assign(robot.wheels.size(), 0.0);
  s.initial.euler_sequence = euler_sequence;
  return s;
}

Eigen::VectorXd random_vector(std::mt19937& rng, int n, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = u(rng);
  return v;
}

std::vector<double> to_std(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }
Eigen::VectorXd to_eigen(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}
Eigen::Vector3d to_eigen(const std::array<double, 3>& v) { return {v[0], v[1], v[2]}; }
std::array<double, 3> to_array(const Eigen::Vector3d& v) { return {v[0], v[1], v[2]}; }

double rel_err(const Eigen::VectorXd& got, const Eigen::VectorXd& want) {
  return (got - want).cwiseAbs().maxCoeff() / std::max(want.cwiseAbs().maxCoeff(), 1e-300);
}

/// A plant state consistent with the model: base pose and twist from the model, so that the
/// system CM is at rest at the origin.
PlantModel::GeneralizedState plant_state(const RobotModel& model, RobotWorkspace& ws, const Eigen::VectorXd& q,
                                         const Eigen::VectorXd& q_dot, const Eigen::Vector3d& phi_W,
                                         const Eigen::Vector3d& phi_W_dot) {
  const int n = model.n_joints;
  const BaseMotion b = base_motion(model, ws, q, q_dot);
  PlantModel::GeneralizedState g;
  g.base_quaternion = quaternion_from_attitude(model.options.euler_sequence, q.tail<3>());
  g.base_position_m = to_array(b.position_m);
  g.base_angular_velocity_rad_s = to_array(b.angular_velocity_rad_s);
  g.base_linear_velocity_m_s = to_array(b.linear_velocity_m_s);
  g.joint_angles_rad = to_std(q.head(n));
  g.joint_rates_rad_s = to_std(q_dot.head(n));
  g.wheel_angles_rad = to_std(phi_W);
  g.wheel_speeds_rad_s = to_std(phi_W_dot);
  return g;
}

struct Worst {
  double momentum = 0, linear_momentum = 0, inertia = 0, base_accel_at_rest = 0, accel = 0, base_accel = 0,
         control_form = 0, attitude_accel = 0;
};

Worst cross_validate(const RobotSpec& spec, EulerSequence seq, int trials, unsigned seed) {
  ModelOptions opt;
  opt.wheel_mass_in_cm = true;  // the plant's physics
  opt.euler_sequence = seq;
  const RobotModel model = make_robot_model(spec, opt);
  RobotWorkspace ws(model);
  PlantModel plant(scenario_for(spec, seq == EulerSequence::XYZ ? "XYZ" : "ZYX"));
  const int n = model.n_joints, dof = n + 3;
  std::mt19937 rng(seed);
  Worst worst;
  for (int trial = 0; trial < trials; ++trial) {
    Eigen::VectorXd q = random_vector(rng, dof, kPi);
    q[n + 1] *= 0.4;  // pitch well inside (-pi/2, pi/2)
    const Eigen::Vector3d phi_W = random_vector(rng, 3, kPi);
    const Eigen::VectorXd phi_M_dot = random_vector(rng, n, 1.0);
    const Eigen::Vector3d phi_W_dot = random_vector(rng, 3, 30.0);

    // (a) (4.3): the attitude rate that the model says keeps the angular momentum zero.
    Eigen::VectorXd q_dot(dof);
    q_dot << phi_M_dot, attitude_rate_from_momentum(model, ws, q.head(n), q.tail<3>(), phi_M_dot, phi_W_dot);
    plant.set_state(plant_state(model, ws, q, q_dot, phi_W, phi_W_dot));
    const PlantSnapshot snap = plant.snapshot();
    worst.momentum = std::max(worst.momentum, to_eigen(snap.angular_momentum_Nms).norm() / snap.max_body_angular_momentum_Nms);
    worst.linear_momentum =
        std::max(worst.linear_momentum, to_eigen(snap.linear_momentum_Ns).norm() / snap.max_body_linear_momentum_Ns);

    // (c) forward dynamics at speed under random torques.
    const Eigen::VectorXd tau = random_vector(rng, dof, 5.0);
    const PlantModel::Accelerations acc = plant.accelerations(to_std(tau.head(n)), to_std(tau.tail<3>()));
    Eigen::VectorXd Phi_ddot_plant(dof);
    Phi_ddot_plant << to_eigen(acc.joint_accelerations_rad_s2), to_eigen(acc.wheel_accelerations_rad_s2);
    const Eigen::Vector3d w_dot_plant = to_eigen(acc.base_angular_acceleration_rad_s2);
    const Eigen::VectorXd q_ddot = forward_dynamics(model, ws, q, q_dot, tau);
    worst.accel = std::max(worst.accel, rel_err(ws.Phi_ddot, Phi_ddot_plant));
    const Eigen::Vector3d w_dot_model =
        angular_acceleration_from_attitude(seq, q.tail<3>(), q_dot.tail<3>(), q_ddot.tail<3>());
    worst.base_accel = std::max(worst.base_accel, rel_err(w_dot_model, w_dot_plant));
    // The plant's accelerations in control coordinates satisfy A q'' + B q' = tau (4.7).
    Eigen::VectorXd q_ddot_plant(dof);
    q_ddot_plant << Phi_ddot_plant.head(n),
        attitude_acceleration_from_angular_acceleration(seq, q.tail<3>(), q_dot.tail<3>(), w_dot_plant);
    worst.attitude_accel = std::max(worst.attitude_accel, rel_err(q_ddot.tail<3>(), q_ddot_plant.tail<3>()));
    const Eigen::VectorXd Bq = ws.B * q_dot;  // ws holds A, B at (q, q') from forward_dynamics
    const Eigen::VectorXd residual = ws.A * q_ddot_plant + Bq - tau;
    worst.control_form = std::max(worst.control_form, residual.cwiseAbs().maxCoeff() /
                                                          std::max(tau.cwiseAbs().maxCoeff(), Bq.cwiseAbs().maxCoeff()));

    // (b) at rest, unit torques give the columns of H^-1; the base acceleration follows from
    // differentiating BH_0 = 0: w_B' = -I_lock^-1 [H_wM H_wW] Phi''.
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(dof);
    plant.set_state(plant_state(model, ws, q, zero, phi_W, Eigen::Vector3d::Zero()));
    const Eigen::MatrixXd H_inv = inertia_matrix(model, ws, q.head(n)).inverse();
    Eigen::MatrixXd K(3, dof);
    K << ws.H_wM, model.H_wW;
    const Eigen::Matrix3d A0 = attitude_matrix(seq, q.tail<3>());
    for (int c = 0; c < dof; ++c) {
      const Eigen::VectorXd e = Eigen::VectorXd::Unit(dof, c);
      const PlantModel::Accelerations a = plant.accelerations(to_std(e.head(n)), to_std(e.tail<3>()));
      Eigen::VectorXd col(dof);
      col << to_eigen(a.joint_accelerations_rad_s2), to_eigen(a.wheel_accelerations_rad_s2);
      worst.inertia = std::max(worst.inertia, rel_err(col, H_inv.col(c)));
      const Eigen::Vector3d w_dot = -A0 * (ws.I_lock.inverse() * (K * H_inv.col(c)));
      worst.base_accel_at_rest =
          std::max(worst.base_accel_at_rest, rel_err(to_eigen(a.base_angular_acceleration_rad_s2), w_dot));
    }
  }
  std::printf(
      "max relative errors over %d states: momentum %.2e (linear %.2e), H^-1 columns %.2e (base %.2e), "
      "Phi'' %.2e, base w' %.2e, Phi_S'' %.2e, A q''+B q'-tau %.2e\n",
      trials, worst.momentum, worst.linear_momentum, worst.inertia, worst.base_accel_at_rest, worst.accel,
      worst.base_accel, worst.attitude_accel, worst.control_form);
  return worst;
}

void expect_agreement(const Worst& w) {
  EXPECT_LT(w.momentum, 1e-9);
  EXPECT_LT(w.linear_momentum, 1e-9);
  EXPECT_LT(w.inertia, 1e-9);
  EXPECT_LT(w.base_accel_at_rest, 1e-9);
  EXPECT_LT(w.accel, 1e-9);
  EXPECT_LT(w.base_accel, 1e-9);
  EXPECT_LT(w.attitude_accel, 1e-9);
  EXPECT_LT(w.control_form, 1e-9);
}

TEST(ModelVsPlant, ThesisRobotAgreesWithSimbodyXYZ) { expect_agreement(cross_validate(thesis_robot(), EulerSequence::XYZ, 50, 1)); }

TEST(ModelVsPlant, ThesisRobotAgreesWithSimbodyZYX) { expect_agreement(cross_validate(thesis_robot(), EulerSequence::ZYX, 20, 2)); }

TEST(ModelVsPlant, AsymmetricRobotAgreesWithSimbody) {
  expect_agreement(cross_validate(asymmetric_robot(), EulerSequence::XYZ, 30, 3));
}

// With the wheel masses left out of the CM (thesis-literal), the model's (4.3) is a different
// physics: the plant's momentum at those base rates is not zero. Documents why the plant
// comparison uses wheel_mass_in_cm = true.
TEST(ModelVsPlant, ThesisLiteralWheelMassIsNotThePlantsPhysics) {
  const RobotSpec spec = thesis_robot();
  const RobotModel literal = make_robot_model(spec);
  ModelOptions opt;
  opt.wheel_mass_in_cm = true;
  const RobotModel physical = make_robot_model(spec, opt);
  RobotWorkspace ws_l(literal), ws_p(physical);
  PlantModel plant(scenario_for(spec, "XYZ"));
  const Eigen::VectorXd q = (Eigen::VectorXd(6) << 0.9, 1.1, -1.8, 0.1, -0.05, 0.2).finished();
  const Eigen::VectorXd phi_M_dot = (Eigen::VectorXd(3) << 0.5, -0.4, 0.7).finished();
  const Eigen::Vector3d phi_W_dot(3, -2, 1);
  Eigen::VectorXd q_dot(6);
  q_dot << phi_M_dot, attitude_rate_from_momentum(literal, ws_l, q.head(3), q.tail<3>(), phi_M_dot, phi_W_dot);
  // pose and twist from the physical model, so only the attitude rate is the literal one
  plant.set_state(plant_state(physical, ws_p, q, q_dot, Eigen::Vector3d::Zero(), phi_W_dot));
  const PlantSnapshot snap = plant.snapshot();
  const double rel = to_eigen(snap.angular_momentum_Nms).norm() / snap.max_body_angular_momentum_Nms;
  std::printf("thesis-literal (4.3) against the plant: relative angular momentum %.2e\n", rel);
  EXPECT_GT(rel, 1e-4);
}

}  // namespace
}  // namespace ffsr

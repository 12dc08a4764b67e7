// A small reference simulation of the Chapter 3 plant for the unit tests: NOT the product plant
// (that is the Simbody plant server; this is what the science core is checked against before
// it is wired there). One rigid body with J(t) and the J' term (3.8), quaternion kinematics
// (3.2), four wheels driven by the DC motors of deploying.hpp, the environment terms, fixed-step
// RK4, and a controller sampled every control period with its command held (zero-order hold).
#pragma once

#include <cmath>
#include <vector>

#include <Eigen/Dense>

#include "ffsr/deploying_control.hpp"
#include "ffsr/sliding_mode.hpp"

namespace ffsr::deploying::testing {

struct ReferencePlantOptions {
  DeployingSatelliteParams satellite;
  EnvironmentParams environment;
  ReactionWheelParams wheels;
  DcMotorParams motor;
  MagneticUnloadingParams unloading;
  bool gravity_gradient = true, aerodynamics = true, magnetic_unloading = true;
  double plant_step_s = 0.01;
  double control_period_s = 0.1;  // 10 Hz
  double duration_s = 600;
  Eigen::Vector3d initial_euler_rad = Eigen::Vector3d(5, 3, -5) * kDeg;  // seed L3477-3479
};

/// One run, sampled at the control instants.
struct ReferenceRun {
  std::vector<double> t;
  std::vector<Eigen::Vector3d> euler, omega_ob, dipole;
  std::vector<Eigen::Vector3d> disturbance;  // D = tau_g + tau_a + tau_u at the sample, N m
  std::vector<Vector4> torque_command, torque_actual, wheel_speed, energy;  // energy: cumulative |V I|, J
  std::vector<Eigen::Vector3d> inertial_momentum;  // (J w + h) in the inertial frame, N m s
  long saturated_steps = 0;                        // plant steps with any wheel at +-V_max
  double control_period = 0;

  /// Spec §9 [INTERP]: the first time after which every |Euler error| < band and stays.
  double settling_time(double band) const {
    double worst = t.front();
    for (int a = 0; a < 3; ++a) {
      std::vector<double> e(t.size());
      for (size_t k = 0; k < t.size(); ++k) e[k] = euler[k][a];
      worst = std::max(worst, smc::settling_time(t, e, band, control_period));
    }
    return worst;
  }
  /// Electrical energy of all four wheels at the end, J.
  double total_energy() const { return energy.back().sum(); }
  /// Sign changes of the commanded wheel torques per wheel per second over t >= from.
  double sign_change_rate(double from) const {
    long changes = 0;
    double t0 = -1;
    for (size_t k = 1; k < t.size(); ++k) {
      if (t[k] < from) continue;
      if (t0 < 0) t0 = t[k - 1];
      for (int w = 0; w < 4; ++w)
        if (torque_command[k][w] * torque_command[k - 1][w] < 0) ++changes;
    }
    return changes / (4.0 * (t.back() - t0));
  }
  /// Total variation of the commanded wheel torques per wheel per second over t >= from, N m/s.
  double torque_variation_rate(double from) const {
    double variation = 0, t0 = -1;
    for (size_t k = 1; k < t.size(); ++k) {
      if (t[k] < from) continue;
      if (t0 < 0) t0 = t[k - 1];
      variation += (torque_command[k] - torque_command[k - 1]).cwiseAbs().sum();
    }
    return variation / (4.0 * (t.back() - t0));
  }
  /// Largest |H(t) - H(0)| / |H(0)| of the inertial momentum.
  double momentum_drift() const {
    double worst = 0;
    for (const Eigen::Vector3d& H : inertial_momentum)
      worst = std::max(worst, (H - inertial_momentum.front()).norm() / inertial_momentum.front().norm());
    return worst;
  }
  double max_abs_euler_after(double from) const {
    double worst = 0;
    for (size_t k = 0; k < t.size(); ++k)
      if (t[k] >= from) worst = std::max(worst, euler[k].cwiseAbs().maxCoeff());
    return worst;
  }
};

/// Runs `controller` (reset first) on the reference plant.
inline ReferenceRun simulate(AttitudeController& controller, const ReferencePlantOptions& o) {
  const DeployingSatellite sat(o.satellite);
  const Matrix34 A_w = wheel_distribution_matrix(o.wheels.pyramid);
  const DcMotorDrive motor(o.motor);
  const MagneticUnloading unloading(o.unloading, o.wheels);
  const double J_w = o.wheels.spin_inertia_kgm2;
  const Eigen::Vector3d w_io = o.environment.orbit.orbit_rate_in_orbit_frame();

  // y = [q (4), omega (3, inertial, body axes), Omega (4)]
  using State = Eigen::Matrix<double, 11, 1>;
  Vector4 tau_wa = Vector4::Zero();
  Eigen::Vector3d dipole = Eigen::Vector3d::Zero();
  auto disturbance = [&](double t, const InertiaSample& J, const Eigen::Matrix3d& R_bo) {
    Eigen::Vector3d D = Eigen::Vector3d::Zero();
    if (o.gravity_gradient) D += gravity_gradient_torque(o.environment.orbit, R_bo, J.J);
    if (o.aerodynamics) D += aerodynamic_torque(o.environment, sat, J.angle, R_bo);
    if (o.magnetic_unloading) D += magnetorquer_torque(dipole, geomagnetic_field_body(o.environment, t, R_bo));
    return D;
  };
  auto derivative = [&](double t, const State& y) {
    const Vector4 q = y.head<4>();
    const Eigen::Vector3d w = y.segment<3>(4);
    const Vector4 Omega = y.tail<4>();
    const InertiaSample J = sat.inertia(t);
    const Eigen::Matrix3d R_bo = rotation_body_from_orbit(q);
    const Eigen::Vector3d w_ob = w - R_bo * w_io;
    const Eigen::Vector3d h = wheel_momentum_body(A_w, J_w, Omega);
    const Eigen::Vector3d D = disturbance(t, J, R_bo);
    // (3.8) with U = -A_w tau_wa - w x h; the wheels J_w Omega' = tau_wa (spec §3 item 4).
    const Eigen::Vector3d rhs = -A_w * tau_wa - w.cross(h) - J.J_dot * w - w.cross(J.J * w) + D;
    State dy;
    dy.head<4>() = quaternion_rate(q, w_ob);
    dy.segment<3>(4) = J.J.ldlt().solve(rhs);
    dy.tail<4>() = tau_wa / J_w;
    return dy;
  };

  State y;
  y.head<4>() = quaternion_from_euler_321(o.initial_euler_rad);
  y.segment<3>(4) = rotation_body_from_orbit(y.head<4>()) * w_io;  // omega_ob(0) = 0
  y.tail<4>().setZero();
  DcMotorState motors[4];
  Vector4 energy = Vector4::Zero(), tau_wc = Vector4::Zero();

  ReferenceRun run;
  run.control_period = o.control_period_s;
  controller.reset();
  const long steps = std::lround(o.duration_s / o.plant_step_s);
  const long per_control = std::max(1L, std::lround(o.control_period_s / o.plant_step_s));
  const double dt = o.plant_step_s;
  for (long k = 0; k <= steps; ++k) {
    const double t = k * dt;
    const Eigen::Matrix3d R_bo = rotation_body_from_orbit(y.head<4>());
    if (k % per_control == 0) {
      AttitudeMeasurement m;
      m.time_s = t;
      m.q = y.head<4>();
      m.omega_ob = y.segment<3>(4) - R_bo * w_io;
      m.wheel_speed = y.tail<4>();
      m.deploy_angle_rad = o.satellite.deploy.at(t).angle;
      AttitudeCommand cmd;
      controller.compute(m, cmd);
      tau_wc = cmd.wheel_torque;
      dipole = o.magnetic_unloading
                   ? unloading.dipole(m.wheel_speed, geomagnetic_field_body(o.environment, t, R_bo))
                   : Eigen::Vector3d::Zero();
      // The record at the control instant.
      const InertiaSample J = sat.inertia(t);
      const Eigen::Vector3d H_body = J.J * y.segment<3>(4) + wheel_momentum_body(A_w, J_w, m.wheel_speed);
      const Eigen::Matrix3d R_io = Eigen::AngleAxisd(-o.environment.orbit.orbit_rate_rad_s * t, Eigen::Vector3d::UnitY())
                                       .toRotationMatrix();
      run.t.push_back(t);
      run.euler.push_back(euler_321_from_rotation(R_bo));
      run.omega_ob.push_back(m.omega_ob);
      run.dipole.push_back(dipole);
      run.disturbance.push_back(disturbance(t, J, R_bo));
      run.torque_command.push_back(tau_wc);
      run.torque_actual.push_back(tau_wa);
      run.wheel_speed.push_back(m.wheel_speed);
      run.energy.push_back(energy);
      run.inertial_momentum.push_back(R_io * R_bo.transpose() * H_body);
    }
    if (k == steps) break;
    // The drives over the step at the step's start speed, their torque held over the step.
    bool saturated = false;
    for (int i = 0; i < 4; ++i) {
      const DcMotorOutput out = motor.step(motors[i], tau_wc[i], y[7 + i], dt);
      tau_wa[i] = out.torque_Nm;
      energy[i] += std::abs(out.power_W()) * dt;
      saturated = saturated || out.saturated;
    }
    run.saturated_steps += saturated ? 1 : 0;
    const State k1 = derivative(t, y);
    const State k2 = derivative(t + dt / 2, y + dt / 2 * k1);
    const State k3 = derivative(t + dt / 2, y + dt / 2 * k2);
    const State k4 = derivative(t + dt, y + dt * k3);
    y += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    y.head<4>().normalize();
  }
  return run;
}

}  // namespace ffsr::deploying::testing

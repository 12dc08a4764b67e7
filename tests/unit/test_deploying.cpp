// The Chapter 3 science core (deploying.hpp): J(t) against Table 3.1, the environment against
// closed forms, the wheels, the DC motor and its limits, the unloading law, the laws' algebra,
// and closed-loop runs of (a)-(e) on the reference plant of deploying_reference_sim.hpp.
#include "ffsr/deploying_control.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "deploying_reference_sim.hpp"

namespace ffsr::deploying {
namespace {

// ---------------------------------------------------------------------------------------
// The model
// ---------------------------------------------------------------------------------------

TEST(DeployingModel, InertiaExtremaMatchTable31) {
  const DeployingSatellite sat;
  double max_xx = 0, max_yy = 0, max_zz = 0, min_xz = 0, min_eig = 1e30, max_offdiag_y = 0, max_xz = -1e30;
  for (int k = 0; k <= 18000; ++k) {
    const Eigen::Matrix3d J = sat.inertia_at_angle(k * 0.01 * kDeg);
    max_xx = std::max(max_xx, J(0, 0));
    max_yy = std::max(max_yy, J(1, 1));
    max_zz = std::max(max_zz, J(2, 2));
    min_xz = std::min(min_xz, J(0, 2));
    max_xz = std::max(max_xz, J(0, 2));
    max_offdiag_y = std::max({max_offdiag_y, std::abs(J(0, 1)), std::abs(J(1, 2))});
    EXPECT_LT((J - J.transpose()).cwiseAbs().maxCoeff(), 1e-9);
    min_eig = std::min(min_eig, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(J).eigenvalues()[0]);
    // (3.42)'s structure: Jxx > |Jxz|, Jzz > |Jxz|.
    EXPECT_GT(J(0, 0), std::abs(J(0, 2)));
    EXPECT_GT(J(2, 2), std::abs(J(0, 2)));
  }
  const Eigen::Matrix3d T = table_3_1_inertia_bound();
  std::printf("J extrema: xx %.1f (%.4f %%) yy %.1f (%.4f %%) zz %.1f (%.4f %%) xz %.1f (%.4f %%), min eig %.0f\n", max_xx,
              100 * (max_xx / T(0, 0) - 1), max_yy, 100 * (max_yy / T(1, 1) - 1), max_zz, 100 * (max_zz / T(2, 2) - 1),
              min_xz, 100 * (min_xz / T(0, 2) - 1), min_eig);
  EXPECT_NEAR(max_xx / T(0, 0), 1, 1e-3);
  EXPECT_NEAR(max_yy / T(1, 1), 1, 1e-3);
  EXPECT_NEAR(max_zz / T(2, 2), 1, 1e-3);
  EXPECT_NEAR(min_xz / T(0, 2), 1, 1e-3);
  EXPECT_LE(max_xz, 1e-9);  // Jxz <= 0 throughout (seed L3154-3172)
  EXPECT_LT(max_offdiag_y, 1e-9);
  EXPECT_GT(min_eig, 1.5e4);
}

TEST(DeployingModel, InertiaAtTheSpecsTabulatedAngles) {
  const DeployingSatellite sat;
  // Spec §4.5 table (rounded to 1 kg m^2).
  const double table[5][5] = {{0, 19017, 21760, 15221, 0},
                              {45, 25472, 30324, 17329, -4071},
                              {90, 27860, 43242, 27860, -11198},
                              {135, 22083, 52947, 43341, -10629},
                              {180, 18103, 53754, 48128, 0}};
  for (const auto& row : table) {
    const Eigen::Matrix3d J = sat.inertia_at_angle(row[0] * kDeg);
    EXPECT_NEAR(J(0, 0), row[1], 1.0) << row[0];
    EXPECT_NEAR(J(1, 1), row[2], 1.0) << row[0];
    EXPECT_NEAR(J(2, 2), row[3], 1.0) << row[0];
    EXPECT_NEAR(J(0, 2), row[4], 1.0) << row[0];
  }
}

TEST(DeployingModel, PrintedNadirOpeningHasTheOppositeJxz) {
  DeployingSatelliteParams p;
  p.opening = OpeningSide::Nadir;
  const DeployingSatellite nadir(p), zenith;
  for (double deg : {30.0, 90.0, 111.0, 150.0}) {
    const Eigen::Matrix3d Jn = nadir.inertia_at_angle(deg * kDeg), Jz = zenith.inertia_at_angle(deg * kDeg);
    EXPECT_GT(Jn(0, 2), 0) << deg;
    EXPECT_NEAR(Jn(0, 2), -Jz(0, 2), 1e-9) << deg;
    EXPECT_NEAR((Jn.diagonal() - Jz.diagonal()).norm(), 0, 1e-9) << deg;
  }
}

TEST(DeployingModel, ProfileIsSmoothAndRestsAtBothEnds) {
  const DeployProfile d;
  EXPECT_EQ(d.at(-1).angle, 0);
  EXPECT_NEAR(d.at(0).angle, 0, 1e-15);
  EXPECT_NEAR(d.at(2000).angle, kPi / 2, 1e-12);
  EXPECT_NEAR(d.at(4000).angle, kPi, 1e-12);
  EXPECT_NEAR(d.at(5000).angle, kPi, 1e-12);
  for (double t : {0.0, 4000.0}) {
    EXPECT_NEAR(d.at(t).rate, 0, 1e-12);
    EXPECT_NEAR(d.at(t).acceleration, 0, 1e-12);
  }
  for (double t : {1.0, 700.0, 2000.0, 3333.0}) {
    const double e = 1e-3;
    EXPECT_NEAR(d.at(t).rate, (d.at(t + e).angle - d.at(t - e).angle) / (2 * e), 1e-9);
    EXPECT_NEAR(d.at(t).acceleration, (d.at(t + e).rate - d.at(t - e).rate) / (2 * e), 1e-11);
  }
}

TEST(DeployingModel, InertiaRatesMatchFiniteDifferences) {
  const DeployingSatellite sat;
  for (double t : {10.0, 900.0, 2000.0, 3100.0, 3990.0}) {
    const double e = 1e-2;
    const InertiaSample s = sat.inertia(t);
    const Eigen::Matrix3d fd1 = (sat.inertia(t + e).J - sat.inertia(t - e).J) / (2 * e);
    const Eigen::Matrix3d fd2 = (sat.inertia(t + e).J_dot - sat.inertia(t - e).J_dot) / (2 * e);
    EXPECT_LT((s.J_dot - fd1).cwiseAbs().maxCoeff(), 1e-6 * (1 + s.J_dot.cwiseAbs().maxCoeff())) << t;
    EXPECT_LT((s.J_ddot - fd2).cwiseAbs().maxCoeff(), 1e-6 * (1 + s.J_ddot.cwiseAbs().maxCoeff())) << t;
  }
  const InertiaRateBounds b = deployment_inertia_rate_bounds(sat);
  std::printf("J_d = %.2f kg m^2/s, J_dd = %.4f kg m^2/s^2\n", b.J_d, b.J_dd);
  EXPECT_GT(b.J_d, 0);
  EXPECT_GT(b.J_dd, 0);
}

TEST(DeployingModel, CentreOfMassMovesWithTheTrailingHalf) {
  const DeployingSatellite sat;
  const DeployingSatelliteParams& p = sat.params();
  // Stowed: B2 stacked on the zenith side; deployed: side by side along -X (spec §4).
  EXPECT_LT((sat.inertia(0).cm_from_reference_half - Eigen::Vector3d(0, 0, -p.height_m / 2)).norm(), 1e-12);
  EXPECT_LT((sat.inertia(4000).cm_from_reference_half - Eigen::Vector3d(-p.length_m / 2, 0, 0)).norm(), 1e-12);
  // (A.1) as printed (nadir side), away from its 90 deg singularity, equals the rotation form.
  DeployingSatelliteParams pn;
  pn.opening = OpeningSide::Nadir;
  const DeployingSatellite nadir(pn);
  const double a = p.length_m, b = p.height_m;
  for (double deg : {20.0, 60.0, 120.0, 170.0}) {
    const double d = deg * kDeg;
    const double x = -(a / 2 - (a / 2 - b / 2 * std::tan(d)) * std::cos(d));
    const double z = b / 2 + b / (2 * std::cos(d)) + (a / 2 - b / 2 * std::tan(d)) * std::sin(d);
    const Eigen::Vector3d r = nadir.trailing_half_offset(d);
    EXPECT_NEAR(r.x(), x, 1e-9) << deg;
    EXPECT_NEAR(r.z(), z, 1e-9) << deg;
  }
}

// ---------------------------------------------------------------------------------------
// Kinematics
// ---------------------------------------------------------------------------------------

TEST(DeployingKinematics, InitialErrorQuaternionAndEulerRoundTrip) {
  const Vector4 q0 = quaternion_from_euler_321(Eigen::Vector3d(5, 3, -5) * kDeg);
  // Spec §8 [DERIVED].
  EXPECT_NEAR(q0[0], 0.044704, 1e-6);
  EXPECT_NEAR(q0[1], 0.024225, 1e-6);
  EXPECT_NEAR(q0[2], -0.044704, 1e-6);
  EXPECT_NEAR(q0[3], 0.997706, 1e-6);
  const Eigen::Vector3d back = euler_321_from_rotation(rotation_body_from_orbit(q0)) / kDeg;
  EXPECT_LT((back - Eigen::Vector3d(5, 3, -5)).norm(), 1e-9);
  // R_x(phi) R_y(theta) R_z(psi), passive.
  const auto Rx = [](double a) {
    Eigen::Matrix3d R;
    R << 1, 0, 0, 0, std::cos(a), std::sin(a), 0, -std::sin(a), std::cos(a);
    return R;
  };
  const auto Ry = [](double a) {
    Eigen::Matrix3d R;
    R << std::cos(a), 0, -std::sin(a), 0, 1, 0, std::sin(a), 0, std::cos(a);
    return R;
  };
  const auto Rz = [](double a) {
    Eigen::Matrix3d R;
    R << std::cos(a), std::sin(a), 0, -std::sin(a), std::cos(a), 0, 0, 0, 1;
    return R;
  };
  const Eigen::Matrix3d R = Rx(5 * kDeg) * Ry(3 * kDeg) * Rz(-5 * kDeg);
  EXPECT_LT((rotation_body_from_orbit(q0) - R).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(DeployingKinematics, QuaternionRateGivesRdotEqualMinusSkewOmegaR) {
  const Vector4 q = quaternion_from_euler_321(Eigen::Vector3d(20, -35, 50) * kDeg);
  const Eigen::Vector3d w(0.01, -0.02, 0.015);
  const double e = 1e-6;
  const Vector4 qp = (q + e * quaternion_rate(q, w)).normalized(), qm = (q - e * quaternion_rate(q, w)).normalized();
  const Eigen::Matrix3d R_dot = (rotation_body_from_orbit(qp) - rotation_body_from_orbit(qm)) / (2 * e);
  Eigen::Matrix3d S;
  S << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  EXPECT_LT((R_dot + S * rotation_body_from_orbit(q)).cwiseAbs().maxCoeff(), 1e-8);
}

// ---------------------------------------------------------------------------------------
// Environment
// ---------------------------------------------------------------------------------------

TEST(DeployingEnvironment, GravityGradientVanishesForANadirPointingPrincipalBody) {
  const OrbitParams orbit;
  const Eigen::Matrix3d J = Eigen::Vector3d(2e4, 5e4, 4e4).asDiagonal();
  EXPECT_LT(gravity_gradient_torque(orbit, Eigen::Matrix3d::Identity(), J).norm(), 1e-15);
  // Also with the deployed J (Jxz = 0 at 180 deg).
  EXPECT_LT(gravity_gradient_torque(orbit, Eigen::Matrix3d::Identity(), DeployingSatellite().inertia(4000).J).norm(),
            1e-12);
}

TEST(DeployingEnvironment, GravityGradientMatchesThePointMassSumForATiltedBody) {
  // A cloud of point masses about its own CM: the exact tidal torque sum r x F, with F from
  // mu/|R + r|^3 and mu = omega_o^2 R^3, is 3 mu/R^3 u x (J u) to O(r/R).
  const OrbitParams orbit;
  const double R = orbit.radius_m(), mu = orbit.orbit_rate_rad_s * orbit.orbit_rate_rad_s * R * R * R;
  std::vector<Eigen::Vector3d> r = {{3, 1, -2}, {-2, 4, 1}, {1, -3, 3}, {-4, -1, -1}, {2, -1, -2}, {0, 2, 4}};
  std::vector<double> m = {300, 500, 200, 400, 350, 250};
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  double M = 0;
  for (size_t i = 0; i < r.size(); ++i) c += m[i] * r[i], M += m[i];
  c /= M;
  Eigen::Matrix3d J = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < r.size(); ++i) {
    r[i] -= c;
    J += m[i] * (r[i].squaredNorm() * Eigen::Matrix3d::Identity() - r[i] * r[i].transpose());
  }
  const Eigen::Matrix3d R_bo = rotation_body_from_orbit(quaternion_from_euler_321(Eigen::Vector3d(12, -25, 40) * kDeg));
  const Eigen::Vector3d Rc = R_bo * Eigen::Vector3d(0, 0, -R);  // Earth centre to CM is -nadir
  Eigen::Vector3d tidal = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < r.size(); ++i) {
    const Eigen::Vector3d p = Rc + r[i];
    tidal += r[i].cross(-mu * m[i] * p / std::pow(p.norm(), 3));
  }
  const Eigen::Vector3d tau = gravity_gradient_torque(orbit, R_bo, J);
  const Eigen::Vector3d o3 = R_bo * Eigen::Vector3d::UnitZ();
  EXPECT_LT((tau - 3 * mu / (R * R * R) * o3.cross(J * o3)).norm(), 1e-15);
  EXPECT_LT((tau - tidal).norm(), 1e-5 * tau.norm()) << tau.transpose() << " vs " << tidal.transpose();
  EXPECT_GT(tau.norm(), 1e-4);
}

TEST(DeployingEnvironment, AerodynamicTorqueFollowsAppendixA) {
  const DeployingSatellite sat;
  const EnvironmentParams env;
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  // Stowed and nadir pointing: two equal +X faces symmetric about the CM.
  EXPECT_LT(aerodynamic_torque(env, sat, 0, I).norm(), 1e-15);
  // (A.6)-(A.7) as printed (rho2 with (a/2) sin delta), mirrored to the zenith side, for
  // delta < 90 deg where every listed face is windward.
  const DeployingSatelliteParams& p = sat.params();
  const double a = p.length_m, b = p.height_m, l = p.width_m;
  const double pressure = env.atmospheric_density_kg_m3 * std::pow(env.orbit.orbital_speed_m_s(), 2);
  for (double deg : {30.0, 60.0, 85.0, 120.0, 170.0}) {
    const double d = deg * kDeg, c = std::cos(d), s = std::sin(d);
    DeployingSatelliteParams pn = p;
    pn.opening = OpeningSide::Nadir;
    const Eigen::Vector3d r = DeployingSatellite(pn).trailing_half_offset(d);
    const double x = r.x(), z = r.z();
    const Eigen::Vector3d rho1(a / 2 - x / 2, 0, -z / 2), rho2(x / 2 + a / 2 * c, 0, z / 2 + a / 2 * s),
        rho3(x / 2 + b / 2 * s, 0, z / 2 - b / 2 * c);
    const double w2 = std::max(0.0, c);  // the clamp past 90 deg
    const double area = b * l + b * l * w2 + a * l * s;
    const Eigen::Vector3d Cpa = (b * l * rho1 + b * l * w2 * rho2 + a * l * s * rho3) / area;  // (A.7)
    const Eigen::Vector3d Fa = -pressure * area * Eigen::Vector3d::UnitX();                   // (A.6)
    // The zenith geometry is the mirror M = diag(1, 1, -1) of the printed one, and F = M F here:
    // (M r) x (M F) = det(M) M (r x F) = -M tau.
    const Eigen::Vector3d expected = -(Eigen::Vector3d(1, 1, -1).asDiagonal() * Cpa.cross(Fa));
    EXPECT_LT((aerodynamic_torque(env, sat, d, I) - expected).norm(), 1e-12 * (1 + expected.norm())) << deg;
  }
  // Small next to the secular gravity-gradient pitch torque (3 w_o^2 |Jxz| ~ 0.045 N m, spec §5.2).
  const double peak = aerodynamic_torque(env, sat, 90 * kDeg, I).norm();
  std::printf("aerodynamic torque at 90 deg: %.3e N m\n", peak);
  EXPECT_GT(peak, 1e-4);
  EXPECT_LT(peak, 0.1 * 3 * std::pow(env.orbit.orbit_rate_rad_s, 2) * 1.2477e4);
}

TEST(DeployingEnvironment, GeomagneticFieldMagnitudeAtEquatorAndPole) {
  const EnvironmentParams env;
  const double w = env.orbit.orbit_rate_rad_s;
  // t_o = 0: the ascending node (equator); a quarter orbit later: the highest latitude (83 deg).
  const double equator = geomagnetic_field_orbit(env, 0).norm();
  const double pole = geomagnetic_field_orbit(env, kPi / 2 / w).norm();
  std::printf("|B| equator %.3e T, near pole %.3e T\n", equator, pole);
  EXPECT_NEAR(equator, 2.46e-5, 0.02 * 2.46e-5);
  EXPECT_NEAR(pole, 4.89e-5, 0.02 * 4.89e-5);
  const Eigen::Matrix3d R_bo = rotation_body_from_orbit(quaternion_from_euler_321(Eigen::Vector3d(5, 3, -5) * kDeg));
  EXPECT_NEAR(geomagnetic_field_body(env, 100, R_bo).norm(), geomagnetic_field_orbit(env, 100).norm(), 1e-18);
}

// ---------------------------------------------------------------------------------------
// Actuators
// ---------------------------------------------------------------------------------------

TEST(DeployingActuators, PyramidAndItsPseudoInverse) {
  const Matrix34 A = wheel_distribution_matrix({});
  const Matrix43 P = wheel_pseudo_inverse(A);
  EXPECT_LT((A * P - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(A.col(i).norm(), 1, 1e-12);
  Matrix43 closed;  // spec §5.4 [DERIVED], for beta = acos(1/sqrt 3)
  closed << 1, 1, 1, -1, 1, 1, -1, -1, 1, 1, -1, 1;
  closed *= std::sqrt(3.0) / 4;
  EXPECT_LT((P - closed).cwiseAbs().maxCoeff(), 2e-4);  // 54.74 deg is 7e-5 off acos(1/sqrt 3)
  const double box = deliverable_body_torque_box(P, DcMotorParams{}.stall_torque_Nm());
  EXPECT_NEAR(box, 0.286 * 4 / (3 * std::sqrt(3.0)), 1e-3);
}

TEST(DeployingActuators, MotorLimitsAreTable32s) {
  const DcMotorParams p;
  EXPECT_NEAR(p.stall_torque_Nm(), 0.2862, 1e-4);
  EXPECT_NEAR(p.no_load_speed_rad_s(), 387.1, 0.1);
  const DcMotorDrive motor(p);
  // A command above stall at rest: V at the limit, torque = stall.
  DcMotorState x;
  DcMotorOutput y;
  for (int k = 0; k < 100; ++k) y = motor.step(x, 1.0, 0.0, 1e-3);
  EXPECT_TRUE(y.saturated);
  EXPECT_NEAR(y.voltage_V, 12, 1e-12);
  EXPECT_NEAR(y.torque_Nm, p.stall_torque_Nm(), 1e-9);
  // Inside the envelope: the loop tracks the command exactly (integral action), unsaturated.
  for (int k = 0; k < 100; ++k) y = motor.step(x, 0.1, 150.0, 1e-2);
  EXPECT_FALSE(y.saturated);
  EXPECT_NEAR(y.torque_Nm, 0.1, 1e-9);
  EXPECT_NEAR(y.voltage_V, p.resistance_ohm * 0.1 / p.torque_constant_Nm_A + p.velocity_constant_V_s * 150, 1e-6);
  // Past it: the torque the back-EMF leaves.
  for (int k = 0; k < 100; ++k) y = motor.step(x, 0.25, 200.0, 1e-2);
  EXPECT_TRUE(y.saturated);
  EXPECT_NEAR(y.torque_Nm, motor.max_torque(200.0), 1e-9);
}

TEST(DeployingActuators, CurrentLoopHasItsBandwidthAndBackwardEulerAgreesWithFineRk4) {
  const DcMotorDrive motor;
  // Fine RK4 of the ODE: at rest (no back-EMF to reject) the pole-zero cancelled loop is first
  // order, a 0.05 N m step reaches 63 % in 1/(2 pi f_c) = 0.16 ms.
  DcMotorState x;
  const double h = 1e-7, cmd = 0.05, speed = 0;
  double t63 = -1;
  for (int k = 0; k < 50000; ++k) {
    const auto add = [](const DcMotorState& a, const DcMotorState& d, double s) {
      return DcMotorState{a.current_A + s * d.current_A, a.integrator_Nms + s * d.integrator_Nms};
    };
    const DcMotorState k1 = motor.derivative(x, cmd, speed), k2 = motor.derivative(add(x, k1, h / 2), cmd, speed),
                       k3 = motor.derivative(add(x, k2, h / 2), cmd, speed), k4 = motor.derivative(add(x, k3, h), cmd, speed);
    x.current_A += h / 6 * (k1.current_A + 2 * k2.current_A + 2 * k3.current_A + k4.current_A);
    x.integrator_Nms += h / 6 * (k1.integrator_Nms + 2 * k2.integrator_Nms + 2 * k3.integrator_Nms + k4.integrator_Nms);
    if (t63 < 0 && motor.output(x, cmd, speed).torque_Nm >= 0.632 * cmd) t63 = (k + 1) * h;
  }
  std::printf("current loop: 63 %% rise in %.3f ms\n", t63 * 1e3);
  EXPECT_NEAR(t63, 1 / (2 * kPi * 1000), 2e-6);
  EXPECT_NEAR(motor.output(x, cmd, speed).torque_Nm, cmd, 1e-9);
  // Backward Euler over the same 5 ms with steps 50x the loop's time constant lands on the same
  // state (the quasi-static one), and so does a single plant step.
  for (double dt : {1e-4, 5e-3}) {
    DcMotorState be;
    DcMotorOutput y;
    for (int k = 0; k < std::lround(5e-3 / dt); ++k) y = motor.step(be, cmd, speed, dt);
    EXPECT_NEAR(y.torque_Nm, cmd, 1e-5) << dt;
    EXPECT_NEAR(y.voltage_V, motor.output(x, cmd, speed).voltage_V, 1e-3) << dt;
  }
}

TEST(DeployingActuators, BackEmfSpeedLimitEmergesFromTheDrive) {
  // A wheel (J_w = 0.1) driven at a command far above stall: it accelerates along
  // k_mt (V_max - k_me Omega)/R towards V_max/k_me and never passes it.
  const DcMotorDrive motor;
  const double J_w = 0.1, dt = 0.01;
  DcMotorState x;
  double speed = 0;
  for (int k = 0; k < 200000; ++k) speed += motor.step(x, 1.0, speed, dt).torque_Nm / J_w * dt;
  const double limit = DcMotorParams{}.no_load_speed_rad_s();
  std::printf("speed after 2000 s at full command: %.2f rad/s (limit %.2f)\n", speed, limit);
  EXPECT_LT(speed, limit);
  EXPECT_GT(speed, 0.999 * limit);
  // Without anti-windup the ACR integrator grows without bound while saturated; with it, it is frozen.
  DcMotorParams no_aw;
  no_aw.acr_anti_windup = false;
  DcMotorState wound, held;
  for (int k = 0; k < 1000; ++k) {
    DcMotorDrive(no_aw).step(wound, 1.0, 0.0, dt);
    motor.step(held, 1.0, 0.0, dt);
  }
  EXPECT_GT(wound.integrator_Nms, 1000 * held.integrator_Nms);
}

TEST(DeployingActuators, UnloadingDipoleIsPerpendicularAndGivesTheProjectedLaw) {
  MagneticUnloadingParams p;
  const ReactionWheelParams wheels;
  const MagneticUnloading law(p, wheels);
  const Vector4 speed(120, -40, 75, 10);
  const Eigen::Vector3d B(2e-5, -1e-5, 3.5e-5);
  const Eigen::Vector3d M = law.dipole(speed, B), dH = law.excess_momentum(speed);
  EXPECT_NEAR(M.dot(B), 0, 1e-12 * M.norm() * B.norm());
  // (3.17): tau_u = -(K_M/|B|^2) [|B|^2 dH - B (B.dH)].
  const Eigen::Vector3d expected = -p.gain / B.squaredNorm() * (B.squaredNorm() * dH - B * B.dot(dH));
  EXPECT_LT((magnetorquer_torque(M, B) - expected).norm(), 1e-12 * expected.norm());
  EXPECT_LT((dH - wheel_distribution_matrix({}) * (0.1 * speed)).norm(), 1e-12);
  // The limit scales the whole dipole.
  p.dipole_limit_A_m2 = 0.5 * M.cwiseAbs().maxCoeff();
  const Eigen::Vector3d Ml = MagneticUnloading(p, wheels).dipole(speed, B);
  EXPECT_NEAR(Ml.cwiseAbs().maxCoeff(), p.dipole_limit_A_m2, 1e-12);
  EXPECT_LT((Ml - 0.5 * M).norm(), 1e-12 * M.norm());
}

// ---------------------------------------------------------------------------------------
// The laws' algebra
// ---------------------------------------------------------------------------------------

AttitudeMeasurement at(double t, const Eigen::Vector3d& euler_deg, const Eigen::Vector3d& omega_ob) {
  AttitudeMeasurement m;
  m.time_s = t;
  m.q = quaternion_from_euler_321(euler_deg * kDeg);
  m.omega_ob = omega_ob;
  m.deploy_angle_rad = DeployProfile{}.at(t).angle;
  return m;
}

TEST(DeployingControllers, PrintedSqc2sGainIsARelayAndTheMarginReadingIsContinuous) {
  const AttitudeControlParams common;
  Sqc2sParams printed;
  printed.gain = Sqc2sGain::Printed;
  Sqc2s relay(common, printed), margin(common, Sqc2sParams{});
  // Straddle s_x = 0 from both sides: the printed law jumps by >= 2 ||Psi||, the margin law does not.
  for (double sign : {1.0, -1.0}) {
    AttitudeCommand a, b;
    const AttitudeMeasurement m = at(0, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(sign * 1e-9, 0, 0));
    relay.reset();
    margin.reset();
    relay.compute(m, a);
    margin.compute(m, b);
    EXPECT_NEAR(a.body_torque_demand.x(), -sign * a.bound, 0.01 * a.bound);
    EXPECT_LT(std::abs(b.body_torque_demand.x()), 1e-3 * b.bound);
  }
}

TEST(DeployingControllers, TwistingIntegratorStopsAtTheDeliverableBox) {
  AttitudeControlParams common;
  TwistingSmc clamped(common, TwistingParams{});
  TwistingParams none;
  none.anti_windup = TwistingAntiWindup::None;
  TwistingSmc wound(common, none);
  AttitudeCommand c;
  // A constant error: v keeps one sign.
  for (int k = 0; k < 2000; ++k) {
    const AttitudeMeasurement m = at(0.1 * k, Eigen::Vector3d(5, 3, -5), Eigen::Vector3d::Zero());
    clamped.compute(m, c);
    wound.compute(m, c);
  }
  EXPECT_NEAR(clamped.integrator_limit(), 0.2203, 1e-3);
  EXPECT_NEAR(clamped.integrator().cwiseAbs().maxCoeff(), clamped.integrator_limit(), 1e-12);
  EXPECT_GT(wound.integrator().cwiseAbs().maxCoeff(), 10 * clamped.integrator_limit());
}

TEST(DeployingControllers, TimeVaryingInertiaBoundHasItsSurplusOnlyDuringTheDeployment) {
  TwistingParams tv;
  tv.inertia = TwistingInertia::TimeVarying;
  const TwistingSmc c(AttitudeControlParams{}, tv);
  const DeployingSatellite sat;
  for (double t : {0.0, 4000.0, 5000.0})
    EXPECT_LT((c.inertia_estimate(t, sat.inertia(t).angle) - sat.inertia(t).J).norm(), 1e-9) << t;
  const Eigen::Matrix3d mid = c.inertia_estimate(2000, sat.inertia(2000).angle), J = sat.inertia(2000).J;
  EXPECT_GT(mid(1, 1), J(1, 1));
  EXPECT_LT(mid(0, 2), J(0, 2));  // the surplus grows |Jxz|
}

// ---------------------------------------------------------------------------------------
// Closed loop on the reference plant
// ---------------------------------------------------------------------------------------

using testing::ReferencePlantOptions;
using testing::ReferenceRun;
using testing::simulate;

/// The figures of merit of one run, printed for the record (docs/results-chapter3.md).
struct Merits {
  double settle = 0;     // s, all |Euler errors| < 0.1 deg from then on (spec §9)
  double energy = 0;     // J, electrical, four wheels
  double sign_changes = 0;  // per wheel per second, second half of the run
  double variation = 0;  // total variation of tau_wc per wheel per second, second half, N m/s
  double late_error_deg = 0;  // max |Euler error| over the last 100 s
  double peak_H = 0, peak_M = 0;  // max |H_i| (N m s), max |M_i| (A m^2)
  double saturated = 0;  // fraction of plant steps with a wheel at +-12 V
};

Merits merits(const char* name, const ReferenceRun& r, double J_w, double plant_step = 0.01) {
  Merits m;
  m.settle = r.settling_time(0.1 * kDeg);
  m.energy = r.total_energy();
  m.sign_changes = r.sign_change_rate(r.t.back() / 2);
  m.variation = r.torque_variation_rate(r.t.back() / 2);
  m.late_error_deg = r.max_abs_euler_after(r.t.back() - 100) / kDeg;
  for (size_t k = 0; k < r.t.size(); ++k) {
    m.peak_H = std::max(m.peak_H, J_w * r.wheel_speed[k].cwiseAbs().maxCoeff());
    m.peak_M = std::max(m.peak_M, r.dipole[k].cwiseAbs().maxCoeff());
  }
  m.saturated = r.saturated_steps * plant_step / r.t.back();
  std::printf("%-22s settle %7.1f s  energy %9.0f J  sign changes %6.3f /s  TV %.2e N m/s  late |err| %.4f deg  "
              "peak |H_i| %5.2f N m s  peak |M_i| %4.0f A m^2  saturated %4.1f %%\n",
              name, m.settle, m.energy, m.sign_changes, m.variation, m.late_error_deg, m.peak_H, m.peak_M,
              100 * m.saturated);
  return m;
}

constexpr double kSmallDeltaBar = 0.005, kLargeDeltaBar = 5.0;  // N m (docs/results-chapter3.md, Decisions)

/// The laws of runs (a)-(e) of §3.6 (seed L3551-3565) with the decided defaults.
struct Section36Laws {
  const AttitudeControlParams common;
  ConventionalSmc a{common};
  TwistingSmc b{common, TwistingParams{}};
  TwistingSmc c{common, [] {
                  TwistingParams p;
                  p.inertia = TwistingInertia::TimeVarying;
                  return p;
                }()};
  Sqc2s d{common, sqc2s(kSmallDeltaBar)};
  Sqc2s e{common, sqc2s(kLargeDeltaBar)};
  AttitudeController* law[5] = {&a, &b, &c, &d, &e};
  static constexpr const char* kName[5] = {"(a) SMC", "(b) CIMSMC", "(c) TVIMSMC", "(d) SQC2S dbar 0.005",
                                           "(e) SQC2S dbar 5"};
  static Sqc2sParams sqc2s(double delta_bar) {
    Sqc2sParams p;
    p.delta_bar.setConstant(delta_bar);
    return p;
  }
};

/// The five runs from [5, 3, -5] deg, 600 s of the deployment at 10 Hz, computed once for the suite.
class DeployingClosedLoop : public ::testing::Test {
 public:
  static constexpr double kHorizon = 600;
  struct Runs {
    Merits smc, cimsmc, tvimsmc, sqc_small, sqc_large;
  };

 protected:
  static const Runs& runs() {
    static const Runs r = [] {
      ReferencePlantOptions o;
      o.duration_s = kHorizon;
      Section36Laws laws;
      Merits m[5];
      for (int i = 0; i < 5; ++i) m[i] = merits(Section36Laws::kName[i], simulate(*laws.law[i], o), 0.1);
      return Runs{m[0], m[1], m[2], m[3], m[4]};
    }();
    return r;
  }
};

TEST_F(DeployingClosedLoop, SmcAndCimsmcBothReachSteadyState) {  // R2
  EXPECT_LT(runs().smc.settle, kHorizon - 100);
  EXPECT_LT(runs().cimsmc.settle, kHorizon - 100);
  EXPECT_LT(runs().smc.late_error_deg, 0.01);
  EXPECT_LT(runs().cimsmc.late_error_deg, 0.01);
}

TEST_F(DeployingClosedLoop, SmcChattersAndCimsmcIsSmooth) {  // R3
  EXPECT_GT(runs().smc.sign_changes, 2 * runs().cimsmc.sign_changes);
  EXPECT_GT(runs().smc.sign_changes, 9.0);  // a sign change nearly every 0.1 s sample
  EXPECT_GT(runs().smc.variation, 20 * runs().cimsmc.variation);
}

TEST_F(DeployingClosedLoop, SmcUsesMuchMoreEnergy) {  // R4
  EXPECT_GT(runs().smc.energy, 2 * runs().cimsmc.energy);
}

TEST_F(DeployingClosedLoop, CimsmcAndTvimsmcDoNotDifferSignificantly) {  // R5
  EXPECT_NEAR(runs().tvimsmc.settle / runs().cimsmc.settle, 1, 0.1);
  EXPECT_NEAR(runs().tvimsmc.energy / runs().cimsmc.energy, 1, 0.1);
  EXPECT_LT(runs().tvimsmc.late_error_deg, 0.01);
}

TEST_F(DeployingClosedLoop, SmallerDeltaBarSqc2sIsSmoothButSlowerThanCimsmcAtComparableEnergy) {  // R7, R10
  EXPECT_GT(runs().sqc_small.settle, runs().cimsmc.settle);
  EXPECT_LT(runs().sqc_small.sign_changes, 0.01 * runs().smc.sign_changes);
  EXPECT_LT(runs().sqc_small.variation, runs().cimsmc.variation);
  EXPECT_NEAR(runs().sqc_small.energy / runs().cimsmc.energy, 1, 0.25);
}

TEST_F(DeployingClosedLoop, LargerDeltaBarSqc2sIsFasterButChattersAndUsesMoreEnergy) {  // R8, R11
  EXPECT_LT(runs().sqc_large.settle, runs().sqc_small.settle);
  EXPECT_LE(runs().sqc_large.settle, 1.1 * runs().cimsmc.settle);
  EXPECT_GT(runs().sqc_large.sign_changes, 100 * runs().sqc_small.sign_changes);
  EXPECT_GT(runs().sqc_large.sign_changes, 2 * runs().cimsmc.sign_changes);
  EXPECT_GT(runs().sqc_large.energy, 1.2 * runs().cimsmc.energy);
}

TEST_F(DeployingClosedLoop, WheelMomentumStaysWithinThirtyNms) {  // R1, the momentum half
  for (const Merits* m : {&runs().smc, &runs().cimsmc, &runs().tvimsmc, &runs().sqc_small, &runs().sqc_large})
    EXPECT_LE(m->peak_H, 30);
}

TEST(DeployingClosedLoopVariants, TwistingWindsUpWithoutTheClampAndDeltaFBarelyMatters) {  // §13.1, R9
  ReferencePlantOptions o;
  o.duration_s = DeployingClosedLoop::kHorizon;
  const AttitudeControlParams common;
  TwistingParams none;
  none.anti_windup = TwistingAntiWindup::None;
  TwistingSmc wound(common, none);
  const Merits w = merits("CIMSMC no anti-windup", simulate(wound, o), 0.1);
  EXPECT_EQ(w.settle, std::numeric_limits<double>::infinity());
  EXPECT_GT(w.late_error_deg, 1.0);
  EXPECT_GT(w.saturated, 0.9);
  double settle[2];
  const double delta_f[2] = {0.001, 0.1};
  for (int i = 0; i < 2; ++i) {
    TwistingParams p;
    p.delta_f.setConstant(delta_f[i]);
    TwistingSmc c(common, p);
    settle[i] = merits(i == 0 ? "CIMSMC delta_f 0.001" : "CIMSMC delta_f 0.1", simulate(c, o), 0.1).settle;
  }
  EXPECT_NEAR(settle[0] / settle[1], 1, 0.1);
}

TEST_F(DeployingClosedLoop, PrintedSqc2sGainChattersLikeSmcWhateverDeltaBar) {  // §13.2
  ReferencePlantOptions o;
  o.duration_s = kHorizon;
  const AttitudeControlParams common;
  for (double delta_bar : {kSmallDeltaBar, 0.2}) {
    Sqc2sParams p;
    p.gain = Sqc2sGain::Printed;
    p.delta_bar.setConstant(delta_bar);
    Sqc2s c(common, p);
    const Merits m = merits(delta_bar < 0.1 ? "SQC2S (3.48) dbar 0.005" : "SQC2S (3.48) dbar 0.2", simulate(c, o), 0.1);
    EXPECT_GT(m.sign_changes, 0.9 * runs().smc.sign_changes);
    EXPECT_NEAR(m.energy / runs().smc.energy, 1, 0.1);
  }
}

TEST(DeployingClosedLoopVariants, LiteralMotorInertiaSpeedSaturatesTheWheels) {  // §11.1, §13.4
  ReferencePlantOptions o;
  o.duration_s = DeployingClosedLoop::kHorizon;
  o.wheels.spin_inertia_kgm2 = DcMotorParams{}.inertia_kgm2;
  AttitudeControlParams common;
  common.wheels = o.wheels;
  TwistingSmc c(common, TwistingParams{});
  const Merits m = merits("CIMSMC J_w = J_m", simulate(c, o), o.wheels.spin_inertia_kgm2);
  const double cap = o.wheels.spin_inertia_kgm2 * DcMotorParams{}.no_load_speed_rad_s();  // 1.42 N m s
  EXPECT_LE(m.peak_H, cap);
  EXPECT_GT(m.peak_H, 0.99 * cap);
  EXPECT_EQ(m.settle, std::numeric_limits<double>::infinity());
}

TEST(DeployingClosedLoopVariants, BodyAndWheelMomentumIsConservedOverTheDeployment) {
  // No environment and no magnetorquers: the inertial J w + A_w h is constant while J(t) deploys
  // 0 -> 180 deg and CIMSMC slews the body with the wheels.
  ReferencePlantOptions o;
  o.duration_s = 4000;
  o.gravity_gradient = o.aerodynamics = o.magnetic_unloading = false;
  TwistingSmc c(AttitudeControlParams{}, TwistingParams{});
  const ReferenceRun r = simulate(c, o);
  const double drift = r.momentum_drift();
  double peak_h = 0;
  for (const Vector4& w : r.wheel_speed) peak_h = std::max(peak_h, 0.1 * w.cwiseAbs().maxCoeff());
  std::printf("momentum |H| = %.4f N m s, largest relative drift over 4000 s: %.2e (peak wheel |H_i| %.2f N m s)\n",
              r.inertial_momentum.front().norm(), drift, peak_h);
  EXPECT_LT(drift, 1e-8);
  EXPECT_GT(peak_h, 1.0);  // the wheels did exchange momentum with the body
}

// The whole 0-4000 s deployment of (a)-(e), for docs/results-chapter3.md (about 15 s; run with
// --gtest_also_run_disabled_tests): R1 over the whole run and after the slew, the disturbance
// the bounds of AttitudeControlParams must cover.
TEST(DeployingClosedLoopVariants, DISABLED_FullDeploymentForTheRecord) {
  ReferencePlantOptions o;
  o.duration_s = 4000;
  Section36Laws laws;
  for (int i = 0; i < 5; ++i) {
    const ReferenceRun r = simulate(*laws.law[i], o);
    merits(Section36Laws::kName[i], r, 0.1);
    double H = 0, M = 0, D = 0, D_rate = 0;
    for (size_t k = 0; k < r.t.size(); ++k) {
      D = std::max(D, r.disturbance[k].norm());
      if (k > 0) D_rate = std::max(D_rate, (r.disturbance[k] - r.disturbance[k - 1]).norm() / (r.t[k] - r.t[k - 1]));
      if (r.t[k] < 500) continue;
      H = std::max(H, 0.1 * r.wheel_speed[k].cwiseAbs().maxCoeff());
      M = std::max(M, r.dipole[k].cwiseAbs().maxCoeff());
    }
    std::printf("    t >= 500 s: peak |H_i| %.2f N m s, peak |M_i| %.0f A m^2, max |err| %.4f deg; "
                "whole run: max |D| %.4f N m, max |D'| %.2e N m/s\n",
                H, M, r.max_abs_euler_after(500) / kDeg, D, D_rate);
  }
}

// The sweeps behind the decisions on the clamp (spec §13.1) and on dbar (§13.2), 600 s each, and
// CIMSMC and SMC at 100 Hz (§13.8), for docs/results-chapter3.md (--gtest_also_run_disabled_tests).
TEST(DeployingClosedLoopVariants, DISABLED_SweepsForTheRecord) {
  ReferencePlantOptions o;
  o.duration_s = DeployingClosedLoop::kHorizon;
  const AttitudeControlParams common;
  char name[64];
  for (double limit : {0.1, 0.3, 0.45, 0.66}) {
    TwistingParams p;
    p.integrator_limit_Nm = limit;
    TwistingSmc c(common, p);
    std::snprintf(name, sizeof name, "CIMSMC clamp %.2f N m", limit);
    merits(name, simulate(c, o), 0.1);
  }
  for (double delta_bar : {0.02, 0.2, 1.0, 20.0, 100.0}) {
    Sqc2s c(common, Section36Laws::sqc2s(delta_bar));
    std::snprintf(name, sizeof name, "SQC2S dbar %g", delta_bar);
    merits(name, simulate(c, o), 0.1);
  }
  o.control_period_s = 0.01;
  Section36Laws laws;
  merits("(a) SMC at 100 Hz", simulate(laws.a, o), 0.1);
  merits("(b) CIMSMC at 100 Hz", simulate(laws.b, o), 0.1);
  merits("(e) SQC2S at 100 Hz", simulate(laws.e, o), 0.1);
}

}  // namespace
}  // namespace ffsr::deploying

// The scenario-described spacecraft of Chapter 3 in the plant: the clamshell as two bodies on a
// prescribed hinge, four DC-motor wheels, magnetorquers and the orbit environment; checked
// against the science core's independent formulas (ffsr/deploying.hpp: J(t), the CM shift,
// gravity gradient, App. A's aerodynamics, the dipole field, the motor) and against physics
// (momentum conserved with no external torque, energy changed only by the hinge's work), and
// the thesis's one-body form beside the multibody.
#include <gtest/gtest.h>

#include <cmath>

#include "environment.hpp"
#include "ffsr/deploying.hpp"
#include "ffsr/scenario.hpp"
#include "plant_model.hpp"

namespace {

using ffsr::deploying::kDeg;
namespace dp = ffsr::deploying;

ffsr::Vec3 arr(const Eigen::Vector3d& v) { return {v[0], v[1], v[2]}; }
Eigen::Vector3d eig(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }

/// The clamshell of the science core's defaults (spec 03 §4.5, the mirrored opening) as a
/// scenario: B1 the base, B2 on a hinge about +Y at B1's zenith-side edge.
ffsr::Scenario clamshell(bool environment, bool motors) {
  const dp::DeployingSatelliteParams p;
  const double a = p.length_m, b = p.height_m, l = p.width_m;
  ffsr::Scenario s;
  s.name = "clamshell";
  s.dt_s = 0.1;
  s.max_time_s = 4000;
  s.robot.base.mass_kg = p.reference_half_mass_kg;
  s.robot.base.inertia_kgm2 = arr(p.reference_half_inertia_kgm2);
  s.robot.base.faces = {{{a / 2, 0, 0}, {1, 0, 0}, b * l}};
  ffsr::AppendageSpec h;
  h.name = "trailing_half";
  h.mass_kg = p.trailing_half_mass_kg;
  h.inertia_kgm2 = arr(p.trailing_half_inertia_kgm2);
  h.hinge_from_base_com_m = {-a / 2, 0, -b / 2};
  h.hinge_axis = {0, 1, 0};
  h.com_from_hinge_m = {a / 2, 0, -b / 2};
  h.profile.duration_s = p.deploy.duration_s;
  h.profile.final_angle_rad = p.deploy.final_angle_rad;
  // B2's own faces (App. A.3): its +X face and its inner face (+Z, against B1 when stowed).
  h.faces = {{{a / 2, 0, 0}, {1, 0, 0}, b * l}, {{0, 0, b / 2}, {0, 0, 1}, a * l}};
  s.robot.appendages.push_back(h);
  const dp::Matrix34 A = dp::wheel_distribution_matrix({});
  for (int k = 0; k < 4; ++k) {
    ffsr::WheelSpec w;
    w.axis = arr(A.col(k));
    w.spin_inertia_kgm2 = 0.1;
    w.transverse_inertia_kgm2 = 0.05;
    if (motors) w.motor = ffsr::DcMotorSpec{};
    s.robot.wheels.push_back(w);
  }
  s.robot.magnetorquers = ffsr::MagnetorquerSpec{};
  if (environment) {
    s.environment.orbit = ffsr::OrbitSpec{};
    s.environment.gravity_gradient = s.environment.aerodynamics = s.environment.magnetic_field = true;
  }
  s.initial.attitude_reference = environment ? "orbit" : "inertial";
  s.initial.euler_sequence = "ZYX";
  s.initial.base_attitude_rad = {5 * kDeg, 3 * kDeg, -5 * kDeg};
  s.initial.zero_total_momentum = false;
  s.initial.wheel_speeds_rad_s.assign(4, 0.0);
  s.plant.accuracy = 1e-10;
  return s;
}

/// The wheels' own inertia about the base CM, which the science core's J(t) leaves out.
Eigen::Matrix3d wheel_inertia() {
  const dp::Matrix34 A = dp::wheel_distribution_matrix({});
  Eigen::Matrix3d I = Eigen::Matrix3d::Zero();
  for (int k = 0; k < 4; ++k) I += 0.05 * (Eigen::Matrix3d::Identity() - A.col(k) * A.col(k).transpose()) + 0.1 * A.col(k) * A.col(k).transpose();
  return I;
}

Eigen::Matrix3d inertia_of(const ffsr::PlantSnapshot& s) {
  const auto& j = s.inertia_kgm2;
  Eigen::Matrix3d J;
  J << j[0], j[3], j[4], j[3], j[1], j[5], j[4], j[5], j[2];
  return J;
}

TEST(SpacecraftPlant, TwoBodiesOnAPrescribedHingeHaveTheScienceCoresInertiaAndCmAtEveryAngle) {
  ffsr::PlantModel plant(clamshell(false, false));
  const dp::DeployingSatellite sat;
  for (double t = 0; t <= 4000; t += 250) {
    if (t > 0) plant.advance_to(t);
    const ffsr::PlantSnapshot s = plant.snapshot();
    const dp::InertiaSample ref = sat.inertia(t);
    ASSERT_EQ(s.hinge_angles_rad.size(), 1u);
    EXPECT_NEAR(s.hinge_angles_rad[0], ref.angle, 1e-12) << t;
    EXPECT_NEAR(s.hinge_rates_rad_s[0], ref.angle_rate, 1e-12) << t;
    EXPECT_LT((inertia_of(s) - ref.J - wheel_inertia()).cwiseAbs().maxCoeff(), 1e-7) << t << "\n" << inertia_of(s);
    EXPECT_LT((eig(s.cm_from_base_m) - ref.cm_from_reference_half).norm(), 1e-12) << t;
  }
}

TEST(SpacecraftPlant, AngularMomentumIsConservedOverAWholeDeploymentWithWheelsAndMotorsAtWork) {
  for (bool motors : {false, true}) {
    ffsr::Scenario sc = clamshell(false, motors);
    sc.initial.base_angular_velocity_rad_s = {0.002, -0.01, 0.004};
    sc.initial.wheel_speeds_rad_s = {10, -20, 5, 30};
    ffsr::PlantModel plant(sc);
    const ffsr::PlantSnapshot s0 = plant.snapshot();
    const Eigen::Vector3d H0 = eig(s0.angular_momentum_Nms);
    double worst = 0, worst_p = 0;
    for (int k = 1; k <= 400; ++k) {
      // Internal torques only: the wheels (ideal or through the motors) driven to and fro.
      const double c = 0.1 * std::sin(0.01 * k);
      plant.set_torques({}, {c, -c, 0.5 * c, 0.2});
      plant.set_dipole({0, 0, 0});
      plant.advance_to(10.0 * k);
      const ffsr::PlantSnapshot s = plant.snapshot();
      worst = std::max(worst, (eig(s.angular_momentum_Nms) - H0).norm() / H0.norm());
      worst_p = std::max(worst_p, eig(s.linear_momentum_Ns).norm());
    }
    EXPECT_LT(worst, 1e-8) << (motors ? "motors" : "ideal");
    EXPECT_LT(worst_p, 1e-6);  // N s, of a 3656 kg spacecraft: no net force acts
    std::printf("  momentum drift over 0-4000 s (%s drives): %.2e relative, |H| = %.3f N m s\n", motors ? "DC-motor" : "ideal",
                worst, H0.norm());
  }
}

TEST(SpacecraftPlant, EnergyChangesOnlyByTheHingesWork) {
  ffsr::Scenario sc = clamshell(false, false);
  sc.initial.base_angular_velocity_rad_s = {0.002, -0.01, 0.004};
  sc.initial.wheel_speeds_rad_s = {10, -20, 5, 30};
  ffsr::PlantModel plant(sc);
  const double E0 = plant.snapshot().kinetic_energy_J;
  auto power = [&] { return plant.hinge_torques().at(0) * plant.snapshot().hinge_rates_rad_s.at(0); };
  double work = 0, p_prev = power(), worst = 0, largest = 0;
  const double h = 0.5;
  for (int k = 1; k <= 8000; ++k) {
    plant.advance_to(h * k);
    const double p = power();
    work += 0.5 * h * (p + p_prev);  // trapezoid
    p_prev = p;
    const double dE = plant.snapshot().kinetic_energy_J - E0;
    worst = std::max(worst, std::abs(dE - work));
    largest = std::max(largest, std::abs(work));
  }
  EXPECT_GT(largest, 1e-3);  // the hinge does work
  EXPECT_LT(worst, 1e-5 * largest) << "largest |W| " << largest;
  std::printf("  hinge work up to %.4e J; |dE - W| <= %.2e J\n", largest, worst);
}

TEST(SpacecraftPlant, StartsAtTheOrbitRelativeAttitudeAtRestInTheOrbitFrame) {
  ffsr::PlantModel plant(clamshell(true, true));
  const ffsr::PlantSnapshot s = plant.snapshot();
  EXPECT_LT((eig(s.orbit_euler_321_rad) - Eigen::Vector3d(5, 3, -5) * kDeg).norm(), 1e-12);
  const dp::Vector4 q = dp::quaternion_from_euler_321(Eigen::Vector3d(5, 3, -5) * kDeg);  // [eps; eta]
  EXPECT_NEAR(s.orbit_quaternion[0], q[3], 1e-12);
  EXPECT_NEAR(s.orbit_quaternion[1], q[0], 1e-12);
  EXPECT_NEAR(s.orbit_quaternion[2], q[1], 1e-12);
  EXPECT_NEAR(s.orbit_quaternion[3], q[2], 1e-12);
  EXPECT_LT(eig(s.orbit_angular_velocity_rad_s).norm(), 1e-15);
  EXPECT_LT(eig(s.linear_momentum_Ns).norm(), 1e-9);
}

TEST(SpacecraftPlant, EnvironmentTorquesAndFieldAreThoseOfTheScienceCore) {
  ffsr::PlantModel plant(clamshell(true, false));
  const dp::DeployingSatellite sat;
  dp::EnvironmentParams env;
  double peak_aero = 0;
  for (double t : {0.0, 700.0, 1500.0, 2000.0, 2600.0, 3300.0, 4000.0}) {
    if (t > 0) plant.advance_to(t);
    const ffsr::PlantSnapshot s = plant.snapshot();
    const Eigen::Quaterniond q(s.orbit_quaternion[0], s.orbit_quaternion[1], s.orbit_quaternion[2], s.orbit_quaternion[3]);
    const Eigen::Matrix3d R_bo = q.toRotationMatrix().transpose();
    const Eigen::Matrix3d J = inertia_of(s);
    const Eigen::Vector3d gg = dp::gravity_gradient_torque(env.orbit, R_bo, J);
    EXPECT_LT((eig(s.gravity_gradient_torque_Nm) - gg).norm(), 1e-9 * (1 + gg.norm())) << t;
    const Eigen::Vector3d aero = dp::aerodynamic_torque(env, sat, s.hinge_angles_rad[0], R_bo);
    EXPECT_LT((eig(s.aerodynamic_torque_Nm) - aero).norm(), 1e-9 * aero.norm() + 1e-15) << t << ": " << aero.transpose();
    peak_aero = std::max(peak_aero, aero.norm());
    const Eigen::Vector3d B = dp::geomagnetic_field_body(env, t, R_bo);
    EXPECT_LT((eig(s.magnetic_field_T) - B).norm(), 1e-12 * B.norm()) << t;
  }
  EXPECT_GT(peak_aero, 1e-4);
}

TEST(SpacecraftPlant, MagnetorquerTorqueIsDipoleCrossFieldAndTheLimitScalesTheDipole) {
  ffsr::Scenario sc = clamshell(true, false);
  sc.robot.magnetorquers->dipole_limit_A_m2 = 100;
  ffsr::PlantModel plant(sc);
  plant.set_torques({}, {0, 0, 0, 0});
  plant.set_dipole({300, -150, 60});
  plant.advance_to(0.1);
  const ffsr::PlantSnapshot s = plant.snapshot();
  EXPECT_TRUE(s.dipole_saturated);
  EXPECT_LT((eig(s.applied_dipole_A_m2) - Eigen::Vector3d(100, -50, 20)).norm(), 1e-12);
  const Eigen::Vector3d tau = eig(s.applied_dipole_A_m2).cross(eig(s.magnetic_field_T));
  EXPECT_LT((eig(s.magnetic_torque_Nm) - tau).norm(), 1e-15);
  EXPECT_GT(tau.norm(), 1e-4);
}

TEST(SpacecraftPlant, DcMotorDrivesLimitTheTorqueAndMeterTheEnergy) {
  ffsr::PlantModel plant(clamshell(false, true));
  const dp::DcMotorDrive drive;
  plant.set_torques({}, {1.0, -0.1, 0, 0});  // wheel 1 past the 0.286 N m stall torque
  plant.advance_to(0.1);
  const ffsr::PlantSnapshot s = plant.snapshot();
  EXPECT_EQ(s.wheel_voltage_saturated[0], 1);
  EXPECT_EQ(s.wheel_torque_saturated[0], 1);
  EXPECT_EQ(s.wheel_voltage_saturated[1], 0);
  EXPECT_NEAR(s.applied_wheel_torque_Nm[0], drive.max_torque(s.wheel_speeds_rad_s[0]), 2e-3);
  EXPECT_NEAR(s.applied_wheel_torque_Nm[1], -0.1, 1e-6);
  EXPECT_NEAR(s.wheel_voltage_V[0], 12, 1e-12);
  EXPECT_EQ(s.wheel_torque_command_Nm[0], 1.0);
  EXPECT_GT(s.wheel_energy_J[0], 0.1 * 12 * 12 / 1.3 * 0.9);  // V^2/R for 0.1 s, nearly
  EXPECT_LT(s.wheel_energy_J[2], 1e-20);
}

TEST(SpacecraftPlant, ThesisFormAgainstTheMultibodyOverADeployment) {
  // The same spacecraft, at rest in the orbit frame, wheels idle, no environment: the thesis's
  // one body with J(t) leaves out the halves' relative momentum, so the base turns differently.
  ffsr::Scenario mb = clamshell(false, false);
  mb.environment.orbit = ffsr::OrbitSpec{};
  mb.initial.attitude_reference = "orbit";
  ffsr::Scenario th = mb;
  th.plant.form = ffsr::PlantForm::VaryingInertia;
  ffsr::PlantModel a(mb), b(th);
  double worst_deg = 0, worst_H = 0;
  const Eigen::Vector3d H0 = eig(b.snapshot().angular_momentum_Nms);
  for (int k = 1; k <= 400; ++k) {
    a.advance_to(10.0 * k);
    b.advance_to(10.0 * k);
    const ffsr::PlantSnapshot sa = a.snapshot(), sb = b.snapshot();
    const Eigen::Quaterniond qa(sa.orbit_quaternion[0], sa.orbit_quaternion[1], sa.orbit_quaternion[2], sa.orbit_quaternion[3]);
    const Eigen::Quaterniond qb(sb.orbit_quaternion[0], sb.orbit_quaternion[1], sb.orbit_quaternion[2], sb.orbit_quaternion[3]);
    worst_deg = std::max(worst_deg, qa.angularDistance(qb) / kDeg);
    worst_H = std::max(worst_H, (eig(sb.angular_momentum_Nms) - H0).norm() / H0.norm());
    EXPECT_LT((inertia_of(sa) - inertia_of(sb)).cwiseAbs().maxCoeff(), 1e-6);
  }
  std::printf("  thesis form vs multibody over 0-4000 s, free: largest attitude difference %.3f deg; thesis-form momentum drift %.1e\n",
              worst_deg, worst_H);
  EXPECT_LT(worst_H, 1e-8);   // the thesis form conserves its own momentum J w + h
  // And the two differ by far: opening B2 by 180 deg about the hinge turns an uncontrolled B1
  // back by about 90 deg (the halves' relative momentum, which the thesis form leaves out).
  EXPECT_GT(worst_deg, 45);
}

}  // namespace

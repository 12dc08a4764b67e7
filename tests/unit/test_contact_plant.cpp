// The Chapter 5 plant: the target beside the robot, the tip-target contact (unilateral spring,
// threaded screw, Simbody compliant contact), the rigid connection, and momentum through all
// of it, step by step.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "ffsr/scenario.hpp"
#include "plant_model.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;

ffsr::Scenario load(const char* file) { return ffsr::load_scenario(file); }

/// Example 1 without the disturbance torque, so that momentum is exactly conserved.
ffsr::Scenario ex1_free() {
  ffsr::Scenario s = load("configs/ch5_ex1_capture.json");
  s.plant.base_disturbance_torque_Nm = {0, 0, 0};
  return s;
}
ffsr::Scenario ex2_free() {
  ffsr::Scenario s = load("configs/ch5_ex2_screw_k400.json");
  s.plant.base_disturbance_torque_Nm = {0, 0, 0};
  return s;
}

double norm(const std::array<double, 3>& a) { return std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]); }
std::array<double, 3> minus(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}

/// Runs `steps` steps of dt with the torques of `law(k, snapshot)`, calling `check` after each.
void run(ffsr::PlantModel& plant, double dt, int steps,
         const std::function<void(int, const ffsr::PlantSnapshot&, std::vector<double>&, std::vector<double>&)>& law,
         const std::function<void(const ffsr::PlantSnapshot&)>& check) {
  const ffsr::PlantSnapshot s0 = plant.snapshot();
  std::vector<double> tj(s0.joint_angles_rad.size(), 0.0), tw(s0.wheel_speeds_rad_s.size(), 0.0);
  for (int k = 0; k < steps; ++k) {
    const ffsr::PlantSnapshot s = plant.snapshot();
    law(k, s, tj, tw);
    plant.set_torques(tj, tw);
    plant.advance_to(plant.time_s() + dt);
    check(plant.snapshot());
  }
}

}  // namespace

TEST(ContactPlant, Example1StartsAsTable52) {
  ffsr::PlantModel plant(load("configs/ch5_ex1_capture.json"));
  const ffsr::PlantSnapshot s = plant.snapshot();
  ASSERT_TRUE(s.has_target);
  EXPECT_FALSE(s.target_attached);
  const double tol = 1e-4;  // the table prints 4 decimals
  EXPECT_NEAR(s.end_effector_position_m[0], -2.4433, tol);
  EXPECT_NEAR(s.end_effector_position_m[1], -0.0046, tol);
  EXPECT_NEAR(s.grapple_point_position_m[0], -2.4433, tol);
  EXPECT_NEAR(s.grapple_point_position_m[1], -0.0046, tol);
  EXPECT_NEAR(s.base_position_m[0], 2.7877, tol);
  EXPECT_NEAR(s.base_position_m[1], -0.2217, tol);
  EXPECT_NEAR(s.target_position_m[0], -3.4433, tol);
  EXPECT_NEAR(s.target_position_m[1], 0.4954, tol);
  EXPECT_EQ(s.contact_normal_force_N, 0.0);
  EXPECT_NEAR(norm(s.angular_momentum_Nms), 0, 1e-12);
  EXPECT_NEAR(norm(s.linear_momentum_Ns), 0, 1e-12);
  // The FFSR's CM r_g: the system CM is the origin, so r_g = -m_t r_t / M_SR (130 kg).
  EXPECT_NEAR(-80 * s.target_position_m[0] / 130, 2.1190, tol);
  EXPECT_NEAR(-80 * s.target_position_m[1] / 130, -0.3048, tol);
}

TEST(ContactPlant, Example2StartsAsTable55) {
  ffsr::PlantModel plant(load("configs/ch5_ex2_screw_k400.json"));
  const ffsr::PlantSnapshot s = plant.snapshot();
  const double tol = 1.5e-4;  // Table 5.5 rounds r_g_y and the EE y (spec 05 §1.4)
  EXPECT_NEAR(s.end_effector_position_m[0], -2.2060, tol);
  EXPECT_NEAR(s.end_effector_position_m[1], 0.1139, tol);
  EXPECT_NEAR(s.base_position_m[0], 2.5632, tol);
  EXPECT_NEAR(s.base_position_m[1], -0.0167, tol);
  EXPECT_NEAR(s.target_position_m[0], -3.2060, tol);
  EXPECT_NEAR(s.target_position_m[1], 0.1139, tol);
  EXPECT_EQ(s.insertion_depth_m, 0.0);
}

TEST(ContactPlant, SpringPushesOnlyAndAlongTheNormal) {
  ffsr::PlantModel plant(ex1_free());
  int pushing = 0, apart = 0;
  // Push the tip into the target for 0.4 s, then pull it back out.
  run(plant, 0.001, 1500,
      [](int k, const ffsr::PlantSnapshot&, std::vector<double>& tj, std::vector<double>&) {
        tj = {0, 0, k < 400 ? -1.0 : 1.0};
      },
      [&](const ffsr::PlantSnapshot& s) {
        const double pen = s.contact_penetration_m;
        if (pen > 0) {
          ++pushing;
          EXPECT_NEAR(s.contact_normal_force_N, -50 * pen, 1e-9);
          // tF_e = u_n f_n: along the target's +x axis, negative, no tangential part.
          const double angle = 2 * std::atan2(s.target_quaternion[3], s.target_quaternion[0]);
          EXPECT_NEAR(s.contact_force_N[0], std::cos(angle) * s.contact_normal_force_N, 1e-9);
          EXPECT_NEAR(s.contact_force_N[1], std::sin(angle) * s.contact_normal_force_N, 1e-9);
          EXPECT_TRUE(s.contact_active);
        } else {
          ++apart;
          EXPECT_EQ(s.contact_normal_force_N, 0.0);
          EXPECT_EQ(norm(s.contact_force_N), 0.0);
          EXPECT_FALSE(s.contact_active);
        }
      });
  EXPECT_GT(pushing, 100);
  EXPECT_GT(apart, 100);
}

/// Momentum of robot + target (wheels included) about the origin, every step, through contact,
/// the rigid connection and after it, within 1e-8 of the largest body momentum.
void expect_momentum_conserved(ffsr::Scenario scenario, double weld_at_s, double end_s, const char* what) {
  ffsr::PlantModel plant(scenario);
  const ffsr::PlantSnapshot s0 = plant.snapshot();
  const std::size_t n = s0.joint_angles_rad.size();
  double worst_L = 0, worst_P = 0, scale_L = 0, scale_P = 0;
  bool attached_seen = false, contact_seen = false;
  const double dt = 0.001;
  const int steps = static_cast<int>(std::lround(end_s / dt));
  run(plant, dt, steps,
      [&](int k, const ffsr::PlantSnapshot&, std::vector<double>& tj, std::vector<double>& tw) {
        const double t = k * dt;
        for (std::size_t i = 0; i < n; ++i) tj[i] = -0.8 * std::sin(3 * t + i) - (i + 1 == n ? 0.5 : 0.0);
        if (n == 4) tj[3] = 0.3 * std::cos(2 * t);
        for (std::size_t i = 0; i < tw.size(); ++i) tw[i] = 0.7 * std::cos(2.3 * t + i);
        if (!plant.target_attached() && t >= weld_at_s) plant.attach_target();
      },
      [&](const ffsr::PlantSnapshot& s) {
        scale_L = std::max(scale_L, s.max_body_angular_momentum_Nms);
        scale_P = std::max(scale_P, s.max_body_linear_momentum_Ns);
        worst_L = std::max(worst_L, norm(minus(s.angular_momentum_Nms, s0.angular_momentum_Nms)));
        worst_P = std::max(worst_P, norm(minus(s.linear_momentum_Ns, s0.linear_momentum_Ns)));
        attached_seen = attached_seen || s.target_attached;
        contact_seen = contact_seen || s.contact_active;
      });
  EXPECT_TRUE(contact_seen) << what;
  EXPECT_TRUE(attached_seen) << what;
  EXPECT_GT(scale_L, 0.1) << what;
  EXPECT_LT(worst_L / scale_L, 1e-8) << what << ": max |L - L0| " << worst_L << " of " << scale_L;
  EXPECT_LT(worst_P / scale_P, 1e-8) << what << ": max |P - P0| " << worst_P << " of " << scale_P;
}

TEST(ContactPlant, MomentumConservedPerStepThroughSpringContactWeldAndAfter) {
  expect_momentum_conserved(ex1_free(), 1.5, 3.0, "spring");
}

TEST(ContactPlant, MomentumConservedPerStepThroughScrewContactWeldAndAfter) {
  expect_momentum_conserved(ex2_free(), 1.5, 3.0, "screw");
}

TEST(ContactPlant, MomentumConservedPerStepWithSimbodyCompliantContact) {
  ffsr::Scenario s = ex1_free();
  s.target->contact.model = ffsr::ContactSpec::Model::HuntCrossley;
  s.target->contact.hc_stiffness_Pa = 2e4;
  s.target->contact.hc_dissipation_s_m = 0.5;
  s.target->contact.tip_radius_m = 0.05;
  expect_momentum_conserved(s, 1.5, 3.0, "hunt_crossley");
}

TEST(ContactPlant, SimbodyCompliantContactPushesOnly) {
  ffsr::Scenario sc = ex1_free();
  sc.target->contact.model = ffsr::ContactSpec::Model::HuntCrossley;
  sc.target->contact.hc_stiffness_Pa = 2e4;
  sc.target->contact.hc_dissipation_s_m = 0;
  sc.target->contact.tip_radius_m = 0.05;
  ffsr::PlantModel plant(sc);
  int pushing = 0;
  run(plant, 0.001, 1200,
      [](int k, const ffsr::PlantSnapshot&, std::vector<double>& tj, std::vector<double>&) {
        tj = {0, 0, k < 400 ? -1.0 : 1.0};
      },
      [&](const ffsr::PlantSnapshot& s) {
        EXPECT_LE(s.contact_normal_force_N, 1e-12);
        if (s.contact_penetration_m > 1e-4) {
          ++pushing;
          EXPECT_LT(s.contact_normal_force_N, 0);
        }
        if (s.contact_penetration_m < 0) {
          EXPECT_EQ(s.contact_normal_force_N, 0.0);
        }
      });
  EXPECT_GT(pushing, 50);
}

TEST(ContactPlant, RigidConnectionIsAPerfectlyPlasticMerge) {
  ffsr::PlantModel plant(ex1_free());
  // Drive for a while so that the target tumbles and the tip is not exactly at rest on it.
  run(plant, 0.001, 800,
      [](int k, const ffsr::PlantSnapshot&, std::vector<double>& tj, std::vector<double>& tw) {
        tj = {0.5, -0.5, -1.0};
        tw = {0, 0, 0.5};
      },
      [](const ffsr::PlantSnapshot&) {});
  const ffsr::PlantSnapshot before = plant.snapshot();
  ASSERT_GT(norm(before.target_angular_velocity_rad_s), 1e-4);
  plant.attach_target();
  const ffsr::PlantSnapshot after = plant.snapshot();
  EXPECT_TRUE(after.target_attached);
  EXPECT_FALSE(plant.latch_ready());
  // Momentum exactly kept (to round-off); energy cannot increase.
  EXPECT_LT(norm(minus(after.angular_momentum_Nms, before.angular_momentum_Nms)), 1e-12 * before.max_body_angular_momentum_Nms + 1e-14);
  EXPECT_LT(norm(minus(after.linear_momentum_Ns, before.linear_momentum_Ns)), 1e-12 * before.max_body_linear_momentum_Ns + 1e-14);
  EXPECT_LE(after.kinetic_energy_J, before.kinetic_energy_J * (1 + 1e-12));
  // Positions do not jump.
  EXPECT_LT(norm(minus(after.target_position_m, before.target_position_m)), 1e-12);
  EXPECT_LT(norm(minus(after.end_effector_position_m, before.end_effector_position_m)), 1e-12);
  // From now on the target moves with link n: the tip-to-grapple offset is frozen and the
  // two share one angular velocity.
  const auto offset0 = minus(after.end_effector_position_m, after.grapple_point_position_m);
  run(plant, 0.001, 500,
      [](int k, const ffsr::PlantSnapshot&, std::vector<double>& tj, std::vector<double>& tw) {
        tj = {1, -1, 1};
        tw = {0, 0, -1};
      },
      [&](const ffsr::PlantSnapshot& s) {
        EXPECT_NEAR(norm(minus(s.end_effector_position_m, s.grapple_point_position_m)), norm(offset0), 1e-9);
        EXPECT_LT(norm(minus(s.target_angular_velocity_rad_s, s.end_effector_angular_velocity_rad_s)), 1e-12);
        EXPECT_EQ(s.contact_normal_force_N, 0.0);
      });
}

TEST(ContactPlant, DisturbanceTorqueAddsItsImpulse) {
  ffsr::PlantModel plant(load("configs/ch5_ex1_capture.json"));  // D = [0, 0, 0.1] N m
  run(plant, 0.001, 2000,
      [](int, const ffsr::PlantSnapshot&, std::vector<double>& tj, std::vector<double>& tw) {
        tj = {0.3, -0.2, -0.4};
        tw = {0, 0, 0.4};
      },
      [&](const ffsr::PlantSnapshot& s) {
        const double t = plant.time_s();
        EXPECT_NEAR(s.angular_momentum_Nms[2], 0.1 * t, 1e-10);
        EXPECT_NEAR(s.angular_momentum_Nms[0], 0, 1e-12);
        EXPECT_NEAR(norm(s.linear_momentum_Ns), 0, 1e-12);
      });
}

TEST(ContactPlant, ScrewAdvancesWithTheRelativeRotationAndDragsTheNut) {
  ffsr::PlantModel plant(ex2_free());
  const double pitch = 0.0015, kt = 0.2 * 0.02;
  double theta = 0, last_t = 0, rate_prev = 0;
  int spinning = 0;
  run(plant, 0.001, 1000,
      [&](int, const ffsr::PlantSnapshot& s, std::vector<double>& tj, std::vector<double>&) {
        tj = {0, 0, 0, 0.05};  // spin the screw (joint 4) about +x
        rate_prev = s.joint_rates_rad_s[3];
      },
      [&](const ffsr::PlantSnapshot& s) {
        // h = dtheta p / 2 pi (5.53), and dtheta follows the screw's spin relative to the nut.
        EXPECT_NEAR(s.insertion_depth_m, s.screw_rotation_rad * pitch / (2 * kPi), 1e-15);
        const double t = plant.time_s();
        const double rel_rate = s.end_effector_angular_velocity_rad_s[0] - s.target_angular_velocity_rad_s[0];
        theta += 0.5 * (rate_prev + rel_rate) * (t - last_t);  // rough trapezoid check
        last_t = t;
        if (rel_rate > 0.1 && std::abs(s.contact_normal_force_N) > 1e-6) {
          ++spinning;
          // (5.56): the nut is dragged along about +x_T, k_t |f_n|, the screw held back.
          EXPECT_NEAR(s.contact_torque_Nm[0], kt * std::abs(s.contact_normal_force_N), 1e-9);
        }
      });
  EXPECT_GT(spinning, 100);
  const ffsr::PlantSnapshot s = plant.snapshot();
  EXPECT_GT(s.screw_rotation_rad, 1.0);
  EXPECT_NEAR(s.screw_rotation_rad, theta, 0.05 * s.screw_rotation_rad);
  // The thread advanced but the tip did not follow: the bilateral spring pulls the target on.
  EXPECT_GT(s.insertion_depth_m, 0);
  EXPECT_NEAR(s.contact_normal_force_N, 400 * (s.insertion_depth_m - s.contact_penetration_m), 1e-9);
  EXPECT_GT(s.target_angular_velocity_rad_s[0], 0);  // the nut turns with the screw (seed L8223)
}

TEST(ContactPlant, LatchClosesInsideTheEnvelopeAfterItsHoldTime) {
  ffsr::Scenario sc = ex1_free();
  sc.target->latch.max_distance_m = 0.01;
  sc.target->latch.hold_s = 0.1;
  ffsr::PlantModel plant(sc);
  EXPECT_TRUE(plant.latch_ready());
  EXPECT_FALSE(plant.update_latch(false, 0.0));  // not armed
  EXPECT_FALSE(plant.update_latch(true, 0.0));   // armed: the hold starts
  int steps = 0;
  while (!plant.target_attached() && steps < 1000) {
    plant.advance_to(plant.time_s() + 0.001);
    plant.update_latch(true, 0.001);
    ++steps;
  }
  EXPECT_EQ(steps, 100);
  // Outside the envelope it never closes.
  ffsr::Scenario far = ex1_free();
  far.target->latch.max_distance_m = 0.001;
  far.target->grapple_at_end_effector = false;
  far.target->position_m = {-8, 1, 0};
  ffsr::PlantModel away(far);
  EXPECT_FALSE(away.latch_ready());
  EXPECT_FALSE(away.update_latch(true, 0.001));
  EXPECT_FALSE(away.target_attached());
}

TEST(ContactPlant, RobotAloneHasNoTarget) {
  ffsr::PlantModel plant(load("configs/pd_reach.json"));
  const ffsr::PlantSnapshot s = plant.snapshot();
  EXPECT_FALSE(s.has_target);
  EXPECT_FALSE(plant.has_target());
  EXPECT_FALSE(plant.update_latch(true, 0.01));
  EXPECT_EQ(norm(s.target_position_m), 0.0);
  EXPECT_EQ(s.contact_normal_force_N, 0.0);
}

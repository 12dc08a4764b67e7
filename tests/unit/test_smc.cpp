// The Chapter 4 coordination controllers and the shared sliding-mode machinery: the decoupling
// tau = A_hat tau* turns the Simbody plant into independent double integrators (spec §8), the
// boundary layer, the AVSC phase logic and gain adaptation, the ASMC gain formula, the
// task-space map, the end-point reference, and parameter errors that name the key.
#include "ffsr/sliding_mode.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ffsr/controller.hpp"
#include "ffsr/robot_model.hpp"
#include "ffsr/wire.hpp"
#include "alloc_counter.hpp"
#include "plant_model.hpp"

namespace ffsr {
namespace {

using nlohmann::json;
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;

json load_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path + " (run from the project root)");
  return json::parse(in);
}

/// The set-point scenario of §4.6.1 with one controller of `type` and `params` (merged over the
/// file's CSMC parameters when `type` is csmc).
Scenario setpoint_scenario(const std::string& type, const json& params) {
  json j = load_json("configs/ch4_setpoint_csmc.json");
  j["controllers"][0]["type"] = type;
  if (type != "csmc") j["controllers"][0]["params"] = json::object();
  if (type == "asmc" || type == "avsc") j["controllers"][0]["params"]["goal_deg"] = {60, 60, -120, 0, 0, 0};
  for (auto it = params.begin(); it != params.end(); ++it) j["controllers"][0]["params"][it.key()] = it.value();
  return parse_scenario(j.dump(), "test_setpoint.json");
}

std::string error_of(const std::string& type, const json& params) {
  try {
    const Scenario s = setpoint_scenario(type, params);
    make_controller(s, s.controllers[0]);
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "";
}

/// Errors e = x - x_d of every channel over a closed-loop run of controller 0 on the Simbody
/// plant (the runtime's step: state k -> command k -> held over [t_k, t_k+1]).
struct ClosedLoop {
  std::vector<double> t;
  std::vector<std::vector<double>> e;  // [channel][step], rad
};
ClosedLoop run_on_plant(const Scenario& s, int steps) {
  PlantModel plant(s);
  auto law = make_controller(s, s.controllers[0]);
  ClosedLoop r;
  r.e.resize(6);
  for (int k = 0; k <= steps; ++k) {
    const PlantSnapshot snap = plant.snapshot();
    ControllerInput in{k, k * s.dt_s, "p", &snap};
    ControllerOutput out;
    law->compute(in, out);
    r.t.push_back(k * s.dt_s);
    for (int i = 0; i < 6; ++i)
      for (const auto& [name, value] : out.diagnostics)
        if (name.rfind("e1_", 0) == 0 && name.find(std::vector<std::string>{"phi1", "phi2", "phi3", "alpha", "beta", "gamma"}[i]) != std::string::npos)
          r.e[i].push_back(value);
    if (k == steps) break;
    plant.set_torques(out.channels[0].second, out.channels[1].second);
    plant.advance_to((k + 1) * s.dt_s);
  }
  return r;
}

// ---------------------------------------------------------------------------------------

TEST(SlidingMode, SatIsLinearInsideTheBoundaryLayerAndTheSignOutside) {
  EXPECT_DOUBLE_EQ(smc::sat(0.05, 0.1), 0.5);
  EXPECT_DOUBLE_EQ(smc::sat(-0.05, 0.1), -0.5);
  EXPECT_DOUBLE_EQ(smc::sat(0.1, 0.1), 1.0);
  EXPECT_DOUBLE_EQ(smc::sat(-0.3, 0.1), -1.0);  // |sigma| > eps: the absolute value of (4.25)
  EXPECT_DOUBLE_EQ(smc::sat(7.0, 0.1), 1.0);
  EXPECT_DOUBLE_EQ(smc::sat(0.0, 0.1), 0.0);
  EXPECT_DOUBLE_EQ(smc::sgn(-2.0), -1.0);
  EXPECT_DOUBLE_EQ(smc::sgn(0.0), 0.0);
  // (4.24): v = -lambda e2 - k sat(lambda e1 + e2).
  EXPECT_DOUBLE_EQ(smc::smoothed_sliding_mode(4, 0.25, 0.01, -0.1, 0.0), 0.25);
  EXPECT_DOUBLE_EQ(smc::smoothed_sliding_mode(4, 0.25, 0.01, 0.001, 0.0), -4 * 0.0 - 0.25 * 0.4);
  EXPECT_DOUBLE_EQ(smc::smoothed_sliding_mode(2, 0.3, 0.01, 0.0, 0.5), -1.0 - 0.3);
  // The sampled layer: never thinner than gain * dt.
  EXPECT_DOUBLE_EQ(smc::sampled_boundary_layer(1.745e-3, 0.1, 0.01), 1.745e-3);
  EXPECT_DOUBLE_EQ(smc::sampled_boundary_layer(1.745e-3, 0.9, 0.01), 0.009);
}

// Why ASMC's calibrated form floors the layer: an ideal channel under a 100 Hz hold with k = 1
// rad/s^2 and the printed eps = 0.1 deg/s (k dt / eps = 5.7) never settles; with eps >= k dt it does.
TEST(SlidingMode, SampledBoundaryLayerKeepsAHighGainLawFromChattering) {
  const double k = 1.0, eps = 0.1 * kDeg, dt = 0.01, lambda = 4;
  auto run = [&](double layer) {
    double e1 = 5 * kDeg, e2 = 0, late = 0;
    for (int step = 0; step < 1000; ++step) {
      const double v = smc::smoothed_sliding_mode(lambda, k, layer, e1, e2);
      e1 += e2 * dt + 0.5 * v * dt * dt;
      e2 += v * dt;
      if (step >= 800) late = std::max(late, std::abs(smc::sliding_variable(lambda, e1, e2)));
    }
    return late;
  };
  EXPECT_GT(run(eps), eps) << "the printed layer at 100 Hz: sigma keeps leaving the layer";
  EXPECT_LT(run(smc::sampled_boundary_layer(eps, k, dt)), 1e-9);
}

TEST(SlidingMode, SettlingTimeIsTheLastExitFromTheBandPlusOneStep) {
  const std::vector<double> t = {0, 0.01, 0.02, 0.03, 0.04};
  EXPECT_DOUBLE_EQ(smc::settling_time(t, {1, 0.5, 0.01, 0.2, 0.01}, 0.05, 0.01), 0.04);
  EXPECT_DOUBLE_EQ(smc::settling_time(t, {0, 0, 0, 0, 0}, 0.05, 0.01), 0.0);
  EXPECT_TRUE(std::isinf(smc::settling_time(t, {0, 0, 0, 0, 1}, 0.05, 0.01)));
  EXPECT_THROW(smc::settling_time(t, {1, 2}, 0.05, 0.01), std::invalid_argument);
}

TEST(SlidingMode, QuinticIsRestToRestWithConsistentDerivatives) {
  const double T = 30;
  const auto a = smc::Quintic::at(0, 0, T), b = smc::Quintic::at(T, 0, T), m = smc::Quintic::at(T / 2, 0, T);
  EXPECT_EQ(a.s, 0);
  EXPECT_EQ(b.s, 1);
  EXPECT_EQ(b.s_dot, 0);
  EXPECT_NEAR(m.s, 0.5, 1e-15);
  // (4.75) as printed: q0 + (15 u^4 - 6 u^5 - 10 u^3)(q0 - qf).
  const double u = 0.3, printed = -(15 * std::pow(u, 4) - 6 * std::pow(u, 5) - 10 * std::pow(u, 3));
  EXPECT_NEAR(smc::Quintic::at(u * T, 0, T).s, printed, 1e-15);
  const double h = 1e-5, t = 7.3;
  EXPECT_NEAR(smc::Quintic::at(t, 0, T).s_dot, (smc::Quintic::at(t + h, 0, T).s - smc::Quintic::at(t - h, 0, T).s) / (2 * h), 1e-9);
  EXPECT_NEAR(smc::Quintic::at(t, 0, T).s_ddot,
              (smc::Quintic::at(t + h, 0, T).s_dot - smc::Quintic::at(t - h, 0, T).s_dot) / (2 * h), 1e-9);
}

/// Largest departure of each channel's error from the ideal uncoupled channel e1'' = v(e1, e1')
/// under the same zero-order hold, and the two settling times, over `duration` seconds.
struct DecouplingCheck {
  double worst[6], t_plant[6], t_ideal[6];
};
DecouplingCheck check_decoupling(double dt, double duration) {
  json j = load_json("configs/ch4_setpoint_csmc.json");
  j["dt_s"] = dt;
  j["controllers"][0]["params"]["mass_scale"] = 1.0;
  j["controllers"][0]["params"]["inertia_scale"] = 1.0;
  const Scenario s = parse_scenario(j.dump(), "exact.json");
  const int steps = static_cast<int>(std::lround(duration / dt));
  const ClosedLoop plant = run_on_plant(s, steps);
  const double lambda[6] = {4, 6, 4, 2.5, 2.5, 3.5}, M[6] = {0.25, 0.25, 0.25, 0.2, 0.2, 0.2};
  const double e0[6] = {-10 * kDeg, 5 * kDeg, 15 * kDeg, -10 * kDeg, 5 * kDeg, 5 * kDeg};
  const double eps = 0.1 * kDeg;
  DecouplingCheck c{};
  for (int i = 0; i < 6; ++i) {
    std::vector<double> ideal;
    double e1 = e0[i], e2 = 0;
    c.worst[i] = 0;
    for (int k = 0; k <= steps; ++k) {
      ideal.push_back(e1);
      c.worst[i] = std::max(c.worst[i], std::abs(plant.e[i][k] - e1));
      const double v = smc::smoothed_sliding_mode(lambda[i], M[i], eps, e1, e2);
      e1 += e2 * dt + 0.5 * v * dt * dt;  // exact discretisation of e1'' = v under the hold
      e2 += v * dt;
    }
    c.t_plant[i] = smc::settling_time(plant.t, plant.e[i], 0.05 * kDeg, dt);
    c.t_ideal[i] = smc::settling_time(plant.t, ideal, 0.05 * kDeg, dt);
  }
  return c;
}

// Spec §8: with an exact nominal model, tau = A_hat tau* leaves each channel an independent unit
// double integrator e1'' = v(e1, e1'), so the full nonlinear run on the Simbody plant settles
// every channel exactly when the ideal, uncoupled channel does. The only departure is that the
// torque is held over a step while A(q) moves: it is O(dt) (a coupling error would not shrink).
TEST(Decoupling, ExactNominalModelGivesTheIdealDoubleIntegratorOfEveryChannel) {
  const DecouplingCheck coarse = check_decoupling(0.01, 7.0), fine = check_decoupling(0.0025, 7.0);
  for (int i = 0; i < 6; ++i) {
    std::printf("channel %d: settling %.2f s (ideal %.2f s); departure from the ideal channel %.1e rad at dt = 0.01 s, "
                "%.1e rad at 0.0025 s\n", i, coarse.t_plant[i], coarse.t_ideal[i], coarse.worst[i], fine.worst[i]);
    EXPECT_NEAR(coarse.t_plant[i], coarse.t_ideal[i], 1e-9) << "channel " << i;
    EXPECT_LT(coarse.worst[i], 0.1 * 0.05 * kDeg) << "channel " << i << ": within a tenth of the settling band";
    EXPECT_LT(fine.worst[i], coarse.worst[i] / 3) << "channel " << i << ": the departure is the hold's, O(dt)";
  }
}

// The thesis's uncertainty case A = 1.1 A_hat (masses and inertias of the model / 1.1) is a
// 9 % loss of input gain per channel (h = -0.1/1.1 tau*): the channels slow down but settle.
TEST(Decoupling, ModelErrorOfTenPercentSlowsButKeepsEveryChannelConvergent) {
  const Scenario s = setpoint_scenario("csmc", json::object());
  const ClosedLoop r = run_on_plant(s, 700);
  for (int i = 0; i < 6; ++i) {
    const double ts = smc::settling_time(r.t, r.e[i], 0.05 * kDeg, s.dt_s);
    EXPECT_LT(ts, 6.0) << "channel " << i;
    EXPECT_LT(std::abs(r.e[i].back()), 1e-4 * kDeg) << "channel " << i;
  }
}

// ---------------------------------------------------------------------------------------
// AVSC
// ---------------------------------------------------------------------------------------

smc::AvscParams avsc_params() {
  smc::AvscParams p;
  p.M_max = 0.2;
  p.h_max = 0.07;
  p.lambda = 4;
  return p;
}

/// A decoupled channel e1'' = (1 + g) v + d under a zero-order hold of dt (g: input-gain
/// error, d: disturbance).
struct IdealChannel {
  double e1, e2, g = 0, d = 0, dt = 0.01;
  void advance(double v) {
    const double a = (1 + g) * v + d;
    e1 += e2 * dt + 0.5 * a * dt * dt;
    e2 += a * dt;
  }
};

TEST(Avsc, RunsReachingThenConvergenceThenConstrainedWithoutOvershoot) {
  smc::AvscChannel ch(avsc_params());
  IdealChannel plant{5 * kDeg, 0, -0.1 / 1.1};
  std::vector<int> phases;
  double sigma_bar_at_switch = 1, M0 = 0, worst_overshoot = 0;
  for (int k = 0; k < 400; ++k) {
    const double v = ch.step(plant.e1, plant.e2);
    const int phase = static_cast<int>(ch.phase());
    if (phases.empty() || phase != phases.back()) {
      phases.push_back(phase);
      if (phase == 2) {
        sigma_bar_at_switch = ch.sigma_bar();
        M0 = ch.gain();
      }
    }
    if (k < 5) {
      EXPECT_EQ(v, -0.2) << "Phase I is the bang-bang -M_max sgn(sigma_bar) (4.53)";
    }
    worst_overshoot = std::max(worst_overshoot, -plant.e1);
    plant.advance(v);
  }
  EXPECT_EQ(phases, (std::vector<int>{1, 2, 3}));
  EXPECT_DOUBLE_EQ(M0, 0.2) << "M(0) = +M_max for e1(0) > 0 (4.37)";
  // Phase II starts on the first sample past the parabola: sigma_bar has just changed sign.
  EXPECT_LE(sigma_bar_at_switch, 0);
  EXPECT_GT(sigma_bar_at_switch, -0.01);  // at most one step of sigma_bar' ~ -(M + kappa)
  EXPECT_LT(worst_overshoot, 0.05 * kDeg) << "no overshoot beyond the settling band";
  EXPECT_LT(std::abs(plant.e1), 1e-3 * kDeg);
}

TEST(Avsc, GainAdaptationFollowsEquations447To449) {
  smc::AvscChannel ch(avsc_params());
  IdealChannel plant{-0.1, 0, -0.1 / 1.1};
  double v = 0;
  for (int k = 0; k < 1000 && ch.phase() != smc::AvscChannel::Phase::Convergence; ++k) {
    v = ch.step(plant.e1, plant.e2);
    if (ch.phase() != smc::AvscChannel::Phase::Convergence) plant.advance(v);
  }
  ASSERT_EQ(ch.phase(), smc::AvscChannel::Phase::Convergence);
  EXPECT_DOUBLE_EQ(v, -0.2) << "M(0) = -M_max for e1(0) < 0 (4.37)";
  const double e1p = plant.e1, e2p = plant.e2;
  plant.advance(v);
  // Next sample: kappa_m from the two samples (4.49), kappa_c of the present point (4.48).
  const double kappa_m = (plant.e2 * plant.e2 - e2p * e2p) / (2 * (plant.e1 - e1p));
  const double kappa_c = plant.e2 * plant.e2 / (2 * plant.e1);
  const double M = ch.step(plant.e1, plant.e2);
  EXPECT_NEAR(kappa_m, -0.2 * (1 - 0.1 / 1.1), 1e-12) << "the realised acceleration under the hold";
  EXPECT_NEAR(ch.kappa_m(), kappa_m, 1e-12);
  EXPECT_NEAR(ch.kappa_c(), kappa_c, 1e-12);
  EXPECT_NEAR(M, kappa_c - kappa_m - 0.2, 1e-12);  // (4.47)
  EXPECT_NEAR(ch.gain(), M, 0);
}

TEST(Avsc, AdaptiveGainCancelsAnUnknownConstantDisturbance) {
  smc::AvscChannel ch(avsc_params());
  IdealChannel plant{-8 * kDeg, 0, 0, 0.03};  // d = 0.03 rad/s^2 < h_max
  double last_M = 0;
  int updates = 0;
  for (int k = 0; k < 250; ++k) {
    const double v = ch.step(plant.e1, plant.e2);
    if (ch.phase() == smc::AvscChannel::Phase::Convergence) {
      last_M = ch.gain();
      ++updates;
    }
    plant.advance(v);
  }
  EXPECT_EQ(ch.phase(), smc::AvscChannel::Phase::Constrained);
  EXPECT_GT(updates, 50);
  // kappa_m measures M(t - T) + d exactly under the hold, so (4.47) sets M = kappa_c - d: the
  // realised acceleration M + d is the parabola's.
  EXPECT_NEAR(last_M + 0.03, ch.kappa_c(), 1e-9);
  EXPECT_LT(std::abs(plant.e1), 0.05 * kDeg);
}

TEST(Avsc, StartsConstrainedInsideTheBandAndResetRestartsReaching) {
  smc::AvscChannel ch(avsc_params());
  ch.step(0.1 * 0.05 * kDeg, 0);
  EXPECT_EQ(ch.phase(), smc::AvscChannel::Phase::Constrained);
  ch.step(1.0, 0);  // far away but no new set-point: stays constrained (a robust SMC)
  EXPECT_EQ(ch.phase(), smc::AvscChannel::Phase::Constrained);
  ch.reset();
  ch.step(1.0, 0);
  EXPECT_EQ(ch.phase(), smc::AvscChannel::Phase::Reaching);
  EXPECT_DOUBLE_EQ(ch.gain(), 0.2);
}

TEST(Avsc, ControllerDrivesBothChannelsAndPublishesPhaseAndGainPerChannel) {
  const Scenario s = setpoint_scenario("avsc", json::object());
  PlantModel plant(s);
  auto law = make_controller(s, s.controllers[0]);
  const PlantSnapshot snap = plant.snapshot();
  ControllerOutput out;
  law->compute(ControllerInput{0, 0.0, "p", &snap}, out);
  auto value = [&](const std::string& name) {
    for (const auto& [n, v] : out.diagnostics)
      if (n == name) return v;
    ADD_FAILURE() << "no diagnostic " << name;
    return std::numeric_limits<double>::quiet_NaN();
  };
  EXPECT_EQ(value("phase_phi1 {1}"), 1.0);
  EXPECT_EQ(value("gain_alpha {rad/s^2}"), 0.15);
  EXPECT_EQ(out.channels.size(), 2u);
  EXPECT_EQ(out.channels[0].first, "joints");
  EXPECT_EQ(out.channels[1].first, "wheels");
}

// ---------------------------------------------------------------------------------------
// ASMC
// ---------------------------------------------------------------------------------------

TEST(Asmc, GainIsTheBoundOfEquations419To422) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-1, 1);
  const int d = 6;
  Eigen::MatrixXd A(d, d), B(d, d);
  for (int i = 0; i < d; ++i)
    for (int j = 0; j < d; ++j) {
      A(i, j) = u(rng) + (i == j ? 3 : 0);
      B(i, j) = 0.2 * u(rng);
    }
  Eigen::VectorXd x_dot(d), alpha = Eigen::VectorXd::Constant(d, 0.001);
  for (int i = 0; i < d; ++i) x_dot[i] = u(rng);
  const Eigen::MatrixXd A_inv = A.inverse();
  Eigen::JacobiSVD<Eigen::MatrixXd> sa(A), sb(B);
  const double nA = sa.singularValues()[0], nAi = 1 / sa.singularValues()[d - 1], nB = sb.singularValues()[0];
  smc::AsmcBounds b;  // Table 4.2: pi 0.1, b2 = c2 = 1.1; tau_max 0.1
  smc::AsmcWorkspace ws(d);
  smc::AsmcGains g;
  g.resize(d);
  smc::asmc_gains(b, A, A_inv, B, x_dot, alpha, ws, g);
  const double f = (1.1 * 1.1 + 1) * nAi * nB * x_dot.norm(), h = 1.1 * 0.1 * nAi * nA * nAi * 0.1;
  for (int i = 0; i < d; ++i) {
    EXPECT_NEAR(g.f_star2[i], f, 1e-12 * f);
    EXPECT_NEAR(g.h_star[i], h, 1e-12 * h);
    EXPECT_NEAR(g.k[i], f + h + 0.001, 1e-12);
  }
  EXPECT_NEAR(g.norm_A, nA, 1e-10);
  EXPECT_NEAR(g.norm_A_inv, nAi, 1e-10);
  EXPECT_NEAR(g.norm_B, nB, 1e-10);
  // Row-wise option: the leading ||A^-1|| becomes row i of A^-1; f** scaled.
  b.norm = smc::AsmcBounds::Norm::Row;
  b.f_scale = 0.3;
  b.tau_max = 0.35;
  smc::asmc_gains(b, A, A_inv, B, x_dot, alpha, ws, g);
  for (int i = 0; i < d; ++i) {
    const double r = A_inv.row(i).norm();
    EXPECT_NEAR(g.f_star2[i], 0.3 * (1.1 * 1.1 + 1) * r * nB * x_dot.norm(), 1e-12);
    EXPECT_NEAR(g.h_star[i], 1.1 * 0.1 * r * nA * nAi * 0.35, 1e-12);
  }
}

TEST(Asmc, ControllerGainAtRestIsHStarPlusAlpha) {
  const Scenario s = setpoint_scenario("asmc", json{{"form", "literal"}});
  PlantModel plant(s);
  auto law = make_controller(s, s.controllers[0]);
  const PlantSnapshot snap = plant.snapshot();
  ControllerOutput out;
  law->compute(ControllerInput{0, 0.0, "p", &snap}, out);
  double k = -1, f = -1, h = -1;
  for (const auto& [n, v] : out.diagnostics) {
    if (n == "gain_phi1 {rad/s^2}") k = v;
    if (n == "f_star2_phi1 {rad/s^2}") f = v;
    if (n == "h_star_phi1 {rad/s^2}") h = v;
  }
  EXPECT_EQ(f, 0.0);  // at rest: ||x'|| = 0
  EXPECT_NEAR(k, h + 0.001, 1e-15);
  EXPECT_GT(h, 0.0);
}

// ---------------------------------------------------------------------------------------
// Task space
// ---------------------------------------------------------------------------------------

TEST(TaskSpace, MapRoundTripsAndDynamicsAgreeWithJointSpace) {
  const Scenario s = setpoint_scenario("csmc", json::object());
  smc::NominalModelOptions o;
  smc::NominalModel joint(s.robot, o, smc::NominalModel::Space::Joint), task(s.robot, o, smc::NominalModel::Space::Task);
  Eigen::VectorXd q(6), q_dot(6), q_ddot(6);
  q << 20 * kDeg, 30 * kDeg, -60 * kDeg, 2 * kDeg, -3 * kDeg, 4 * kDeg;
  q_dot << 0.1, -0.2, 0.15, 0.01, -0.02, 0.03;
  q_ddot << 0.3, 0.1, -0.2, 0.01, 0.02, -0.01;
  joint.evaluate(q, q_dot);
  task.evaluate(q, q_dot);
  const Eigen::Matrix<double, 6, 6> I = Eigen::Matrix<double, 6, 6>::Identity();
  EXPECT_LT((task.N_tilde() * task.N_tilde_inv() - I).norm(), 1e-12);
  EXPECT_LT((task.N_tilde_inv() * task.N_tilde() - I).norm(), 1e-12);
  // X' = N~ q' (4.68) and X'' = N~' q' + N~ q'' (4.69): A~ X'' + B~ X' = A q'' + B q' (4.71).
  const Eigen::VectorXd X_dot = task.N_tilde() * q_dot;
  const Eigen::VectorXd X_ddot = task.N_tilde_dot() * q_dot + task.N_tilde() * q_ddot;
  EXPECT_LT((task.x_dot() - X_dot).norm(), 1e-14);
  const Eigen::VectorXd tau_joint = joint.A() * q_ddot + joint.B() * q_dot;
  const Eigen::VectorXd tau_task = task.A() * X_ddot + task.B() * X_dot;
  EXPECT_LT((tau_joint - tau_task).norm(), 1e-10 * tau_joint.norm());
  EXPECT_LT((task.A_inv() * task.A() - Eigen::MatrixXd::Identity(6, 6)).norm(), 1e-10);

  // Table 4.4's Jacobian errors scale the nominal J_M and J_S blocks of N~ (and of N~').
  o.jacobian_scale_M = 1 / 1.03;
  o.jacobian_scale_S = 1 / 0.97;
  smc::NominalModel scaled(s.robot, o, smc::NominalModel::Space::Task);
  scaled.evaluate(q, q_dot);
  EXPECT_LT((scaled.N_tilde().bottomLeftCorner<3, 3>() * 1.03 - task.N_tilde().bottomLeftCorner<3, 3>()).norm(), 1e-12);
  EXPECT_LT((scaled.N_tilde().bottomRightCorner<3, 3>() * 0.97 - task.N_tilde().bottomRightCorner<3, 3>()).norm(), 1e-12);
  EXPECT_LT((scaled.N_tilde_dot().bottomLeftCorner<3, 3>() * 1.03 - task.N_tilde_dot().bottomLeftCorner<3, 3>()).norm(), 1e-12);
  EXPECT_LT((scaled.N_tilde() * scaled.N_tilde_inv() - I).norm(), 1e-12);
  EXPECT_TRUE((scaled.N_tilde().topRightCorner<3, 3>() - Eigen::Matrix3d::Identity()).isZero(0));
}

// Indirect end-point control: the joint reference, mapped through the (exact) kinematics, is
// the desired end-effector quintic; the attitude reference is held.
TEST(TaskSpace, IndirectJointReferenceReproducesTheEndEffectorPath) {
  json j = load_json("configs/ch4_task_s1_indirect.json");
  const Scenario s = parse_scenario(j.dump(), "indirect.json");
  PlantModel plant(s);
  auto law = make_controller(s, s.controllers[0]);
  const PlantSnapshot snap = plant.snapshot();
  ModelOptions options;
  options.wheel_mass_in_cm = true;
  RobotModel model = make_robot_model(s.robot, options);
  RobotWorkspace ws(model);
  const Eigen::Vector3d P0(snap.end_effector_position_m.data());
  const Eigen::Vector3d goal(-1.4, -0.9, 0.45);
  double worst = 0;
  for (double t : {0.0, 3.0, 11.1, 15.0, 22.7, 30.0, 31.0}) {
    ControllerOutput out;
    law->compute(ControllerInput{static_cast<long>(std::lround(t / s.dt_s)), t, "p", &snap}, out);
    Eigen::VectorXd q_d(6);
    const char* names[6] = {"x_d_phi1 {rad}", "x_d_phi2 {rad}", "x_d_phi3 {rad}", "x_d_alpha {rad}", "x_d_beta {rad}", "x_d_gamma {rad}"};
    for (int i = 0; i < 6; ++i)
      for (const auto& [n, v] : out.diagnostics)
        if (n == names[i]) q_d[i] = v;
    EXPECT_LT(q_d.tail<3>().norm(), 1e-12);
    const Eigen::Vector3d P = end_effector_position(model, ws, q_d.head(3), q_d.tail<3>());
    const Eigen::Vector3d P_d = P0 + smc::Quintic::at(t, 0, 30).s * (goal - P0);
    worst = std::max(worst, (P - P_d).norm());
  }
  EXPECT_LT(worst, 1e-8);
  // The start is the thesis's P_e(0) (wheel mass inside the 100 kg platform).
  EXPECT_NEAR(P0.x(), -1.8297, 5e-5);
  EXPECT_NEAR(P0.y(), -0.9854, 5e-5);
  EXPECT_NEAR(P0.z(), 0.1601, 5e-5);
}

TEST(SlidingMode, PerStepMachineryDoesNotAllocate) {
  const Scenario s = setpoint_scenario("csmc", json::object());
  PlantModel plant(s);
  const PlantSnapshot snap = plant.snapshot();
  smc::NominalModelOptions o;
  o.jacobian_scale_M = 1 / 1.03;
  smc::NominalModel joint(s.robot, o, smc::NominalModel::Space::Joint), task(s.robot, o, smc::NominalModel::Space::Task);
  joint.evaluate(snap);
  task.evaluate(snap);
  Eigen::VectorXd acc = Eigen::VectorXd::Zero(6), v = Eigen::VectorXd::Constant(6, 0.1), tau_star(6), tau(6);
  smc::AsmcWorkspace aws(6);
  smc::AsmcGains gains;
  gains.resize(6);
  smc::AsmcBounds b;
  const Eigen::VectorXd alpha = Eigen::VectorXd::Constant(6, 0.001);
  smc::AvscChannel avsc(avsc_params());
  auto count = [](auto&& f) {
    g_allocations = 0;
    g_counting = true;
    f();
    g_counting = false;
    return g_allocations.load();
  };
  EXPECT_EQ(count([&] { joint.evaluate(snap); }), 0);
  EXPECT_EQ(count([&] { task.evaluate(snap); }), 0);
  EXPECT_EQ(count([&] { joint.decouple(acc, v, tau_star, tau); }), 0);
  EXPECT_EQ(count([&] { smc::asmc_gains(b, joint.A(), joint.A_inv(), joint.B(), joint.x_dot(), alpha, aws, gains); }), 0);
  EXPECT_EQ(count([&] {
              for (int k = 0; k < 100; ++k) avsc.step(0.1 - 0.001 * k, -0.01 * k);
            }),
            0);
}

// ---------------------------------------------------------------------------------------
// Registration and parameters
// ---------------------------------------------------------------------------------------

TEST(Params, EveryChapter4ControllerIsRegistered) {
  const auto types = known_controller_types();
  for (const char* t : {"csmc", "asmc", "avsc", "task_space_csmc"})
    EXPECT_NE(std::find(types.begin(), types.end(), t), types.end()) << t;
}

TEST(Params, ErrorsNameTheControllerParameter) {
  auto expect_key = [](const std::string& message, const std::string& key) {
    EXPECT_NE(message.find("test_setpoint.json: controllers[0].params." + key + ": expected"), std::string::npos) << message;
  };
  expect_key(error_of("csmc", json{{"lambda", {4, 6, -4, 2.5, 2.5, 3.5}}}), "lambda");
  expect_key(error_of("csmc", json{{"lambda", {4, 6}}}), "lambda");
  expect_key(error_of("csmc", json{{"M", 0}}), "M");
  expect_key(error_of("csmc", json{{"lambd", 4}}), "lambd");
  expect_key(error_of("csmc", json{{"epsilon_r_deg_s", -0.1}}), "epsilon_r_rad_s");
  expect_key(error_of("csmc", json{{"epsilon_ee_m_s", 0.001}}), "epsilon_ee_m_s");
  expect_key(error_of("csmc", json{{"reference", "spline"}}), "reference");
  expect_key(error_of("csmc", json{{"mass_scale", 0}}), "mass_scale");
  expect_key(error_of("csmc", json{{"body_mass_scale", {1, 1, 1}}}), "body_mass_scale");
  expect_key(error_of("avsc", json{{"body_inertia_scale", {1, 1, 0, 1}}}), "body_inertia_scale");
  expect_key(error_of("csmc", json{{"wheel_mass_in_cm", 1}}), "wheel_mass_in_cm");
  expect_key(error_of("csmc", json{{"ee_goal_m", {1, 2, 3}}}), "ee_goal_m");
  expect_key(error_of("avsc", json{{"h_max", 0.3}}), "h_max");
  expect_key(error_of("avsc", json{{"T_s", 0.015}}), "T_s");
  expect_key(error_of("avsc", json{{"mu1_deg", -1}}), "mu1_rad");
  expect_key(error_of("asmc", json{{"form", "exact"}}), "form");
  expect_key(error_of("asmc", json{{"norm", "frobenius"}}), "norm");
  expect_key(error_of("asmc", json{{"b1", 1.2}}), "b1");
  expect_key(error_of("asmc", json{{"M", 0.2}}), "M");  // ASMC has no constant gain
  expect_key(error_of("task_space_csmc", json{{"epsilon_r_rad_s", 0.1}}), "epsilon_r_rad_s");
  expect_key(error_of("task_space_csmc", json::object()), "ee_goal_m");  // required in task space
  expect_key(error_of("task_space_csmc", json{{"ee_goal_m", {-1.4, -0.9, 0.45}}, {"goal_deg", {1, 2, 3, 4, 5, 6}}}),
             "goal_rad");
  expect_key(error_of("task_space_csmc", json{{"ee_goal_m", {-1.4, -0.9, 0.45}}, {"reference", "endpoint_quintic"}}),
             "reference");
  {
    json j = load_json("configs/ch4_setpoint_csmc.json");
    j["controllers"][0]["params"].erase("goal_deg");
    std::string message;
    try {
      const Scenario s = parse_scenario(j.dump(), "test_setpoint.json");
      make_controller(s, s.controllers[0]);
    } catch (const ScenarioError& e) {
      message = e.what();
    }
    expect_key(message, "goal_rad");
  }
  EXPECT_EQ(error_of("csmc", json::object()), "");
  EXPECT_EQ(error_of("asmc", json{{"form", "calibrated"}}), "");
  EXPECT_EQ(error_of("avsc", json{{"T_s", 0.02}}), "");
  EXPECT_EQ(error_of("task_space_csmc", json{{"ee_goal_m", {-1.4, -0.9, 0.45}}}), "");
}

TEST(Params, EveryShippedChapter4ScenarioValidates) {
  for (const char* f : {"configs/ch4_setpoint_avsc.json", "configs/ch4_setpoint_csmc.json", "configs/ch4_setpoint_asmc.json",
                        "configs/ch4_tracking_csmc.json", "configs/ch4_tracking_asmc.json", "configs/ch4_tracking_avsc.json",
                        "configs/ch4_task_s1_direct.json", "configs/ch4_task_s1_indirect.json",
                        "configs/ch4_task_s2_direct.json", "configs/ch4_task_s2_indirect.json",
                        "configs/ch4_swap_csmc_to_avsc.json", "configs/ch4_shadow_asmc.json"}) {
    EXPECT_NO_THROW(check_controllers(load_scenario(f))) << f;
  }
}

// The control laws as the runtime steps them (make_controller; one output per controller,
// recycle()d before each compute): after the first steps a step allocates nothing.
TEST(SlidingMode, ControllerStepDoesNotAllocateAfterWarmUp) {
  for (const std::string type : {"csmc", "asmc", "avsc"}) {
    const Scenario s = setpoint_scenario(type, json::object());
    PlantModel plant(s);
    auto law = make_controller(s, s.controllers[0]);
    const PlantSnapshot snap = plant.snapshot();
    ControllerOutput out;
    wire::CommandMsg cmd;  // kept from step to step, as the client and the in-process loop keep theirs
    const std::string run_id = "a run id longer than any short-string buffer", id = "a controller id as long as that";
    for (int k = 0; k < 20; ++k) {
      out.recycle();
      g_allocations = 0;
      g_counting = true;
      law->compute(ControllerInput{k, k * s.dt_s, "p", &snap}, out);
      fill_command(cmd, run_id, id, k, k * 1000, out);
      g_counting = false;
      if (k >= 2) {
        EXPECT_EQ(g_allocations.load(), 0) << type << " step " << k;
      }
    }
    EXPECT_EQ(cmd.header.run_id, run_id);
    EXPECT_EQ(cmd.header.writer_id, id);
    EXPECT_EQ(cmd.header.epoch, 0u);
    EXPECT_EQ(cmd.header.step, 19);
    EXPECT_EQ(cmd.header.t_ns, 19000);
    ASSERT_EQ(cmd.channels.size(), out.channels.size()) << type;
    for (size_t i = 0; i < out.channels.size(); ++i) {
      EXPECT_EQ(cmd.channels[i].channel, out.channels[i].first) << type;
      EXPECT_EQ(cmd.channels[i].values, out.channels[i].second) << type;
    }
    EXPECT_EQ(cmd.diagnostics, out.diagnostics) << type;
    // A recycled output holds exactly what a fresh one would.
    auto a = make_controller(s, s.controllers[0]), b = make_controller(s, s.controllers[0]);
    ControllerOutput reused;
    for (int k = 0; k < 5; ++k) {
      ControllerOutput fresh;
      a->compute(ControllerInput{k, k * s.dt_s, "p", &snap}, fresh);
      reused.recycle();
      b->compute(ControllerInput{k, k * s.dt_s, "p", &snap}, reused);
      EXPECT_EQ(reused.channels, fresh.channels) << type << " step " << k;
      EXPECT_EQ(reused.diagnostics, fresh.diagnostics) << type << " step " << k;
    }
  }
}

}  // namespace
}  // namespace ffsr

// Scenario loading: the default file loads to the expected values, and every kind of bad
// input is rejected with a one-line "FILE: KEY: expected WHAT, got GOT" naming the key.
#include "ffsr/scenario.hpp"
#include "ffsr/divergence.hpp"
#include "ffsr/protocol.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

using ffsr::Scenario;
using ffsr::ScenarioError;
using nlohmann::json;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
const char* const kDefault = "configs/pd_reach.json";
const char* const kFile = "bad.json";

json default_json() {
  std::ifstream in(kDefault);
  if (!in) throw std::runtime_error("cannot open configs/pd_reach.json (run from the project root)");
  return json::parse(in);
}

/// The error message for `text`, or "" if it loads.
std::string error_of_text(const std::string& text) {
  try {
    ffsr::parse_scenario(text, kFile);
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "";
}
std::string error_of(const json& j) { return error_of_text(j.dump()); }

/// The message names the file, then exactly `key`, then "expected ...", on one line.
::testing::AssertionResult RejectedAt(const std::string& message, const std::string& key) {
  if (message.empty()) return ::testing::AssertionFailure() << "accepted, expected an error at " << key;
  const std::string prefix = std::string(kFile) + ": " + key + ": expected ";
  if (message.rfind(prefix, 0) != 0)
    return ::testing::AssertionFailure() << "message \"" << message << "\" does not start with \"" << prefix << "\"";
  if (message.find('\n') != std::string::npos)
    return ::testing::AssertionFailure() << "message spans lines: " << message;
  if (message.find(", got ") == std::string::npos && message.find(", missing") == std::string::npos)
    return ::testing::AssertionFailure() << "message has neither \", got \" nor \", missing\": " << message;
  return ::testing::AssertionSuccess();
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

}  // namespace

// ---------------------------------------------------------------------------------------
// The default file

TEST(ScenarioDefault, LoadsWithExpectedValues) {
  const Scenario s = ffsr::load_scenario(kDefault);
  EXPECT_EQ(s.file, kDefault);
  EXPECT_EQ(s.name, "pd_reach");
  EXPECT_DOUBLE_EQ(s.dt_s, 0.01);
  EXPECT_DOUBLE_EQ(s.max_time_s, 60);

  EXPECT_DOUBLE_EQ(s.robot.base.mass_kg, 100);
  EXPECT_EQ(s.robot.base.inertia_kgm2, (ffsr::Vec3{30, 30, 30}));
  EXPECT_EQ(s.robot.base.joint1_from_com_m, (ffsr::Vec3{0, -0.75, 0}));

  ASSERT_EQ(s.robot.wheels.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const auto& w = s.robot.wheels[i];
    for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(w.axis[k], i == k ? 1.0 : 0.0) << "wheel " << i;
    EXPECT_DOUBLE_EQ(w.mass_kg, 5);
    EXPECT_DOUBLE_EQ(w.spin_inertia_kgm2, 0.3);
    EXPECT_DOUBLE_EQ(w.transverse_inertia_kgm2, 0.3);
    EXPECT_DOUBLE_EQ(w.torque_limit_Nm, 5);
    EXPECT_DOUBLE_EQ(w.speed_limit_rad_s, 600);
  }

  ASSERT_EQ(s.robot.links.size(), 3u);
  EXPECT_EQ(s.robot.links[0].name, "link1");
  EXPECT_EQ(s.robot.links[0].joint_axis, (ffsr::Vec3{0, 1, 0}));
  EXPECT_EQ(s.robot.links[0].com_from_joint_m, (ffsr::Vec3{0, -0.25, 0}));
  EXPECT_EQ(s.robot.links[0].distal_from_com_m, (ffsr::Vec3{0, -0.25, 0}));
  EXPECT_DOUBLE_EQ(s.robot.links[0].mass_kg, 8);
  EXPECT_EQ(s.robot.links[0].inertia_kgm2, (ffsr::Vec3{0.2, 0.0064, 0.2}));
  for (std::size_t i = 1; i < 3; ++i) {
    const auto& l = s.robot.links[i];
    EXPECT_EQ(l.name, "link" + std::to_string(i + 1));
    EXPECT_EQ(l.joint_axis, (ffsr::Vec3{0, 0, 1}));
    EXPECT_EQ(l.com_from_joint_m, (ffsr::Vec3{-0.5, 0, 0}));
    EXPECT_EQ(l.distal_from_com_m, (ffsr::Vec3{-0.5, 0, 0}));
    EXPECT_DOUBLE_EQ(l.mass_kg, 10);
    EXPECT_EQ(l.inertia_kgm2, (ffsr::Vec3{0.008, 0.8, 0.8}));
  }
  for (const auto& l : s.robot.links) EXPECT_DOUBLE_EQ(l.torque_limit_Nm, 10);

  ASSERT_EQ(s.initial.joint_angles_rad.size(), 3u);
  EXPECT_NEAR(s.initial.joint_angles_rad[0], 5 * kDeg, 1e-15);
  EXPECT_NEAR(s.initial.joint_angles_rad[1], 5 * kDeg, 1e-15);
  EXPECT_NEAR(s.initial.joint_angles_rad[2], -10 * kDeg, 1e-15);
  EXPECT_EQ(s.initial.joint_rates_rad_s, (std::vector<double>{0, 0, 0}));
  EXPECT_EQ(s.initial.base_attitude_rad, (ffsr::Vec3{0, 0, 0}));
  EXPECT_EQ(s.initial.euler_sequence, "XYZ");
  EXPECT_EQ(s.initial.wheel_speeds_rad_s, (std::vector<double>{0, 0, 0}));
  EXPECT_TRUE(s.initial.zero_total_momentum);

  EXPECT_EQ(s.plant.integrator, ffsr::IntegratorKind::RungeKuttaMerson);
  EXPECT_DOUBLE_EQ(s.plant.accuracy, 1e-9);
  EXPECT_DOUBLE_EQ(s.plant.fixed_step_s, 0);

  ASSERT_EQ(s.controllers.size(), 2u);
  const ffsr::ControllerSpec* att = s.find_controller("attitude_pd");
  const ffsr::ControllerSpec* jpd = s.find_controller("joint_pd");
  ASSERT_NE(att, nullptr);
  ASSERT_NE(jpd, nullptr);
  EXPECT_EQ(s.find_controller("nope"), nullptr);
  EXPECT_EQ(att->type, "attitude_pd");
  EXPECT_EQ(att->params.at("kp"), (std::vector<double>{200, 200, 200}));
  EXPECT_EQ(att->params.at("kd"), (std::vector<double>{150, 150, 150}));
  EXPECT_EQ(att->params.at("goal_rad"), (std::vector<double>{0, 0, 0}));
  EXPECT_EQ(att->params.count("goal_deg"), 0u);
  EXPECT_EQ(jpd->type, "joint_pd");
  EXPECT_EQ(jpd->params.at("kp"), (std::vector<double>{30, 30, 10}));
  EXPECT_EQ(jpd->params.at("kd"), (std::vector<double>{45, 45, 10}));
  const auto& goal = jpd->params.at("goal_rad");
  ASSERT_EQ(goal.size(), 3u);
  EXPECT_NEAR(goal[0], 20 * kDeg, 1e-15);
  EXPECT_NEAR(goal[1], -30 * kDeg, 1e-15);
  EXPECT_NEAR(goal[2], 40 * kDeg, 1e-15);

  ASSERT_EQ(s.channels.size(), 4u);  // joints, wheels, joint_force, magnetorquers
  EXPECT_EQ(s.channels.at("wheels").name, "wheels");
  EXPECT_EQ(s.channels.at("wheels").fault_policy, ffsr::FaultPolicy::Abort);
  EXPECT_EQ(s.channels.at("joints").fault_policy, ffsr::FaultPolicy::Abort);

  ASSERT_EQ(s.phases.size(), 2u);
  const ffsr::PhaseSpec* reach = s.find_phase("reach");
  const ffsr::PhaseSpec* hold = s.find_phase("hold");
  ASSERT_EQ(reach, &s.phases[0]);
  ASSERT_EQ(hold, &s.phases[1]);
  EXPECT_EQ(s.find_phase("end"), nullptr);
  EXPECT_EQ(reach->assign.at("wheels"), "attitude_pd");
  EXPECT_EQ(reach->assign.at("joints"), "joint_pd");
  EXPECT_TRUE(reach->shadow.empty());
  ASSERT_EQ(reach->exits.size(), 2u);
  EXPECT_EQ(reach->exits[0].to, "hold");
  EXPECT_FALSE(reach->exits[0].after_s.has_value());
  EXPECT_EQ(reach->exits[0].for_steps, 20);
  ASSERT_EQ(reach->exits[0].when.size(), 2u);
  EXPECT_EQ(reach->exits[0].when[0].signal, ffsr::Condition::Signal::EeDistance);
  EXPECT_TRUE(reach->exits[0].when[0].below);
  EXPECT_DOUBLE_EQ(reach->exits[0].when[0].bound, 0.002);
  EXPECT_EQ(reach->exits[0].when[1].signal, ffsr::Condition::Signal::EeSpeed);
  EXPECT_DOUBLE_EQ(reach->exits[0].when[1].bound, 0.001);
  EXPECT_EQ(reach->exits[1].to, "end");
  ASSERT_TRUE(reach->exits[1].after_s.has_value());
  EXPECT_DOUBLE_EQ(*reach->exits[1].after_s, 30);
  EXPECT_EQ(reach->exits[1].for_steps, 1);
  EXPECT_EQ(hold->assign, reach->assign);
  ASSERT_EQ(hold->exits.size(), 1u);
  EXPECT_EQ(hold->exits[0].to, "end");
  EXPECT_DOUBLE_EQ(*hold->exits[0].after_s, 2);

  EXPECT_TRUE(s.schedule.empty());
  EXPECT_DOUBLE_EQ(s.runtime.step_timeout_s, 0.5);
  EXPECT_DOUBLE_EQ(s.runtime.start_timeout_s, 30);
  EXPECT_DOUBLE_EQ(s.runtime.liveliness_lease_s, 0.5);
  EXPECT_EQ(s.runtime.domain_id, 0);

  EXPECT_EQ(ffsr::channel_width(s.robot, "wheels"), 3);
  EXPECT_EQ(ffsr::channel_width(s.robot, "joints"), 3);
  EXPECT_EQ(ffsr::channel_width(s.robot, "thrusters"), -1);
  EXPECT_EQ(ffsr::channel_width(s.robot, "joint_force"), 3);
  EXPECT_EQ(ffsr::channel_width(s.robot, "magnetorquers"), 0);  // no magnetorquers
  EXPECT_EQ(ffsr::known_channels(), (std::vector<std::string>{"joints", "wheels", "joint_force", "magnetorquers"}));
  // joint_force may be left out of a phase: it is then the zero source.
  for (const auto& p : s.phases) EXPECT_EQ(p.assign.at("joint_force"), "$zero");
  EXPECT_NO_THROW(ffsr::check_controller_types(s, {"attitude_pd", "joint_pd"}));
}

TEST(ScenarioDefault, OptionalBlocksTakeDefaults) {
  json j = default_json();
  for (const char* k : {"max_time_s", "initial_state", "plant", "channels", "runtime"}) j.erase(k);
  j["robot"]["links"][0].erase("torque_limit_Nm");
  j["robot"]["links"][1].erase("name");
  const Scenario s = ffsr::parse_scenario(j.dump(), kFile);
  EXPECT_DOUBLE_EQ(s.max_time_s, 60);
  EXPECT_EQ(s.initial.joint_angles_rad, (std::vector<double>{0, 0, 0}));
  EXPECT_EQ(s.initial.joint_rates_rad_s, (std::vector<double>{0, 0, 0}));
  EXPECT_EQ(s.initial.wheel_speeds_rad_s, (std::vector<double>{0, 0, 0}));
  EXPECT_TRUE(s.initial.zero_total_momentum);
  EXPECT_EQ(s.plant.integrator, ffsr::IntegratorKind::RungeKuttaMerson);
  EXPECT_DOUBLE_EQ(s.plant.accuracy, 1e-9);
  EXPECT_EQ(s.channels.size(), 4u);  // joints, wheels, joint_force, magnetorquers
  EXPECT_EQ(s.channels.at("joints").fault_policy, ffsr::FaultPolicy::Abort);
  EXPECT_DOUBLE_EQ(s.runtime.step_timeout_s, 0.5);
  EXPECT_DOUBLE_EQ(s.robot.links[0].torque_limit_Nm, 0);
  EXPECT_EQ(s.robot.links[1].name, "link2");
}

TEST(ScenarioDefault, AxesAreNormalised) {
  json j = default_json();
  j["robot"]["wheels"][0]["axis"] = {3, 0, 4};
  j["robot"]["links"][1]["joint_axis"] = {0, 0, 7};
  const Scenario s = ffsr::parse_scenario(j.dump(), kFile);
  EXPECT_NEAR(s.robot.wheels[0].axis[0], 0.6, 1e-15);
  EXPECT_NEAR(s.robot.wheels[0].axis[1], 0.0, 1e-15);
  EXPECT_NEAR(s.robot.wheels[0].axis[2], 0.8, 1e-15);
  EXPECT_EQ(s.robot.links[1].joint_axis, (ffsr::Vec3{0, 0, 1}));
}

TEST(ScenarioDefault, RadianKeysAndDegreeParams) {
  json j = default_json();
  auto& init = j["initial_state"];
  init.erase("joint_angles_deg");
  init["joint_angles_rad"] = {0.1, 0.2, 0.3};
  init.erase("base_attitude_deg");
  init["base_attitude_rad"] = {0.01, 0.02, 0.03};
  init["euler_sequence"] = "ZYX";
  init["zero_total_momentum"] = false;
  init["base_angular_velocity_deg_s"] = {90, 0, -180};
  init["base_linear_velocity_m_s"] = {0.1, 0, 0};
  j["controllers"][0]["params"]["rate_limit_deg_s"] = 45;
  j["controllers"][0]["params"]["mode"] = "quaternion";
  j["controllers"][0]["params"]["gain"] = 2.5;
  const Scenario s = ffsr::parse_scenario(j.dump(), kFile);
  EXPECT_EQ(s.initial.joint_angles_rad, (std::vector<double>{0.1, 0.2, 0.3}));
  EXPECT_EQ(s.initial.base_attitude_rad, (ffsr::Vec3{0.01, 0.02, 0.03}));
  EXPECT_EQ(s.initial.euler_sequence, "ZYX");
  EXPECT_FALSE(s.initial.zero_total_momentum);
  EXPECT_NEAR(s.initial.base_angular_velocity_rad_s[0], kPi / 2, 1e-15);
  EXPECT_NEAR(s.initial.base_angular_velocity_rad_s[2], -kPi, 1e-15);
  EXPECT_EQ(s.initial.base_linear_velocity_m_s, (ffsr::Vec3{0.1, 0, 0}));
  const auto& c = s.controllers[0];
  ASSERT_EQ(c.params.count("rate_limit_rad_s"), 1u);
  EXPECT_NEAR(c.params.at("rate_limit_rad_s").at(0), kPi / 4, 1e-15);
  EXPECT_EQ(c.params.count("rate_limit_deg_s"), 0u);
  EXPECT_EQ(c.params.at("gain"), (std::vector<double>{2.5}));
  EXPECT_EQ(c.string_params.at("mode"), "quaternion");
}

TEST(ScenarioDefault, ChannelsShadowsAndSchedule) {
  json j = default_json();
  j["controllers"].push_back({{"id", "joint_pd_b"}, {"type", "joint_pd"}});
  j["channels"]["joints"] = {{"fault_policy", "failover"}, {"standby", "joint_pd_b"}};
  j["channels"]["wheels"] = {{"fault_policy", "hold"}};
  j["phases"][0]["shadow"] = {{"joints", json::array({"joint_pd_b"})}};
  j["schedule"] = json::array({{{"step", 300}, {"channel", "joints"}, {"controller", "joint_pd_b"}}});
  j["runtime"]["domain_id"] = 230;
  j["plant"]["integrator"] = "Verlet";
  j["plant"]["fixed_step_s"] = 0.001;
  const Scenario s = ffsr::parse_scenario(j.dump(), kFile);
  EXPECT_EQ(s.channels.at("joints").fault_policy, ffsr::FaultPolicy::Failover);
  EXPECT_EQ(s.channels.at("joints").standby, "joint_pd_b");
  EXPECT_EQ(s.channels.at("wheels").fault_policy, ffsr::FaultPolicy::Hold);
  EXPECT_EQ(s.phases[0].shadow.at("joints"), (std::vector<std::string>{"joint_pd_b"}));
  ASSERT_EQ(s.schedule.size(), 1u);
  EXPECT_EQ(s.schedule[0].step, 300);
  EXPECT_EQ(s.schedule[0].channel, "joints");
  EXPECT_EQ(s.schedule[0].controller, "joint_pd_b");
  EXPECT_EQ(s.runtime.domain_id, 230);
  EXPECT_EQ(s.plant.integrator, ffsr::IntegratorKind::Verlet);
  EXPECT_DOUBLE_EQ(s.plant.fixed_step_s, 0.001);
}

// ---------------------------------------------------------------------------------------
// Files and syntax

TEST(ScenarioFile, MissingFile) {
  const std::string path = "configs/does_not_exist.json";
  try {
    ffsr::load_scenario(path);
    FAIL() << "loaded a missing file";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(std::string(e.what()), path + ": (file): expected a readable file, got No such file or directory");
  }
}

TEST(ScenarioFile, InvalidJson) {
  const std::string m = error_of_text("{\n  \"name\": \"x\",\n  \"dt_s\": ,\n}");
  EXPECT_TRUE(RejectedAt(m, "(json)")) << m;
  EXPECT_TRUE(contains(m, "expected valid JSON, got parse error at line 3, column")) << m;
}

TEST(ScenarioFile, DuplicateKey) {
  std::string text = default_json().dump();
  const std::string from = "\"mass_kg\":100";
  const auto at = text.find(from);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, from.size(), "\"mass_kg\":100,\"mass_kg\":50");
  const std::string m = error_of_text(text);
  EXPECT_TRUE(RejectedAt(m, "robot.base.mass_kg")) << m;
}

TEST(ScenarioFile, HugeNumberIsNotFinite) {
  json j = default_json();
  j["robot"]["base"]["mass_kg"] = 12345.5;
  std::string text = j.dump();
  const auto at = text.find("12345.5");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 7, "1e400");
  const std::string m = error_of_text(text);
  EXPECT_TRUE(RejectedAt(m, "robot.base.mass_kg")) << m;
  EXPECT_TRUE(contains(m, "finite")) << m;

  // Also inside an array: the index is the one being read.
  j = default_json();
  j["robot"]["base"]["inertia_kgm2"] = {30, 12345.5, 30};
  text = j.dump();
  text.replace(text.find("12345.5"), 7, "-1e400");
  const std::string m2 = error_of_text(text);
  EXPECT_TRUE(RejectedAt(m2, "robot.base.inertia_kgm2[1]")) << m2;
}

TEST(ScenarioFile, RootNotAnObject) {
  const std::string m = error_of_text("[1, 2]");
  EXPECT_TRUE(RejectedAt(m, "(root)")) << m;
}

// ---------------------------------------------------------------------------------------
// Values

TEST(ScenarioBad, MissingKey) {
  json j = default_json();
  j["robot"]["base"].erase("mass_kg");
  const std::string m = error_of(j);
  EXPECT_EQ(m, std::string(kFile) + ": robot.base: expected key \"mass_kg\", missing");

  j = default_json();
  j.erase("dt_s");
  EXPECT_TRUE(RejectedAt(error_of(j), "(root)")) << error_of(j);
}

TEST(ScenarioBad, WrongType) {
  json j = default_json();
  j["robot"]["base"]["mass_kg"] = "heavy";
  EXPECT_EQ(error_of(j), std::string(kFile) + ": robot.base.mass_kg: expected a number, got \"heavy\"");

  j = default_json();
  j["robot"]["links"][1]["mass_kg"] = true;
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.links[1].mass_kg")) << error_of(j);
}

TEST(ScenarioBad, NegativeMass) {
  json j = default_json();
  j["robot"]["base"]["mass_kg"] = -3;
  EXPECT_EQ(error_of(j), std::string(kFile) + ": robot.base.mass_kg: expected a positive number, got -3");

  j = default_json();
  j["robot"]["wheels"][2]["mass_kg"] = -1;
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.wheels[2].mass_kg")) << error_of(j);

  j = default_json();
  j["robot"]["wheels"][2]["mass_kg"] = 0;  // a massless wheel is allowed
  EXPECT_EQ(error_of(j), "");
}

TEST(ScenarioBad, ZeroInertia) {
  json j = default_json();
  j["robot"]["links"][1]["inertia_kgm2"] = {0.008, 0, 0.8};
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "robot.links[1].inertia_kgm2[1]")) << m;
  EXPECT_TRUE(contains(m, "expected a positive number, got 0")) << m;

  j = default_json();
  j["robot"]["wheels"][0]["spin_inertia_kgm2"] = 0;
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.wheels[0].spin_inertia_kgm2")) << error_of(j);
}

TEST(ScenarioBad, WrongVectorSize) {
  json j = default_json();
  j["robot"]["base"]["inertia_kgm2"] = {30, 30};
  const std::string m = error_of(j);
  EXPECT_EQ(m, std::string(kFile) + ": robot.base.inertia_kgm2: expected an array of 3 numbers, got [30,30]");

  j = default_json();
  j["initial_state"]["joint_angles_deg"] = {5, 5};
  EXPECT_TRUE(RejectedAt(error_of(j), "initial_state.joint_angles_deg")) << error_of(j);

  j = default_json();
  j["initial_state"]["wheel_speeds_rad_s"] = {0, 0, 0, 0};
  EXPECT_TRUE(RejectedAt(error_of(j), "initial_state.wheel_speeds_rad_s")) << error_of(j);
}

TEST(ScenarioBad, InertiaBreakingTheTriangleInequality) {
  json j = default_json();
  j["robot"]["links"][0]["inertia_kgm2"] = {0.2, 0.01, 0.18};
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "robot.links[0].inertia_kgm2")) << m;
  EXPECT_NE(m.find("triangle inequality"), std::string::npos) << m;
}

TEST(ScenarioBad, ZeroAxis) {
  json j = default_json();
  j["robot"]["links"][2]["joint_axis"] = {0, 0, 0};
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.links[2].joint_axis")) << error_of(j);
}

TEST(ScenarioBad, UnknownKey) {
  json j = default_json();
  j["robot"]["base"]["mas_kg"] = 100;
  EXPECT_EQ(error_of(j), std::string(kFile) +
                             ": robot.base.mas_kg: expected one of mass_kg, inertia_kgm2, joint1_from_com_m, faces, got "
                             "an "
                             "unknown key");

  j = default_json();
  j["_comment"] = "not allowed";
  EXPECT_TRUE(RejectedAt(error_of(j), "_comment")) << error_of(j);

  j = default_json();
  j["phases"][0]["exits"][1]["afterr_s"] = 3;
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[0].exits[1].afterr_s")) << error_of(j);
}

TEST(ScenarioBad, UnknownChannelInAssign) {
  json j = default_json();
  j["phases"][1]["assign"]["thrusters"] = "joint_pd";
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "phases[1].assign.thrusters")) << m;
  EXPECT_TRUE(contains(m, "got an unknown key")) << m;
}

TEST(ScenarioBad, UnknownChannelInChannels) {
  json j = default_json();
  j["channels"]["thrusters"] = {{"fault_policy", "abort"}};
  const std::string m = error_of(j);
  EXPECT_EQ(m, std::string(kFile) + ": channels.thrusters: expected one of joints, wheels, joint_force, magnetorquers, "
                   "got an unknown key");
}

TEST(ScenarioBad, UnknownChannelInSchedule) {
  json j = default_json();
  j["schedule"] = json::array({{{"step", 1}, {"channel", "thrusters"}, {"controller", "joint_pd"}}});
  EXPECT_TRUE(RejectedAt(error_of(j), "schedule[0].channel")) << error_of(j);
}

TEST(ScenarioBad, MissingChannelAssignment) {
  json j = default_json();
  j["phases"][0]["assign"].erase("joints");
  EXPECT_EQ(error_of(j), std::string(kFile) + ": phases[0].assign: expected a controller for channel \"joints\", missing");
}

TEST(ScenarioBad, UnknownControllerInAssign) {
  json j = default_json();
  j["phases"][1]["assign"]["wheels"] = "nope";
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "phases[1].assign.wheels")) << m;
  EXPECT_TRUE(contains(m, "got \"nope\"")) << m;
}

TEST(ScenarioBad, UnknownControllerInShadow) {
  json j = default_json();
  j["phases"][0]["shadow"] = {{"joints", json::array({"nope"})}};
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[0].shadow.joints[0]")) << error_of(j);
}

TEST(ScenarioBad, ShadowIsTheActiveController) {
  json j = default_json();
  j["phases"][0]["shadow"] = {{"joints", json::array({"joint_pd"})}};
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[0].shadow.joints[0]")) << error_of(j);
}

TEST(ScenarioBad, UnknownControllerInSchedule) {
  json j = default_json();
  j["schedule"] = json::array({{{"step", 300}, {"channel", "joints"}, {"controller", "nope"}}});
  EXPECT_TRUE(RejectedAt(error_of(j), "schedule[0].controller")) << error_of(j);

  j["schedule"] = json::array({{{"step", -1}, {"channel", "joints"}, {"controller", "joint_pd"}}});
  EXPECT_TRUE(RejectedAt(error_of(j), "schedule[0].step")) << error_of(j);
}

TEST(ScenarioBad, UnknownControllerInStandby) {
  json j = default_json();
  j["channels"]["joints"] = {{"fault_policy", "failover"}, {"standby", "nope"}};
  EXPECT_TRUE(RejectedAt(error_of(j), "channels.joints.standby")) << error_of(j);
}

TEST(ScenarioBad, StandbyWithoutFailover) {
  json j = default_json();
  j["channels"]["joints"] = {{"fault_policy", "hold"}, {"standby", "joint_pd"}};
  EXPECT_TRUE(RejectedAt(error_of(j), "channels.joints.standby")) << error_of(j);
}

TEST(ScenarioBad, FailoverWithoutStandby) {
  json j = default_json();
  j["channels"]["joints"] = {{"fault_policy", "failover"}};
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "channels.joints")) << m;
  EXPECT_TRUE(contains(m, "\"standby\"")) << m;
}

TEST(ScenarioBad, UnknownFaultPolicy) {
  json j = default_json();
  j["channels"]["wheels"]["fault_policy"] = "panic";
  EXPECT_TRUE(RejectedAt(error_of(j), "channels.wheels.fault_policy")) << error_of(j);
}

TEST(ScenarioBad, DuplicateControllerId) {
  json j = default_json();
  j["controllers"][1]["id"] = "attitude_pd";
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "controllers[1].id")) << m;
  EXPECT_TRUE(contains(m, "controllers[0]")) << m;
}

TEST(ScenarioBad, BadIdCharacters) {
  json j = default_json();
  j["controllers"][0]["id"] = "attitude-pd";
  EXPECT_TRUE(RejectedAt(error_of(j), "controllers[0].id")) << error_of(j);

  j = default_json();
  j["phases"][1]["name"] = "hold on";
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[1].name")) << error_of(j);

  j = default_json();
  j["phases"][1]["name"] = "end";
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[1].name")) << error_of(j);
}

TEST(ScenarioBad, DuplicatePhaseName) {
  json j = default_json();
  j["phases"][1]["name"] = "reach";
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[1].name")) << error_of(j);
}

TEST(ScenarioBad, ExitToUnknownPhase) {
  json j = default_json();
  j["phases"][0]["exits"][1]["to"] = "nowhere";
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "phases[0].exits[1].to")) << m;
  EXPECT_TRUE(contains(m, "got \"nowhere\"")) << m;
}

TEST(ScenarioBad, PhaseWithNoExits) {
  json j = default_json();
  j["phases"][1]["exits"] = json::array();
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[1].exits")) << error_of(j);

  j["phases"][1].erase("exits");
  EXPECT_EQ(error_of(j), std::string(kFile) + ": phases[1]: expected key \"exits\", missing");
}

TEST(ScenarioBad, ExitWithNeitherTimeNorCondition) {
  json j = default_json();
  j["phases"][1]["exits"][0] = {{"to", "end"}};
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[1].exits[0]")) << error_of(j);

  j["phases"][1]["exits"][0] = {{"to", "end"}, {"when", json::array()}};
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[1].exits[0].when")) << error_of(j);

  j["phases"][1]["exits"][0] = {{"to", "end"}, {"after_s", 0}};
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[1].exits[0].after_s")) << error_of(j);

  j = default_json();
  j["phases"][0]["exits"][0]["for_steps"] = 0;
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[0].exits[0].for_steps")) << error_of(j);
  j["phases"][0]["exits"][0]["for_steps"] = 2.5;
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[0].exits[0].for_steps")) << error_of(j);
}

TEST(ScenarioBad, PhaseGraphWithNoWayOut) {
  json j = default_json();
  // reach -> hold (conditions), hold -> reach: a cycle with no "end".
  j["phases"][0]["exits"].erase(1);
  j["phases"][1]["exits"][0]["to"] = "reach";
  const std::string m = error_of(j);
  EXPECT_EQ(m, std::string(kFile) +
                   ": phases: expected a way from phase \"reach\" to \"end\", got a phase graph with no way out");

  // Only "hold" is stuck: it loops on itself, reach still has its own way out.
  j = default_json();
  j["phases"][1]["exits"][0]["to"] = "hold";
  EXPECT_EQ(error_of(j), std::string(kFile) +
                             ": phases: expected a way from phase \"hold\" to \"end\", got a phase graph with no way out");
}

TEST(ScenarioBad, BothDegreesAndRadians) {
  json j = default_json();
  j["initial_state"]["joint_angles_rad"] = {0, 0, 0};
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "initial_state.joint_angles_rad")) << m;
  EXPECT_TRUE(contains(m, "got both")) << m;

  j = default_json();
  j["controllers"][1]["params"]["goal_rad"] = {0, 0, 0};
  EXPECT_TRUE(RejectedAt(error_of(j), "controllers[1].params.goal_rad")) << error_of(j);
}

TEST(ScenarioBad, NonZeroBaseVelocityWithZeroMomentum) {
  json j = default_json();
  j["initial_state"]["base_linear_velocity_m_s"] = {0, 0.1, 0};
  EXPECT_TRUE(RejectedAt(error_of(j), "initial_state.base_linear_velocity_m_s")) << error_of(j);
}

TEST(ScenarioBad, ConditionWithoutBelowOrAbove) {
  json j = default_json();
  j["phases"][0]["exits"][0]["when"][1].erase("below");
  EXPECT_EQ(error_of(j),
            std::string(kFile) + ": phases[0].exits[0].when[1]: expected key \"below\" or \"above\", missing");

  j["phases"][0]["exits"][0]["when"][1]["below"] = 1;
  j["phases"][0]["exits"][0]["when"][1]["above"] = 0;
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[0].exits[0].when[1]")) << error_of(j);
}

TEST(ScenarioBad, EeDistanceWithoutGoal) {
  json j = default_json();
  j["phases"][0]["exits"][0]["when"][0].erase("goal_m");
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "phases[0].exits[0].when[0]")) << m;
  EXPECT_TRUE(contains(m, "goal_m")) << m;
}

TEST(ScenarioBad, UnknownSignal) {
  json j = default_json();
  j["phases"][0]["exits"][0]["when"][1]["signal"] = "ee_speed";
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[0].exits[0].when[1].signal")) << error_of(j);
}

TEST(ScenarioBad, UnknownIntegrator) {
  json j = default_json();
  j["plant"]["integrator"] = "RungeKutta4";
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "plant.integrator")) << m;
  EXPECT_TRUE(contains(m, "RungeKuttaMerson")) << m;
}

TEST(ScenarioBad, RuntimeRanges) {
  json j = default_json();
  j["runtime"]["domain_id"] = 231;
  EXPECT_TRUE(RejectedAt(error_of(j), "runtime.domain_id")) << error_of(j);
  j = default_json();
  j["runtime"]["step_timeout_s"] = 0;
  EXPECT_TRUE(RejectedAt(error_of(j), "runtime.step_timeout_s")) << error_of(j);
}

TEST(ScenarioBad, ParamOfWrongType) {
  json j = default_json();
  j["controllers"][0]["params"]["kp"] = {60, "sixty", 60};
  EXPECT_TRUE(RejectedAt(error_of(j), "controllers[0].params.kp[1]")) << error_of(j);
  j["controllers"][0]["params"]["kp"] = {{"x", 1}};
  EXPECT_TRUE(RejectedAt(error_of(j), "controllers[0].params.kp")) << error_of(j);
}

TEST(ScenarioBad, UnknownControllerType) {
  json j = default_json();
  j["controllers"][1]["type"] = "foo";
  const Scenario s = ffsr::parse_scenario(j.dump(), kFile);  // any non-empty type loads
  try {
    ffsr::check_controller_types(s, {"attitude_pd", "joint_pd"});
    FAIL() << "accepted type foo";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(std::string(e.what()),
              std::string(kFile) + ": controllers[1].type: expected one of attitude_pd, joint_pd, got \"foo\"");
  }
}

// ---------------------------------------------------------------------------------------
// Limits: no file can crash the loader, make a path outside the results folder, or overflow t_ns

namespace {
/// `depth` arrays around a number, as text: a DOM that deep could not even be destroyed.
std::string nested(std::size_t depth) { return std::string(depth, '[') + "1" + std::string(depth, ']'); }
std::string repeated(const std::string& s, std::size_t n) {
  std::string out;
  for (std::size_t i = 0; i < n; ++i) out += s;
  return out;
}
}  // namespace

TEST(ScenarioLimits, NestingDeeperThanTheLimitIsRefusedAtTheLevelThatExceedsIt) {
  const std::size_t limit = ffsr::kMaxNestingDepth;
  std::string text = default_json().dump();
  const std::string from = "\"name\":\"pd_reach\"";
  const auto at = text.find(from);
  ASSERT_NE(at, std::string::npos);
  // "name" is one level down from the root object: its arrays make levels 2, 3, ...
  auto with_name = [&](const std::string& value) { return std::string(text).replace(at, from.size(), "\"name\":" + value); };
  const std::string deepest_key = "name" + repeated("[0]", limit - 1);  // the array at level `limit` + 1

  std::string m = error_of_text(with_name(nested(limit - 1)));
  EXPECT_TRUE(RejectedAt(m, "name")) << m;  // deep enough to parse, then not a name
  EXPECT_FALSE(contains(m, "nested")) << m;
  for (std::size_t depth : {limit, std::size_t{200000}}) {
    m = error_of_text(with_name(nested(depth)));
    EXPECT_TRUE(RejectedAt(m, deepest_key)) << m;
    EXPECT_TRUE(contains(m, "expected arrays and objects nested at most 64 deep")) << m;
  }
  m = error_of_text(nested(200000));
  EXPECT_TRUE(RejectedAt(m, repeated("[0]", limit))) << m;
}

TEST(ScenarioLimits, RunNameIsSafeInAPath) {
  for (const std::string& bad : std::vector<std::string>{"", "../x", "a/b", ".hidden", "a\nb", "a b", "na\xc3\xafve", std::string(65, 'a')}) {
    json j = default_json();
    j["name"] = bad;
    const std::string m = error_of(j);
    EXPECT_TRUE(RejectedAt(m, "name")) << m;
    EXPECT_TRUE(contains(m, "expected a name of letters, digits, _, . and - (1 to 64 characters, not starting with .)")) << m;
  }
  for (const std::string& good : std::vector<std::string>{"pd_reach", "run-1.v2_A", "x.", std::string(64, 'a')}) {
    json j = default_json();
    j["name"] = good;
    EXPECT_EQ(error_of(j), "") << good;
  }
}

TEST(ScenarioLimits, IdsBecomeFileNamesAndAreBounded) {
  json j = default_json();
  j["controllers"][0]["id"] = std::string(65, 'a');
  EXPECT_TRUE(RejectedAt(error_of(j), "controllers[0].id")) << error_of(j);
  j = default_json();
  j["robot"]["links"][0]["name"] = std::string(65, 'l');
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.links[0].name")) << error_of(j);
}

TEST(ScenarioLimits, IntegersAsLargeAsTwoToThe63AreOutOfRangeNotWrappedAround) {
  // 2^63 is LONG_MAX + 1: as a double it once passed the range test and was cast to LONG_MIN.
  for (double step : {9223372036854775808.0, -9223372036854775808.0, 1e19, 2.5}) {
    json j = default_json();
    j["schedule"] = json::array({{{"step", step}, {"channel", "joints"}, {"controller", "joint_pd"}}});
    EXPECT_TRUE(RejectedAt(error_of(j), "schedule[0].step")) << step << ": " << error_of(j);
  }
  json j = default_json();
  j["schedule"] = json::array({{{"step", 9.2e18}, {"channel", "joints"}, {"controller", "joint_pd"}}});
  EXPECT_EQ(ffsr::parse_scenario(j.dump(), kFile).schedule[0].step, 9200000000000000000L);
}

TEST(ScenarioLimits, AxesOfHugeOrTinyComponentsAreNormalisedNotCalledZero) {
  json j = default_json();
  j["robot"]["wheels"][0]["axis"] = {1e300, 0, 1e300};  // squares overflow to inf
  j["robot"]["wheels"][1]["axis"] = {0, 1e-300, 0};      // squares underflow to 0
  const Scenario s = ffsr::parse_scenario(j.dump(), kFile);
  EXPECT_NEAR(s.robot.wheels[0].axis[0], std::sqrt(0.5), 1e-15);
  EXPECT_NEAR(s.robot.wheels[0].axis[2], std::sqrt(0.5), 1e-15);
  EXPECT_EQ(s.robot.wheels[1].axis, (ffsr::Vec3{0, 1, 0}));
}

TEST(ScenarioLimits, LongKeysAndTokensAreCutInTheMessage) {
  const std::string longest = std::string(57, 'k') + "...";  // 60 characters
  json j = default_json();
  j[std::string(100000, 'k')] = 1;
  std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, longest)) << m.substr(0, 200);
  EXPECT_LT(m.size(), 300u);

  std::string text = default_json().dump();
  text.insert(text.find("\"pd_reach\"") + 1, std::string(100000, 's') + "\\q");  // an invalid escape
  m = error_of_text(text);
  EXPECT_TRUE(RejectedAt(m, "(json)")) << m.substr(0, 200);
  EXPECT_TRUE(contains(m, "last read: '\"" + std::string(56, 's') + "...'")) << m.substr(0, 300);
  EXPECT_LT(m.size(), 300u);

  text = default_json().dump();
  const auto at = text.find("\"dt_s\":") + 7;
  text.replace(at, text.find(',', at) - at, std::string(100000, '9') + "e99999");
  m = error_of_text(text);
  EXPECT_TRUE(RejectedAt(m, "dt_s")) << m.substr(0, 200);
  EXPECT_EQ(m, std::string(kFile) + ": dt_s: expected a finite number, got " + std::string(57, '9') + "...");
}

TEST(ScenarioLimits, TimesThatGiveNoStepOrOverflowTNsAreRefusedAtTheirKey) {
  auto with = [](const std::string& key, double value, bool drop_max = false) {
    json j = default_json();
    j[key] = value;
    if (drop_max) j.erase("max_time_s");
    return error_of(j);
  };
  EXPECT_TRUE(RejectedAt(with("dt_s", 1e-10), "dt_s")) << with("dt_s", 1e-10);         // rounds to 0 ns
  EXPECT_TRUE(RejectedAt(with("dt_s", 1e10), "max_time_s")) << with("dt_s", 1e10);     // 0 steps
  EXPECT_TRUE(RejectedAt(with("dt_s", 100, true), "dt_s")) << with("dt_s", 100, true);  // past the default 60 s
  EXPECT_TRUE(contains(with("dt_s", 100, true), "at most max_time_s (60.0 s, the default)")) << with("dt_s", 100, true);
  EXPECT_TRUE(RejectedAt(with("max_time_s", 0.001), "max_time_s")) << with("max_time_s", 0.001);
  EXPECT_TRUE(RejectedAt(with("max_time_s", 1e10), "max_time_s")) << with("max_time_s", 1e10);
  EXPECT_EQ(with("max_time_s", 0.01), "");  // exactly one step

  // At the bounds, the step past the end is still a whole, positive number of nanoseconds.
  json j = default_json();
  j["dt_s"] = ffsr::kMinStepS;
  j["max_time_s"] = ffsr::kMaxTimeS;
  const Scenario s = ffsr::parse_scenario(j.dump(), kFile);
  const auto past_end = static_cast<int64_t>(s.max_time_s / s.dt_s) + 2;
  EXPECT_EQ(ffsr::step_time_ns(past_end, s.dt_s), past_end);
}

// ---------------------------------------------------------------------------------------
// The target, the contact, the latch and the Chapter 5 guards

namespace {
json ex1_json() {
  std::ifstream in("configs/ch5_ex1_capture.json");
  if (!in) throw std::runtime_error("cannot open configs/ch5_ex1_capture.json (run from the project root)");
  return json::parse(in);
}
}  // namespace

TEST(ScenarioTarget, Example1LoadsWithTheTablesValues) {
  const Scenario s = ffsr::load_scenario("configs/ch5_ex1_capture.json");
  ASSERT_TRUE(s.target.has_value());
  EXPECT_DOUBLE_EQ(s.target->mass_kg, 80);
  EXPECT_EQ(s.target->inertia_kgm2, (ffsr::Vec3{25, 25, 25}));
  EXPECT_TRUE(s.target->grapple_at_end_effector);
  EXPECT_EQ(s.target->grapple_point_m, (ffsr::Vec3{1, -0.5, 0}));
  EXPECT_EQ(s.target->surface_normal, (ffsr::Vec3{1, 0, 0}));
  EXPECT_EQ(s.target->contact.model, ffsr::ContactSpec::Model::Spring);
  EXPECT_DOUBLE_EQ(s.target->contact.stiffness_N_m, 50);
  EXPECT_EQ(s.plant.base_disturbance_torque_Nm, (ffsr::Vec3{0, 0, 0.1}));
  ASSERT_EQ(s.phases.size(), 3u);
  EXPECT_FALSE(s.phases[0].attach_target);
  EXPECT_TRUE(s.phases[2].attach_target);
  EXPECT_LT(s.target->latch.max_distance_m, 0);  // no envelope: the latch closes at once
  EXPECT_DOUBLE_EQ(s.target->latch.hold_s, 0);
}

TEST(ScenarioTarget, ScrewAndMissionLoad) {
  const Scenario screw = ffsr::load_scenario("configs/ch5_ex2_screw_k400.json");
  EXPECT_EQ(screw.target->contact.model, ffsr::ContactSpec::Model::Screw);
  EXPECT_DOUBLE_EQ(screw.target->contact.pitch_m, 0.0015);
  EXPECT_DOUBLE_EQ(screw.target->contact.friction_coefficient, 0.2);
  EXPECT_DOUBLE_EQ(screw.target->contact.screw_diameter_m, 0.02);
  const Scenario mission = ffsr::load_scenario("configs/ch5_mission.json");
  EXPECT_FALSE(mission.target->grapple_at_end_effector);
  EXPECT_DOUBLE_EQ(mission.target->latch.hold_s, 1.0);
  EXPECT_EQ(mission.phases[0].exits[0].when[0].signal, ffsr::Condition::Signal::EeToGrappleDistance);
  EXPECT_EQ(mission.phases[2].exits[0].when[0].signal, ffsr::Condition::Signal::TargetAttached);
}

TEST(ScenarioTarget, RobotAloneHasNoTarget) {
  const Scenario s = ffsr::load_scenario(kDefault);
  EXPECT_FALSE(s.target.has_value());
  EXPECT_EQ(s.plant.base_disturbance_torque_Nm, (ffsr::Vec3{0, 0, 0}));
  for (const auto& p : s.phases) EXPECT_FALSE(p.attach_target);
}

TEST(ScenarioTarget, BadTargetKeysAreNamed) {
  json j = ex1_json();
  j["target"]["mass_kg"] = -80;
  EXPECT_TRUE(RejectedAt(error_of(j), "target.mass_kg")) << error_of(j);
  j = ex1_json();
  j["target"]["inertia_kgm2"] = {25, 25, 80};
  EXPECT_TRUE(RejectedAt(error_of(j), "target.inertia_kgm2")) << error_of(j);
  j = ex1_json();
  j["target"]["position_m"] = {1, 2, 3};  // with grapple_at_end_effector
  EXPECT_TRUE(RejectedAt(error_of(j), "target.position_m")) << error_of(j);
  j = ex1_json();
  j["target"].erase("grapple_at_end_effector");
  EXPECT_TRUE(RejectedAt(error_of(j), "target")) << error_of(j);
  EXPECT_TRUE(contains(error_of(j), "position_m")) << error_of(j);
  j = ex1_json();
  j["target"]["surface_normal"] = {0, 0, 0};
  EXPECT_TRUE(RejectedAt(error_of(j), "target.surface_normal")) << error_of(j);
  j = ex1_json();
  j["target"]["grapple_pt_m"] = {1, 0, 0};
  EXPECT_TRUE(RejectedAt(error_of(j), "target.grapple_pt_m")) << error_of(j);
  j = ex1_json();
  j["target"]["contact"]["model"] = "glue";
  EXPECT_TRUE(RejectedAt(error_of(j), "target.contact.model")) << error_of(j);
  j = ex1_json();
  j["target"]["contact"]["stiffness_N_m"] = 0;
  EXPECT_TRUE(RejectedAt(error_of(j), "target.contact.stiffness_N_m")) << error_of(j);
  j = ex1_json();
  j["target"]["contact"]["pitch_m"] = 0.0015;  // a screw key on a spring
  EXPECT_TRUE(RejectedAt(error_of(j), "target.contact.pitch_m")) << error_of(j);
  j = ex1_json();
  j["target"]["contact"] = {{"model", "screw"}, {"stiffness_N_m", 400}, {"pitch_m", 0.0015}, {"screw_diameter_m", 0.02}};
  EXPECT_EQ(error_of(j), std::string(kFile) + ": target.contact: expected key \"friction_coefficient\", missing");
  j = ex1_json();
  j["target"]["latch"] = {{"max_distance_m", -1}};
  EXPECT_TRUE(RejectedAt(error_of(j), "target.latch.max_distance_m")) << error_of(j);
  j = ex1_json();
  j["plant"]["base_disturbance_torque_Nm"] = {0, 0.1};
  EXPECT_TRUE(RejectedAt(error_of(j), "plant.base_disturbance_torque_Nm")) << error_of(j);
  j = ex1_json();
  j["phases"][2]["attach_target"] = "yes";
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[2].attach_target")) << error_of(j);
}

TEST(ScenarioTarget, TargetSignalsAndLatchNeedATarget) {
  json j = default_json();
  j["phases"][0]["exits"][0]["when"][1] = {{"signal", "contact_force_N"}, {"below", 0.1}};
  std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "phases[0].exits[0].when[1].signal")) << m;
  EXPECT_TRUE(contains(m, "no \\\"target\\\"") || contains(m, "no \"target\"")) << m;
  j = default_json();
  j["phases"][1]["attach_target"] = true;
  m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "phases[1].attach_target")) << m;
  // With a target every new signal loads.
  j = ex1_json();
  for (const char* signal : {"ee_to_grapple_distance_m", "ee_to_grapple_speed_m_s", "contact_force_N", "target_attached",
                             "insertion_depth_m", "target_rate_rad_s"}) {
    j["phases"][0]["exits"][0] = {{"to", "rigid_connection"}, {"when", {{{"signal", signal}, {"above", 0.5}}}}};
    EXPECT_EQ(error_of(j), "") << signal;
  }
}

TEST(ScenarioPlant, DivergenceBoundsDefaultAndValidate) {
  const Scenario d = ffsr::load_scenario(kDefault);
  EXPECT_DOUBLE_EQ(d.plant.max_base_rate_rad_s, 10);
  EXPECT_DOUBLE_EQ(d.plant.max_joint_rate_rad_s, 200);
  EXPECT_DOUBLE_EQ(d.plant.max_wheel_speed_rad_s, 0);  // 2 x each wheel's speed limit
  json j = default_json();
  j["plant"]["max_base_rate_rad_s"] = 2;
  j["plant"]["max_joint_rate_rad_s"] = 3;
  j["plant"]["max_wheel_speed_rad_s"] = 4;
  const Scenario s = ffsr::parse_scenario(j.dump(), kFile);
  EXPECT_DOUBLE_EQ(s.plant.max_base_rate_rad_s, 2);
  EXPECT_DOUBLE_EQ(s.plant.max_joint_rate_rad_s, 3);
  EXPECT_DOUBLE_EQ(s.plant.max_wheel_speed_rad_s, 4);
  for (const char* key : {"max_base_rate_rad_s", "max_joint_rate_rad_s", "max_wheel_speed_rad_s"}) {
    for (const json& bad : {json(0), json(-1), json("10")}) {
      j = default_json();
      j["plant"][key] = bad;
      EXPECT_TRUE(RejectedAt(error_of(j), std::string("plant.") + key)) << error_of(j);
    }
  }
}

TEST(ScenarioPlant, DivergenceNamesTheQuantityAndTheBound) {
  const Scenario s = ffsr::load_scenario(kDefault);
  ffsr::PlantSnapshot p;
  p.joint_angles_rad = p.joint_rates_rad_s = std::vector<double>(s.robot.links.size(), 0.0);
  p.wheel_angles_rad = p.wheel_speeds_rad_s = std::vector<double>(s.robot.wheels.size(), 0.0);
  EXPECT_FALSE(ffsr::check_divergence(s, p, 7));
  p.base_angular_velocity_rad_s = {6, 8, 0};  // |w| = 10: at the bound, not past it
  EXPECT_FALSE(ffsr::check_divergence(s, p, 7));
  p.base_angular_velocity_rad_s = {6, 8, 1};
  auto d = ffsr::check_divergence(s, p, 7);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->quantity, "base_rate");
  EXPECT_EQ(d->step, 7);
  EXPECT_EQ(d->bound_key, "plant.max_base_rate_rad_s");
  EXPECT_EQ(d->message(), "plant diverged at step 7: base_rate = 10.0499, past the bound 10 (plant.max_base_rate_rad_s)");
  p.base_angular_velocity_rad_s = {0, 0, 0};
  p.wheel_speeds_rad_s[1] = -2 * s.robot.wheels[1].speed_limit_rad_s - 1;  // the default: twice the speed limit
  d = ffsr::check_divergence(s, p, 8);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->quantity, "wheel_speed_2");
  EXPECT_DOUBLE_EQ(d->bound, 2 * s.robot.wheels[1].speed_limit_rad_s);
  p.joint_rates_rad_s[2] = std::nan("");  // not finite comes first, whatever else is past its bound
  d = ffsr::check_divergence(s, p, 9);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->quantity, "joint_rate_3");
  EXPECT_EQ(d->message(), "plant diverged at step 9: joint_rate_3 = nan, not finite");
  auto back = ffsr::Divergence::from_fields(d->fields());
  ASSERT_TRUE(back);
  back->step = 9;  // the event's header carries the step
  EXPECT_EQ(back->message(), d->message());
}

// ---------------------------------------------------------------------------------------
// The spacecraft description (Chapter 3): appendages on prescribed hinges, DC-motor wheels,
// magnetorquers, the orbit environment, the plant's form.

namespace {

const char* const kCh3 = "configs/ch3_b_cimsmc.json";

json ch3_json() {
  std::ifstream in(kCh3);
  if (!in) throw std::runtime_error("cannot open configs/ch3_b_cimsmc.json (run from the project root)");
  return json::parse(in);
}

json& profile_of(json& j) { return j["robot"]["appendages"][0]["profile"]; }

}  // namespace

TEST(ScenarioSpacecraft, Chapter3LoadsWithTheDefaultsValues) {
  const Scenario s = ffsr::load_scenario(kCh3);
  EXPECT_EQ(s.name, "ch3_b_cimsmc");
  EXPECT_DOUBLE_EQ(s.dt_s, 0.1);
  EXPECT_DOUBLE_EQ(s.max_time_s, 4000);
  EXPECT_TRUE(s.robot.links.empty());
  EXPECT_DOUBLE_EQ(s.robot.base.mass_kg, 1828.2);
  EXPECT_EQ(s.robot.base.inertia_kgm2, (ffsr::Vec3{9051.5, 10423.1, 7610.4}));
  ASSERT_EQ(s.robot.base.faces.size(), 1u);
  EXPECT_EQ(s.robot.base.faces[0].centre_m, (ffsr::Vec3{3, 0, 0}));
  EXPECT_EQ(s.robot.base.faces[0].normal, (ffsr::Vec3{1, 0, 0}));
  EXPECT_DOUBLE_EQ(s.robot.base.faces[0].area_m2, 3);

  ASSERT_EQ(s.robot.appendages.size(), 1u);
  const ffsr::AppendageSpec& b2 = s.robot.appendages[0];
  EXPECT_EQ(b2.name, "trailing_half");
  EXPECT_DOUBLE_EQ(b2.mass_kg, 1828.2);
  EXPECT_EQ(b2.hinge_from_base_com_m, (ffsr::Vec3{-3, 0, -0.5}));
  EXPECT_EQ(b2.hinge_axis, (ffsr::Vec3{0, 1, 0}));
  EXPECT_EQ(b2.com_from_hinge_m, (ffsr::Vec3{3, 0, -0.5}));
  EXPECT_EQ(b2.profile.shape, "smooth");
  EXPECT_DOUBLE_EQ(b2.profile.start_s, 0);
  EXPECT_DOUBLE_EQ(b2.profile.duration_s, 4000);
  EXPECT_DOUBLE_EQ(b2.profile.initial_angle_rad, 0);
  EXPECT_DOUBLE_EQ(b2.profile.final_angle_rad, kPi);
  ASSERT_EQ(b2.faces.size(), 2u);
  EXPECT_DOUBLE_EQ(b2.faces[1].area_m2, 18);

  // The pyramid of wheel_distribution_matrix (alpha 45 deg, beta 54.74 deg), each with Table 3.2's motor.
  ASSERT_EQ(s.robot.wheels.size(), 4u);
  const double sb = std::sin(54.74 * kDeg), cb = std::cos(54.74 * kDeg), c45 = std::cos(45 * kDeg);
  const double signs[4][2] = {{1, 1}, {-1, 1}, {-1, -1}, {1, -1}};
  for (std::size_t i = 0; i < 4; ++i) {
    const ffsr::WheelSpec& w = s.robot.wheels[i];
    EXPECT_NEAR(w.axis[0], signs[i][0] * c45 * sb, 1e-12) << "wheel " << i;
    EXPECT_NEAR(w.axis[1], signs[i][1] * c45 * sb, 1e-12) << "wheel " << i;
    EXPECT_NEAR(w.axis[2], cb, 1e-12) << "wheel " << i;
    EXPECT_DOUBLE_EQ(w.spin_inertia_kgm2, 0.1);
    EXPECT_DOUBLE_EQ(w.torque_limit_Nm, 0);
    EXPECT_DOUBLE_EQ(w.speed_limit_rad_s, 0);
    ASSERT_TRUE(w.motor.has_value()) << "wheel " << i;
    EXPECT_DOUBLE_EQ(w.motor->resistance_ohm, 1.3);
    EXPECT_DOUBLE_EQ(w.motor->inductance_H, 1e-4);
    EXPECT_DOUBLE_EQ(w.motor->torque_constant_Nm_A, 0.031);
    EXPECT_DOUBLE_EQ(w.motor->velocity_constant_V_s, 0.031);
    EXPECT_DOUBLE_EQ(w.motor->voltage_limit_V, 12);
    EXPECT_DOUBLE_EQ(w.motor->current_loop_bandwidth_hz, 1000);
    EXPECT_TRUE(w.motor->acr_anti_windup);
  }
  ASSERT_TRUE(s.robot.magnetorquers.has_value());
  EXPECT_DOUBLE_EQ(s.robot.magnetorquers->dipole_limit_A_m2, 0);

  ASSERT_TRUE(s.environment.orbit.has_value());
  EXPECT_DOUBLE_EQ(s.environment.orbit->altitude_m, 470e3);
  EXPECT_DOUBLE_EQ(s.environment.orbit->earth_radius_m, 6378.137e3);
  EXPECT_DOUBLE_EQ(s.environment.orbit->inclination_rad, 83 * kDeg);
  EXPECT_DOUBLE_EQ(s.environment.orbit->rate_rad_s, 0.0011);
  EXPECT_DOUBLE_EQ(s.environment.orbit->time_since_ascending_node_s, 0);
  EXPECT_TRUE(s.environment.gravity_gradient);
  EXPECT_TRUE(s.environment.aerodynamics);
  EXPECT_TRUE(s.environment.magnetic_field);
  EXPECT_DOUBLE_EQ(s.environment.atmospheric_density_kg_m3, 1.14e-12);
  EXPECT_DOUBLE_EQ(s.environment.earth_dipole_T_m3, 7.9e15);

  EXPECT_EQ(s.initial.attitude_reference, "orbit");
  EXPECT_EQ(s.initial.euler_sequence, "ZYX");
  EXPECT_DOUBLE_EQ(s.initial.base_attitude_rad[0], 5 * kDeg);
  EXPECT_DOUBLE_EQ(s.initial.base_attitude_rad[1], 3 * kDeg);
  EXPECT_DOUBLE_EQ(s.initial.base_attitude_rad[2], -5 * kDeg);
  EXPECT_FALSE(s.initial.zero_total_momentum);
  EXPECT_TRUE(s.initial.joint_angles_rad.empty());
  EXPECT_EQ(s.initial.wheel_speeds_rad_s, std::vector<double>(4, 0.0));

  EXPECT_EQ(s.plant.form, ffsr::PlantForm::Multibody);
  EXPECT_DOUBLE_EQ(s.plant.accuracy, 1e-8);
  ASSERT_EQ(s.phases.size(), 1u);
  EXPECT_EQ(s.phases[0].assign.at("wheels"), "attitude");
  EXPECT_EQ(s.phases[0].assign.at(ffsr::kMagnetorquerChannel), "unloading");
  EXPECT_EQ(s.phases[0].assign.at("joints"), ffsr::kUnassignedZero);
  EXPECT_EQ(ffsr::channel_width(s.robot, ffsr::kMagnetorquerChannel), 3);
  EXPECT_TRUE(ffsr::has_spacecraft_block(s));
  ASSERT_EQ(s.controllers.size(), 2u);
  EXPECT_EQ(s.controllers[0].type, "ch3_cimsmc");
  EXPECT_EQ(s.controllers[1].params.at("gain"), std::vector<double>{0.001});
}

TEST(ScenarioSpacecraft, EveryChapter3ScenarioLoads) {
  for (const char* name : {"ch3_a_smc", "ch3_b_cimsmc", "ch3_c_tvimsmc", "ch3_d_sqc2s_small", "ch3_e_sqc2s_large",
                           "ch3_b_cimsmc_thesis_form"}) {
    const std::string path = std::string("configs/") + name + ".json";
    Scenario s;
    ASSERT_NO_THROW(s = ffsr::load_scenario(path)) << path;
    EXPECT_EQ(s.name, name);
    EXPECT_EQ(s.plant.form, std::string(name) == "ch3_b_cimsmc_thesis_form" ? ffsr::PlantForm::VaryingInertia
                                                                              : ffsr::PlantForm::Multibody)
        << path;
  }
  EXPECT_EQ(ffsr::load_scenario("configs/ch3_d_sqc2s_small.json").controllers[0].params.at("delta_bar_Nm"),
            (std::vector<double>{0.005, 0.005, 0.005}));
  EXPECT_EQ(ffsr::load_scenario("configs/ch3_e_sqc2s_large.json").controllers[0].params.at("delta_bar_Nm"),
            (std::vector<double>{5, 5, 5}));
}

TEST(ScenarioSpacecraft, DefaultsOfTheOptionalKeys) {
  json j = ch3_json();
  for (auto& w : j["robot"]["wheels"]) {
    w.erase("torque_limit_Nm");
    w.erase("speed_limit_rad_s");
    w["motor"] = json::object();
  }
  json& prof = profile_of(j);
  prof.erase("shape");
  prof.erase("start_s");
  prof.erase("initial_angle_deg");
  j["robot"]["appendages"][0].erase("name");
  j["robot"]["appendages"][0].erase("faces");
  j["environment"]["orbit"] = json::object();
  j["robot"].erase("links");
  const Scenario s = ffsr::parse_scenario(j.dump(), kFile);
  EXPECT_EQ(s.robot.wheels[0].motor->resistance_ohm, ffsr::DcMotorSpec{}.resistance_ohm);
  EXPECT_DOUBLE_EQ(s.robot.wheels[0].torque_limit_Nm, 0);
  EXPECT_EQ(s.robot.appendages[0].name, "appendage1");
  EXPECT_TRUE(s.robot.appendages[0].faces.empty());
  EXPECT_EQ(s.robot.appendages[0].profile.shape, "smooth");
  EXPECT_DOUBLE_EQ(s.robot.appendages[0].profile.initial_angle_rad, 0);
  EXPECT_DOUBLE_EQ(s.environment.orbit->inclination_rad, ffsr::OrbitSpec{}.inclination_rad);

  // Chapters 4 and 5: no environment, inertial attitude, multibody, no spacecraft block.
  const Scenario d = ffsr::load_scenario(kDefault);
  EXPECT_FALSE(d.environment.orbit.has_value());
  EXPECT_FALSE(d.environment.gravity_gradient || d.environment.aerodynamics || d.environment.magnetic_field);
  EXPECT_EQ(d.initial.attitude_reference, "inertial");
  EXPECT_EQ(d.plant.form, ffsr::PlantForm::Multibody);
  EXPECT_TRUE(d.robot.appendages.empty());
  EXPECT_FALSE(d.robot.magnetorquers.has_value());
  for (const auto& w : d.robot.wheels) EXPECT_FALSE(w.motor.has_value());
  EXPECT_FALSE(ffsr::has_spacecraft_block(d));
}

TEST(ScenarioSpacecraft, ZeroLengthWheelAxis) {
  json j = ch3_json();
  j["robot"]["wheels"][1]["axis"] = {0, 0, 0};
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.wheels[1].axis")) << error_of(j);
  json d = default_json();
  d["robot"]["wheels"][0]["axis"] = {0, 0, 0};
  EXPECT_TRUE(RejectedAt(error_of(d), "robot.wheels[0].axis")) << error_of(d);
}

TEST(ScenarioSpacecraft, NegativeMotorResistance) {
  json j = ch3_json();
  j["robot"]["wheels"][2]["motor"]["resistance_ohm"] = -1.3;
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "robot.wheels[2].motor.resistance_ohm")) << m;
  EXPECT_TRUE(contains(m, "a positive number")) << m;
}

TEST(ScenarioSpacecraft, BadMotorValues) {
  for (const char* key : {"inductance_H", "torque_constant_Nm_A", "velocity_constant_V_s", "voltage_limit_V",
                          "current_loop_bandwidth_hz"}) {
    json j = ch3_json();
    j["robot"]["wheels"][0]["motor"][key] = 0;
    EXPECT_TRUE(RejectedAt(error_of(j), std::string("robot.wheels[0].motor.") + key)) << error_of(j);
  }
  json j = ch3_json();
  j["robot"]["wheels"][3]["motor"]["damping_Nms"] = -0.1;
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.wheels[3].motor.damping_Nms")) << error_of(j);
  j = ch3_json();
  j["robot"]["wheels"][3]["motor"]["acr_anti_windup"] = 1;
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.wheels[3].motor.acr_anti_windup")) << error_of(j);
}

TEST(ScenarioSpacecraft, MotorWheelWithALimit) {
  json j = ch3_json();
  j["robot"]["wheels"][0]["torque_limit_Nm"] = 0.2;
  std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "robot.wheels[0].torque_limit_Nm")) << m;
  EXPECT_TRUE(contains(m, "motor's own limits")) << m;
  j = ch3_json();
  j["robot"]["wheels"][3]["speed_limit_rad_s"] = 300;
  m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "robot.wheels[3].speed_limit_rad_s")) << m;
  // Without a motor both limits stay required and positive.
  j = ch3_json();
  j["robot"]["wheels"][1].erase("motor");
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.wheels[1].torque_limit_Nm")) << error_of(j);
}

TEST(ScenarioSpacecraft, ProfileAngleOutsideZeroTo180) {
  json j = ch3_json();
  profile_of(j)["final_angle_deg"] = 190;
  std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "robot.appendages[0].profile.final_angle_deg")) << m;
  EXPECT_TRUE(contains(m, "expected an angle in [0, 180] deg, got 190")) << m;
  j = ch3_json();
  profile_of(j)["initial_angle_deg"] = -5;
  m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "robot.appendages[0].profile.initial_angle_deg")) << m;
  EXPECT_TRUE(contains(m, "an angle in [0, 180] deg")) << m;
}

TEST(ScenarioSpacecraft, ProfileDurationZero) {
  json j = ch3_json();
  profile_of(j)["duration_s"] = 0;
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.appendages[0].profile.duration_s")) << error_of(j);
  j = ch3_json();
  profile_of(j)["start_s"] = -1;
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.appendages[0].profile.start_s")) << error_of(j);
}

TEST(ScenarioSpacecraft, ProfileUnknownShape) {
  json j = ch3_json();
  profile_of(j)["shape"] = "cubic";
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "robot.appendages[0].profile.shape")) << m;
  EXPECT_TRUE(contains(m, "one of smooth, linear")) << m;
}

TEST(ScenarioSpacecraft, BadAppendageAndFaceValues) {
  json j = ch3_json();
  j["robot"]["appendages"][0]["hinge_axis"] = {0, 0, 0};
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.appendages[0].hinge_axis")) << error_of(j);
  j = ch3_json();
  j["robot"]["appendages"][0]["mass_kg"] = 0;
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.appendages[0].mass_kg")) << error_of(j);
  j = ch3_json();
  j["robot"]["appendages"][0]["inertia_kgm2"] = {1, 1, 3};
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.appendages[0].inertia_kgm2")) << error_of(j);
  j = ch3_json();
  j["robot"]["appendages"].push_back(j["robot"]["appendages"][0]);
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.appendages[1].name")) << error_of(j);
  j = ch3_json();
  j["robot"]["appendages"][0].erase("profile");
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.appendages[0]")) << error_of(j);
  j = ch3_json();
  j["robot"]["base"]["faces"][0]["normal"] = {0, 0, 0};
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.base.faces[0].normal")) << error_of(j);
  j = ch3_json();
  j["robot"]["appendages"][0]["faces"][1]["area_m2"] = 0;
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.appendages[0].faces[1].area_m2")) << error_of(j);
  j = ch3_json();
  j["robot"]["base"]["faces"][0]["normal"] = {0, 0, 2};
  EXPECT_EQ(ffsr::parse_scenario(j.dump(), kFile).robot.base.faces[0].normal, (ffsr::Vec3{0, 0, 1}));
}

TEST(ScenarioSpacecraft, UnknownKeysInTheNewObjects) {
  const std::vector<std::pair<std::vector<std::string>, std::string>> objects = {
      {{"robot", "base", "faces", "0"}, "robot.base.faces[0].colour"},
      {{"robot", "appendages", "0"}, "robot.appendages[0].colour"},
      {{"robot", "appendages", "0", "profile"}, "robot.appendages[0].profile.colour"},
      {{"robot", "wheels", "2", "motor"}, "robot.wheels[2].motor.colour"},
      {{"robot", "magnetorquers"}, "robot.magnetorquers.colour"},
      {{"environment"}, "environment.colour"},
      {{"environment", "orbit"}, "environment.orbit.colour"},
  };
  for (const auto& [path, key] : objects) {
    json j = ch3_json();
    json* at = &j;
    for (const std::string& k : path) at = at->is_array() ? &(*at)[std::stoul(k)] : &(*at)[k];
    (*at)["colour"] = 1;
    const std::string m = error_of(j);
    EXPECT_TRUE(RejectedAt(m, key)) << m;
    EXPECT_TRUE(contains(m, "an unknown key")) << m;
  }
}

TEST(ScenarioSpacecraft, EnvironmentTermWithoutAnOrbit) {
  for (const char* term : {"gravity_gradient", "aerodynamics", "magnetic_field"}) {
    json j = ch3_json();
    j["environment"].erase("orbit");
    for (const char* other : {"gravity_gradient", "aerodynamics", "magnetic_field"}) j["environment"][other] = false;
    j["environment"][term] = true;
    const std::string m = error_of(j);
    EXPECT_TRUE(RejectedAt(m, std::string("environment.") + term)) << m;
    EXPECT_TRUE(contains(m, "environment.orbit")) << m;
  }
}

TEST(ScenarioSpacecraft, BadOrbitAndEnvironmentValues) {
  for (const char* key : {"altitude_m", "earth_radius_m", "rate_rad_s"}) {
    json j = ch3_json();
    j["environment"]["orbit"][key] = 0;
    EXPECT_TRUE(RejectedAt(error_of(j), std::string("environment.orbit.") + key)) << error_of(j);
  }
  json j = ch3_json();
  j["environment"]["orbit"]["inclination_deg"] = 200;
  EXPECT_TRUE(RejectedAt(error_of(j), "environment.orbit.inclination_deg")) << error_of(j);
  j = ch3_json();
  j["environment"]["atmospheric_density_kg_m3"] = -1e-12;
  EXPECT_TRUE(RejectedAt(error_of(j), "environment.atmospheric_density_kg_m3")) << error_of(j);
  j = ch3_json();
  j["environment"]["earth_dipole_T_m3"] = 0;
  EXPECT_TRUE(RejectedAt(error_of(j), "environment.earth_dipole_T_m3")) << error_of(j);
  j = ch3_json();
  j["environment"]["gravity_gradient"] = "yes";
  EXPECT_TRUE(RejectedAt(error_of(j), "environment.gravity_gradient")) << error_of(j);
}

TEST(ScenarioSpacecraft, MagnetorquersWithoutTheField) {
  json j = ch3_json();
  j["environment"]["magnetic_field"] = false;
  std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "robot.magnetorquers")) << m;
  EXPECT_TRUE(contains(m, "magnetorquers need environment.magnetic_field")) << m;
  j = ch3_json();
  j["robot"]["magnetorquers"]["dipole_limit_A_m2"] = -1;
  EXPECT_TRUE(RejectedAt(error_of(j), "robot.magnetorquers.dipole_limit_A_m2")) << error_of(j);
}

TEST(ScenarioSpacecraft, OrbitAttitudeReferenceNeedsAnOrbitAndNoZeroMomentum) {
  json j = ch3_json();
  j["environment"] = json::object();
  j["robot"].erase("magnetorquers");
  std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "initial_state.attitude_reference")) << m;
  EXPECT_TRUE(contains(m, "environment.orbit")) << m;
  j = ch3_json();
  j["initial_state"]["zero_total_momentum"] = true;
  EXPECT_TRUE(RejectedAt(error_of(j), "initial_state.zero_total_momentum")) << error_of(j);
  j = ch3_json();
  j["initial_state"].erase("zero_total_momentum");
  m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "initial_state.attitude_reference")) << m;
  EXPECT_TRUE(contains(m, "zero_total_momentum")) << m;
  j = ch3_json();
  j["initial_state"]["attitude_reference"] = "body";
  EXPECT_TRUE(RejectedAt(error_of(j), "initial_state.attitude_reference")) << error_of(j);
}

TEST(ScenarioSpacecraft, VaryingInertiaWithAnArm) {
  json j = default_json();
  j["plant"]["form"] = "varying_inertia";
  const std::string m = error_of(j);
  EXPECT_TRUE(RejectedAt(m, "plant.form")) << m;
  EXPECT_TRUE(contains(m, "arm")) << m;
  j = ch3_json();
  j["plant"]["form"] = "varying_inertia";
  j["target"] = json::parse(R"({"mass_kg": 80, "inertia_kgm2": [25, 25, 25], "position_m": [3, 0, 0],
                                "grapple_point_m": [1, 0, 0], "contact": {"model": "spring", "stiffness_N_m": 50}})");
  EXPECT_TRUE(RejectedAt(error_of(j), "plant.form")) << error_of(j);
  EXPECT_TRUE(contains(error_of(j), "target")) << error_of(j);
  j = ch3_json();
  j["plant"]["form"] = "rigid";
  EXPECT_TRUE(RejectedAt(error_of(j), "plant.form")) << error_of(j);
}

TEST(ScenarioSpacecraft, ArmSignalsWithoutLinks) {
  for (const char* signal : {"ee_speed_m_s", "joint_rate_rad_s"}) {
    json j = ch3_json();
    j["phases"][0]["exits"].push_back({{"to", "end"}, {"when", {{{"signal", signal}, {"below", 1}}}}});
    const std::string m = error_of(j);
    EXPECT_TRUE(RejectedAt(m, "phases[0].exits[1].when[0].signal")) << m;
    EXPECT_TRUE(contains(m, "needs no arm")) << m;
  }
  json j = ch3_json();
  j["phases"][0]["exits"][0]["when"] = {{{"signal", "ee_distance_m"}, {"goal_m", {0, 0, 0}}, {"below", 1}}};
  EXPECT_TRUE(RejectedAt(error_of(j), "phases[0].exits[0].when[0].signal")) << error_of(j);
  j = ch3_json();  // a signal of the base is fine
  j["phases"][0]["exits"][0]["when"] = {{{"signal", "base_rate_rad_s"}, {"below", 1}}};
  EXPECT_EQ(error_of(j), "");
}

TEST(ScenarioSpacecraft, ArmKeysWithAndWithoutLinks) {
  json d = default_json();  // an arm still needs joint1_from_com_m
  d["robot"]["base"].erase("joint1_from_com_m");
  EXPECT_TRUE(RejectedAt(error_of(d), "robot.base")) << error_of(d);
  d = default_json();  // and a robot without links may still not have an empty wheel list
  d["robot"]["wheels"] = json::array();
  EXPECT_TRUE(RejectedAt(error_of(d), "robot.wheels")) << error_of(d);
  json j = ch3_json();  // a target needs an arm
  const json target = json::parse(R"({"mass_kg": 80, "inertia_kgm2": [25, 25, 25], "position_m": [3, 0, 0],
                                      "grapple_point_m": [1, 0, 0], "contact": {"model": "spring", "stiffness_N_m": 50}})");
  j["target"] = target;
  EXPECT_TRUE(RejectedAt(error_of(j), "target")) << error_of(j);
  j = ch3_json();  // an empty links array is the same as none
  j["robot"]["links"] = json::array();
  EXPECT_EQ(error_of(j), "");
}

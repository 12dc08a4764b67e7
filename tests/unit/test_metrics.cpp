// Metrics: the scenario's `metrics` load into typed specs (bad entries refused at their key),
// and the evaluator gives each kind's number from state.csv rows, null where it is undefined.
#include "ffsr/metrics.hpp"
#include "ffsr/scenario.hpp"
#include "ffsr/state_columns.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

using ffsr::MetricSpec;
using nlohmann::json;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

json default_json() {
  std::ifstream in("configs/pd_reach.json");
  if (!in) throw std::runtime_error("cannot open configs/pd_reach.json (run from the project root)");
  return json::parse(in);
}

ffsr::Scenario with_metrics(const json& metrics) {
  json j = default_json();
  j["metrics"] = metrics;
  return ffsr::parse_scenario(j.dump(), "m.json");
}

std::string error_of(const json& metrics) {
  try {
    with_metrics(metrics);
  } catch (const ffsr::ScenarioError& e) {
    return e.what();
  }
  return "";
}

bool starts_with(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

// A small state.csv: 11 rows, t = 0..1 s (dt 0.1), phase "a" to t = 0.5, then "b".
// x falls 1.0, 0.9, ..., 0.0; y is 0 except 5 at t = 0.3; flag is 1 at t = 0.2 and 0.3.
std::string csv() {
  std::ostringstream s;
  s << "t {s},step {1},phase {name},x {m},y {m},flag {1}\n";
  for (int k = 0; k <= 10; ++k)
    s << k * 0.1 << "," << k << "," << (k <= 5 ? "a" : "b") << "," << 1.0 - 0.1 * k << "," << (k == 3 ? 5 : 0) << ","
      << (k == 2 || k == 3 ? 1 : 0) << "\n";
  return s.str();
}

MetricSpec spec(const std::string& name, MetricSpec::Kind kind, std::vector<std::string> columns,
                std::vector<double> goals = {}) {
  MetricSpec m;
  m.name = name;
  m.kind = kind;
  m.columns = std::move(columns);
  m.goals = std::move(goals);
  return m;
}

json evaluate(const std::vector<MetricSpec>& ms, const std::string& text = csv()) {
  std::istringstream in(text);
  return ffsr::evaluate_metrics(ms, in, 0.1);
}

using K = MetricSpec::Kind;

}  // namespace

TEST(MetricsEvaluate, SettlingTimeIsTheStartOfTheLastStretchInTheBand) {
  MetricSpec m = spec("s", K::SettlingTime, {"x"}, {0.0});
  m.band = 0.35;  // |x| <= 0.35 from t = 0.7 (x = 0.3) on; 0.65 at t = 0.35 is outside
  EXPECT_NEAR(evaluate({m})["s"].get<double>(), 0.7, 1e-12);
}

TEST(MetricsEvaluate, SettlingTimeOfSeveralColumnsIsTheLatest) {
  MetricSpec m = spec("s", K::SettlingTime, {"x", "y"}, {0.0, 0.0});
  m.band = 0.95;  // x from t = 0.1 on, y from t = 0.4 (after its spike): the latest, 0.4
  EXPECT_NEAR(evaluate({m})["s"].get<double>(), 0.4, 1e-12);
}

TEST(MetricsEvaluate, SettlingTimeIsNullWhenOutsideTheBandAtTheEnd) {
  MetricSpec m = spec("s", K::SettlingTime, {"x"}, {1.0});
  m.band = 0.05;  // only t = 0 is within 0.05 of 1
  EXPECT_TRUE(evaluate({m})["s"].is_null());
}

TEST(MetricsEvaluate, SettlingTimeAlwaysInTheBandIsTheFirstRowSelected) {
  MetricSpec m = spec("s", K::SettlingTime, {"x"}, {0.5});
  m.band = 1.0;
  m.from_s = 0.3;
  EXPECT_NEAR(evaluate({m})["s"].get<double>(), 0.3, 1e-12);
}

TEST(MetricsEvaluate, MaximaOfValueAbsoluteValueAndError) {
  const json v = evaluate({spec("max_x", K::Max, {"x"}), spec("max_abs_x", K::MaxAbs, {"x"}),
                           spec("max_err", K::MaxError, {"x"}, {0.8}), spec("max_y", K::Max, {"y"})});
  EXPECT_NEAR(v["max_x"].get<double>(), 1.0, 1e-12);
  EXPECT_NEAR(v["max_abs_x"].get<double>(), 1.0, 1e-12);
  EXPECT_NEAR(v["max_err"].get<double>(), 0.8, 1e-12);  // |0 - 0.8| at the end
  EXPECT_EQ(v["max_y"].get<double>(), 5.0);
}

TEST(MetricsEvaluate, TimeSaturatedCountsRowsWithAFlagOrAtTheLimit) {
  MetricSpec flags = spec("flag", K::TimeSaturated, {"flag"});
  MetricSpec limit = spec("limit", K::TimeSaturated, {"x"});
  limit.limit = 0.75;  // x = 1.0, 0.9, 0.8 (0.7 is below; 1 - 0.3 rounds below 0.75 too)
  const json v = evaluate({flags, limit});
  EXPECT_NEAR(v["flag"].get<double>(), 0.2, 1e-12);
  EXPECT_NEAR(v["limit"].get<double>(), 0.3, 1e-12);
}

TEST(MetricsEvaluate, RmsOfTheColumnAndOfItsErrorToAGoal) {
  const json v = evaluate({spec("rms_y", K::Rms, {"y"}), spec("rms_x", K::Rms, {"x"}, {1.0})});
  EXPECT_NEAR(v["rms_y"].get<double>(), std::sqrt(25.0 / 11), 1e-12);
  double sum = 0;
  for (int k = 0; k <= 10; ++k) sum += (0.1 * k) * (0.1 * k);
  EXPECT_NEAR(v["rms_x"].get<double>(), std::sqrt(sum / 11), 1e-12);
}

TEST(MetricsEvaluate, FinalValueAndFinalError) {
  const json v = evaluate({spec("final_x", K::Final, {"x"}), spec("final_err", K::Final, {"x"}, {0.25})});
  EXPECT_NEAR(v["final_x"].get<double>(), 0.0, 1e-12);
  EXPECT_NEAR(v["final_err"].get<double>(), -0.25, 1e-12);
}

TEST(MetricsEvaluate, APhaseSelectsItsRowsOnly) {
  MetricSpec max_b = spec("max_b", K::Max, {"x"});
  max_b.phase = "b";  // t = 0.6..1.0
  MetricSpec final_a = spec("final_a", K::Final, {"x"});
  final_a.phase = "a";  // last row of a: t = 0.5
  MetricSpec sat_b = spec("sat_b", K::TimeSaturated, {"flag"});
  sat_b.phase = "b";
  const json v = evaluate({max_b, final_a, sat_b});
  EXPECT_NEAR(v["max_b"].get<double>(), 0.4, 1e-12);
  EXPECT_NEAR(v["final_a"].get<double>(), 0.5, 1e-12);
  EXPECT_EQ(v["sat_b"].get<double>(), 0.0);
}

TEST(MetricsEvaluate, ATimeWindowIncludesBothEnds) {
  MetricSpec m = spec("rms", K::Rms, {"y"});
  m.from_s = 0.3;
  m.to_s = 0.4;  // the rows at 0.3 (y = 5) and 0.4 (y = 0)
  MetricSpec f = spec("final", K::Final, {"x"});
  f.to_s = 0.3;
  const json v = evaluate({m, f});
  EXPECT_NEAR(v["rms"].get<double>(), std::sqrt(25.0 / 2), 1e-12);
  EXPECT_NEAR(v["final"].get<double>(), 0.7, 1e-12);
}

TEST(MetricsEvaluate, PhaseAndWindowTogetherSelectingNothingGiveNull) {
  MetricSpec m = spec("max", K::Max, {"x"});
  m.phase = "a";
  m.from_s = 0.8;
  const json v = evaluate({m});
  ASSERT_TRUE(v.contains("max"));
  EXPECT_TRUE(v["max"].is_null());
}

TEST(MetricsEvaluate, ANonFiniteValueGivesNullNotAWrongMaximum) {
  std::string text = csv();
  text += "1.1,11,b,nan,0,0\n1.2,12,b,-1,0,0\n";  // a NaN before a smaller value: std::max would hide it
  const json v = evaluate({spec("max", K::Max, {"x"}), spec("final", K::Final, {"x"})}, text);
  EXPECT_TRUE(v["max"].is_null());
  EXPECT_EQ(v["final"].get<double>(), -1.0);
}

TEST(MetricsEvaluate, NoMetricsIsAnEmptyObjectAndAMissingFileGivesNulls) {
  EXPECT_EQ(ffsr::evaluate_metrics({}, std::string("/nonexistent/state.csv"), 0.1), json::object());
  const json v = ffsr::evaluate_metrics({spec("m", K::Max, {"x"})}, std::string("/nonexistent/state.csv"), 0.1);
  EXPECT_EQ(v, (json{{"m", nullptr}}));
}

TEST(MetricsEvaluate, BaseEulerAnglesComeFromTheQuaternionInTheScenariosSequence) {
  // A base turned by Rx(0.1) Ry(-0.2) Rz(0.3) (intrinsic X-Y'-Z''): its quaternion is the
  // product of the three half-angle quaternions.
  const double a = 0.1, b = -0.2, c = 0.3;
  const double qx[4] = {std::cos(a / 2), std::sin(a / 2), 0, 0}, qy[4] = {std::cos(b / 2), 0, std::sin(b / 2), 0},
               qz[4] = {std::cos(c / 2), 0, 0, std::sin(c / 2)};
  auto mul = [](const double* p, const double* q, double* r) {
    r[0] = p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3];
    r[1] = p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2];
    r[2] = p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1];
    r[3] = p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0];
  };
  double xy[4], xyz[4], zy[4], zyx[4];
  mul(qx, qy, xy);
  mul(xy, qz, xyz);
  mul(qz, qy, zy);
  mul(zy, qx, zyx);
  for (const auto& [sequence, q] : {std::pair<std::string, const double*>{"XYZ", xyz}, {"ZYX", zyx}}) {
    std::ostringstream text;
    text.precision(17);
    text << "t {s},base_qw {1},base_qx {1},base_qy {1},base_qz {1}\n0," << q[0] << "," << q[1] << "," << q[2] << "," << q[3] << "\n";
    std::vector<MetricSpec> ms;
    for (int k = 1; k <= 3; ++k) {
      ms.push_back(spec("e" + std::to_string(k), K::Final, {"base_euler_" + std::to_string(k)}));
      ms.back().euler_sequence = sequence;
    }
    std::istringstream in(text.str());
    const json v = ffsr::evaluate_metrics(ms, in, 0.1);
    EXPECT_NEAR(v["e1"].get<double>(), a, 1e-12) << sequence;
    EXPECT_NEAR(v["e2"].get<double>(), b, 1e-12) << sequence;
    EXPECT_NEAR(v["e3"].get<double>(), c, 1e-12) << sequence;
  }
}

TEST(MetricsEvaluate, ADiagnosticsColumnIsReadFromItsControllersFile) {
  const std::string dir = ::testing::TempDir() + "metrics_diag";
  std::system(("mkdir -p " + dir).c_str());
  std::ofstream(dir + "/state.csv") << csv();
  std::ofstream(dir + "/diagnostics_law.csv") << "t {s},step {1},role {name},force_error {N}\n0,0,active,0.3\n0.1,1,active,-0.4\n";
  MetricSpec state = spec("x_max", K::Max, {"x"}), diag = spec("f_rms", K::Rms, {"force_error"}), lost = spec("g", K::Max, {"nothing"});
  diag.source = lost.source = "law";
  const json v = ffsr::evaluate_metrics({state, diag, lost}, dir + "/state.csv", 0.1);
  EXPECT_DOUBLE_EQ(v["x_max"].get<double>(), 1.0);
  EXPECT_NEAR(v["f_rms"].get<double>(), std::sqrt((0.09 + 0.16) / 2), 1e-15);
  EXPECT_TRUE(v["g"].is_null());  // a name the law does not write
}

TEST(MetricsLoad, EulerAndDiagnosticsColumnsLoadAndBadOnesAreRefused) {
  const auto s = with_metrics(json::array({json{{"name", "a"}, {"kind", "final"}, {"column", "base_euler_2"}},
                                           json{{"name", "f"}, {"kind", "rms"}, {"column", "joint_pd.error_1"}, {"to_s", 1}}}));
  ASSERT_EQ(s.metrics.size(), 2u);
  EXPECT_EQ(s.metrics[0].source, "");
  EXPECT_EQ(s.metrics[0].euler_sequence, s.initial.euler_sequence);
  EXPECT_EQ(s.metrics[1].source, "joint_pd");
  EXPECT_EQ(s.metrics[1].columns, std::vector<std::string>{"error_1"});
  EXPECT_NE(error_of(json::array({json{{"name", "f"}, {"kind", "rms"}, {"column", "nobody.error_1"}}}))
                .find("metrics[0].column: expected CONTROLLER.NAME of a controller of the scenario"),
            std::string::npos);
  EXPECT_NE(error_of(json::array({json{{"name", "f"}, {"kind", "rms"}, {"column", "joint_pd.e"}, {"phase", "reach"}}}))
                .find("metrics[0].phase: expected no phase for a diagnostics column"),
            std::string::npos);
  EXPECT_NE(error_of(json::array({json{{"name", "f"}, {"kind", "settling_time"}, {"columns", {"joint_angle_1", "joint_pd.e"}},
                                       {"goal", 0}, {"band", 1}}}))
                .find("metrics[0].columns[1]: expected a column of the same file as the first (state.csv)"),
            std::string::npos);
}

TEST(MetricsLoad, EveryKindLoadsWithItsKeys) {
  const ffsr::Scenario s = with_metrics(json::array({
      {{"name", "settle"}, {"kind", "settling_time"}, {"columns", {"joint_angle_1", "joint_angle_2"}},
       {"goal_deg", {10, 20}}, {"band_deg", 0.05}, {"phase", "reach"}, {"from_s", 1}, {"to_s", 2}},
      {{"name", "peak"}, {"kind", "max_abs"}, {"column", "joint_rate_1"}},
      {{"name", "sat"}, {"kind", "time_saturated"}, {"columns", {"wheel_torque_saturated_1", "joint_torque_saturated_2"}}},
      {{"name", "at_limit"}, {"kind", "time_saturated"}, {"column", "wheel_torque_1"}, {"limit", 0.2}},
      {{"name", "rms"}, {"kind", "rms"}, {"column", "ee_x"}, {"goal", 0.5}},
      {{"name", "last"}, {"kind", "final"}, {"column", "ee_y"}},
  }));
  ASSERT_EQ(s.metrics.size(), 6u);
  EXPECT_EQ(s.metrics[0].kind, K::SettlingTime);
  ASSERT_EQ(s.metrics[0].goals.size(), 2u);
  EXPECT_DOUBLE_EQ(s.metrics[0].goals[1], 20 * kDeg);
  EXPECT_DOUBLE_EQ(s.metrics[0].band, 0.05 * kDeg);
  EXPECT_EQ(s.metrics[0].phase, "reach");
  EXPECT_EQ(*s.metrics[0].to_s, 2.0);
  EXPECT_EQ(s.metrics[1].kind, K::MaxAbs);
  EXPECT_EQ(s.metrics[2].columns.size(), 2u);
  EXPECT_EQ(s.metrics[3].limit, 0.2);
  EXPECT_TRUE(s.metrics[5].goals.empty());
}

TEST(MetricsLoad, BadEntriesAreRefusedAtTheirKey) {
  const auto rejected = [](const json& entry, const std::string& key, const std::string& part) {
    const std::string e = error_of(json::array({{{"name", "ok"}, {"kind", "final"}, {"column", "ee_x"}}, entry}));
    EXPECT_TRUE(starts_with(e, "m.json: " + key + ": expected ")) << e;
    EXPECT_NE(e.find(part), std::string::npos) << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  };
  rejected({{"name", "a"}, {"kind", "mean"}, {"column", "ee_x"}}, "metrics[1].kind", "one of settling_time, max,");
  rejected({{"name", "a"}, {"kind", "max"}, {"column", "qq"}}, "metrics[1].column",
           "a state.csv column (one of t, step, base_qw,");
  // A long header offers the columns of the same first word, and the message stays short.
  rejected({{"name", "a"}, {"kind", "max"}, {"column", "wheel_torq_1"}}, "metrics[1].column",
           "(one of wheel_angle_1, wheel_angle_2, wheel_angle_3, wheel_speed_1,");
  rejected({{"name", "a"}, {"kind", "max"}, {"column", "wheel_torq_1"}}, "metrics[1].column", "in all: the state.csv header");
  rejected({{"name", "a"}, {"kind", "max"}, {"column", "phase"}}, "metrics[1].column", "got \"phase\"");
  rejected({{"name", "a"}, {"kind", "max_error"}, {"column", "ee_x"}}, "metrics[1]", "key \"goal\"");
  rejected({{"name", "a"}, {"kind", "settling_time"}, {"column", "ee_x"}, {"goal", 0}, {"band", 0}}, "metrics[1].band",
           "a positive number");
  rejected({{"name", "a"}, {"kind", "settling_time"}, {"column", "ee_x"}, {"goal", 0}}, "metrics[1]", "key \"band\"");
  rejected({{"name", "a"}, {"kind", "final"}, {"column", "ee_x"}, {"phase", "nope"}}, "metrics[1].phase",
           "a phase name (one of reach, hold)");
  rejected({{"name", "a"}, {"kind", "max"}, {"column", "ee_x"}, {"band", 1}}, "metrics[1].band", "one of name, kind,");
  rejected({{"name", "a"}, {"kind", "max"}, {"columns", {"ee_x"}}}, "metrics[1].columns", "an unknown key");
  rejected({{"name", "a"}, {"kind", "time_saturated"}, {"column", "ee_x"}}, "metrics[1].column",
           "a saturation flag column (one of joint_torque_saturated_1");
  rejected({{"name", "a"}, {"kind", "settling_time"}, {"columns", {"ee_x", "ee_y"}}, {"goal", {1, 2, 3}}, {"band", 1}},
           "metrics[1].goal", "one per column");
  rejected({{"name", "a"}, {"kind", "final"}, {"column", "ee_x"}, {"from_s", 2}, {"to_s", 1}}, "metrics[1].to_s",
           "a time after from_s");
  rejected({{"name", "ok"}, {"kind", "final"}, {"column", "ee_x"}}, "metrics[1].name", "a name not used by metrics[0]");
  rejected({{"name", "a"}, {"kind", "final"}, {"column", "ee_x"}, {"goal", 1}, {"goal_deg", 1}}, "metrics[1].goal_deg",
           "only one of goal, goal_deg");
}

TEST(MetricsLoad, NoMetricsKeyIsNoMetrics) {
  EXPECT_TRUE(ffsr::parse_scenario(default_json().dump(), "m.json").metrics.empty());
}

TEST(StateColumns, TheNamesAreTheHeaderWithoutUnits) {
  const ffsr::Scenario s = ffsr::parse_scenario(default_json().dump(), "m.json");
  const auto names = ffsr::state_column_names(s);
  const std::string header = ffsr::state_csv_header(s);
  ASSERT_GE(names.size(), 3u);
  EXPECT_EQ(names[0], "t");
  EXPECT_EQ(names[2], "phase");
  EXPECT_EQ(std::count(header.begin(), header.end(), ',') + 1, static_cast<long>(names.size()));
}

#include "ffsr/metrics.hpp"

#include <algorithm>
#include <array>
#include <optional>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>

namespace ffsr {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// t = k dt_s counts whole nanoseconds: a window bound within half of one is on it.
constexpr double kTimeSlackS = 0.5e-9;

/// The running state of one metric over the rows it selects.
struct Accumulator {
  const MetricSpec* spec = nullptr;
  std::vector<int> cells;   // the columns' indices in a row
  long rows = 0;
  double value = kNaN;      // max, final
  double sum = 0;           // rms: sum of squares; time_saturated: rows at the limit
  bool in_band = false;     // settling_time: the last row was in the band
  double since = kNaN;      // settling_time: the first row of the present stretch in the band

  double goal(std::size_t i) const {
    if (spec->goals.empty()) return 0;
    return spec->goals[std::min(i, spec->goals.size() - 1)];
  }

  void add(double t, const std::vector<double>& x) {
    using K = MetricSpec::Kind;
    const bool first = rows++ == 0;
    switch (spec->kind) {
      case K::SettlingTime: {
        bool inside = true;
        for (std::size_t i = 0; i < x.size(); ++i) inside = inside && std::abs(x[i] - goal(i)) <= spec->band;
        if (inside && !in_band) since = t;
        in_band = inside;
        break;
      }
      case K::Max:
      case K::MaxAbs:
      case K::MaxError: {
        const double v = spec->kind == K::Max ? x[0] : spec->kind == K::MaxAbs ? std::abs(x[0]) : std::abs(x[0] - goal(0));
        // NaN poisons the maximum (std::max would drop it depending on the order).
        if (first) value = v;
        else if (std::isnan(value) || std::isnan(v)) value = kNaN;
        else value = std::max(value, v);
        break;
      }
      case K::TimeSaturated: {
        bool at = false;
        for (double v : x) at = at || (spec->limit > 0 ? std::abs(v) >= spec->limit : v != 0);
        if (at) sum += 1;
        break;
      }
      case K::Rms:
        sum += (x[0] - goal(0)) * (x[0] - goal(0));
        break;
      case K::Final:
        value = x[0] - goal(0);
        break;
    }
  }

  double result(double dt_s) const {
    using K = MetricSpec::Kind;
    if (rows == 0) return kNaN;
    switch (spec->kind) {
      case K::SettlingTime: return in_band ? since : kNaN;
      case K::TimeSaturated: return sum * dt_s;
      case K::Rms: return std::sqrt(sum / static_cast<double>(rows));
      default: return value;
    }
  }
};

/// The cells of one CSV line.
void split(const std::string& line, std::vector<std::string_view>& cells) {
  cells.clear();
  std::size_t start = 0;
  for (;;) {
    const std::size_t end = line.find(',', start);
    cells.emplace_back(line.data() + start, (end == std::string::npos ? line.size() : end) - start);
    if (end == std::string::npos) return;
    start = end + 1;
  }
}

/// The base's Euler angles from its quaternion (base -> inertial), in the scenario's intrinsic
/// sequence, the plant's base_attitude(): "XYZ" R = Rx(a) Ry(b) Rz(c), "ZYX" R = Rz(c) Ry(b) Rx(a).
std::array<double, 3> euler_angles(double w, double x, double y, double z, const std::string& sequence) {
  const double r00 = 1 - 2 * (y * y + z * z), r01 = 2 * (x * y - w * z), r02 = 2 * (x * z + w * y);
  const double r10 = 2 * (x * y + w * z), r12 = 2 * (y * z - w * x);
  const double r20 = 2 * (x * z - w * y), r21 = 2 * (y * z + w * x), r22 = 1 - 2 * (x * x + y * y);
  if (sequence == "ZYX") return {std::atan2(r21, r22), -std::asin(std::clamp(r20, -1.0, 1.0)), std::atan2(r10, r00)};
  return {std::atan2(-r12, r22), std::asin(std::clamp(r02, -1.0, 1.0)), std::atan2(-r01, r00)};
}

// A cell index for a derived column: base_euler_1..3 are kEuler - 0..2.
constexpr int kEuler = -2;

double number(std::string_view cell) {
  double v = kNaN;
  // from_chars reads "nan" and "inf" too; an empty or broken cell stays NaN.
  const auto [ptr, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), v);
  return ec == std::errc() && ptr == cell.data() + cell.size() ? v : kNaN;
}

}  // namespace

nlohmann::json evaluate_metrics(const std::vector<MetricSpec>& metrics, std::istream& state_csv, double dt_s) {
  nlohmann::json out = nlohmann::json::object();
  std::string line;
  std::vector<std::string_view> cells;
  std::map<std::string, int> index;
  if (std::getline(state_csv, line)) {
    split(line, cells);
    for (std::size_t i = 0; i < cells.size(); ++i) {
      const std::string_view c = cells[i];
      index[std::string(c.substr(0, c.find(" {")))] = static_cast<int>(i);
    }
  }
  std::vector<Accumulator> acc;
  for (const MetricSpec& m : metrics) {
    Accumulator a;
    a.spec = &m;
    for (const auto& c : m.columns) {
      const bool euler = !index.count(c) && c.size() == 12 && c.rfind("base_euler_", 0) == 0 && c[11] >= '1' && c[11] <= '3';
      a.cells.push_back(index.count(c) ? index[c] : euler ? kEuler - (c[11] - '1') : -1);
    }
    acc.push_back(a);
  }
  const auto cell_of = [&](const char* name) { return index.count(name) ? index[name] : -1; };
  const int qw = cell_of("base_qw"), qx = cell_of("base_qx"), qy = cell_of("base_qy"), qz = cell_of("base_qz");
  const int t_cell = index.count("t") ? index["t"] : 0;
  const int phase_cell = index.count("phase") ? index["phase"] : -1;
  std::vector<double> x;
  while (std::getline(state_csv, line)) {
    if (line.empty()) continue;
    split(line, cells);
    const double t = number(cells[t_cell]);
    std::optional<std::array<double, 3>> euler;  // computed once a row, if a metric asks
    for (Accumulator& a : acc) {
      const MetricSpec& m = *a.spec;
      if (!m.phase.empty() && (phase_cell < 0 || phase_cell >= static_cast<int>(cells.size()) || cells[phase_cell] != m.phase))
        continue;
      if (m.from_s && !(t >= *m.from_s - kTimeSlackS)) continue;
      if (m.to_s && !(t <= *m.to_s + kTimeSlackS)) continue;
      x.clear();
      for (int c : a.cells) {
        if (c <= kEuler) {
          const int n = static_cast<int>(cells.size());
          if (!euler) euler = qw >= 0 && qx >= 0 && qy >= 0 && qz >= 0 && std::max({qw, qx, qy, qz}) < n
                                  ? euler_angles(number(cells[qw]), number(cells[qx]), number(cells[qy]), number(cells[qz]), m.euler_sequence)
                                  : std::array<double, 3>{kNaN, kNaN, kNaN};
          x.push_back((*euler)[static_cast<size_t>(kEuler - c)]);
          continue;
        }
        x.push_back(c >= 0 && c < static_cast<int>(cells.size()) ? number(cells[c]) : kNaN);
      }
      a.add(t, x);
    }
  }
  for (const Accumulator& a : acc) {
    const double v = a.result(dt_s);
    out[a.spec->name] = std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  }
  return out;
}

nlohmann::json evaluate_metrics(const std::vector<MetricSpec>& metrics, const std::string& state_csv_path, double dt_s) {
  nlohmann::json out = nlohmann::json::object();
  // One pass over each file the metrics read: state.csv, and each controller's diagnostics beside it.
  std::map<std::string, std::vector<MetricSpec>> by_source;
  for (const MetricSpec& m : metrics) by_source[m.source].push_back(m);
  const size_t slash = state_csv_path.rfind('/');
  const std::string folder = slash == std::string::npos ? "" : state_csv_path.substr(0, slash + 1);
  for (const auto& [source, group] : by_source) {
    std::ifstream in(source.empty() ? state_csv_path : folder + "diagnostics_" + source + ".csv", std::ios::binary);
    if (!in) {
      for (const MetricSpec& m : group) out[m.name] = nullptr;
      continue;
    }
    out.update(evaluate_metrics(group, in, dt_s));
  }
  return out;
}

}  // namespace ffsr

#include "ffsr/metrics.hpp"

#include <algorithm>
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
    for (const auto& c : m.columns) a.cells.push_back(index.count(c) ? index[c] : -1);
    acc.push_back(a);
  }
  const int t_cell = index.count("t") ? index["t"] : 0;
  const int phase_cell = index.count("phase") ? index["phase"] : -1;
  std::vector<double> x;
  while (std::getline(state_csv, line)) {
    if (line.empty()) continue;
    split(line, cells);
    const double t = number(cells[t_cell]);
    for (Accumulator& a : acc) {
      const MetricSpec& m = *a.spec;
      if (!m.phase.empty() && (phase_cell < 0 || phase_cell >= static_cast<int>(cells.size()) || cells[phase_cell] != m.phase))
        continue;
      if (m.from_s && !(t >= *m.from_s - kTimeSlackS)) continue;
      if (m.to_s && !(t <= *m.to_s + kTimeSlackS)) continue;
      x.clear();
      for (int c : a.cells) x.push_back(c >= 0 && c < static_cast<int>(cells.size()) ? number(cells[c]) : kNaN);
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
  if (metrics.empty()) return nlohmann::json::object();
  std::ifstream in(state_csv_path, std::ios::binary);
  if (!in) {
    nlohmann::json out = nlohmann::json::object();
    for (const MetricSpec& m : metrics) out[m.name] = nullptr;
    return out;
  }
  return evaluate_metrics(metrics, in, dt_s);
}

}  // namespace ffsr

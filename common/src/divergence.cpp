#include "ffsr/divergence.hpp"

#include <spdlog/fmt/fmt.h>

#include <cmath>
#include <vector>

namespace ffsr {
namespace {

using nlohmann::json;

/// The first non-finite value of `v`, named by its state.csv column: `prefix` + a suffix, or
/// + i+1 (state.csv numbers joints and wheels from 1).
template <class V>
std::optional<Divergence> first_not_finite(const std::string& prefix, const V& v, const char* suffixes = nullptr) {
  for (size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i])) {
      Divergence d;
      d.quantity = prefix + (suffixes ? std::string(1, suffixes[i]) : std::to_string(i + 1));
      d.value = v[i];
      return d;
    }
  return std::nullopt;
}

std::string number_text(double v) { return std::isfinite(v) ? fmt::format("{:.6g}", v) : fmt::format("{}", v); }

}  // namespace

std::string Divergence::message() const {
  std::string s = "plant diverged at step " + std::to_string(step) + ": ";
  if (quantity == "integrator") return s + "the integrator failed: " + detail;
  s += quantity + " = " + number_text(value);
  if (!std::isfinite(value)) return s + ", not finite";
  return s + ", past the bound " + number_text(bound) + " (" + bound_key + ")";
}

json Divergence::fields() const {
  json f = {{"quantity", quantity}, {"bound", bound}, {"bound_key", bound_key}, {"message", message()}};
  f["value"] = std::isfinite(value) ? json(value) : json(number_text(value));
  if (!detail.empty()) f["detail"] = detail;
  return f;
}

std::optional<Divergence> Divergence::from_fields(const json& f) {
  if (!f.is_object() || !f.contains("quantity") || !f["quantity"].is_string() || !f.contains("message") ||
      !f["message"].is_string())
    return std::nullopt;
  Divergence d;
  d.quantity = f["quantity"].get<std::string>();
  if (f.contains("value") && f["value"].is_number()) d.value = f["value"].get<double>();
  if (f.contains("value") && f["value"].is_string()) d.value = std::strtod(f["value"].get<std::string>().c_str(), nullptr);
  if (f.contains("bound") && f["bound"].is_number()) d.bound = f["bound"].get<double>();
  if (f.contains("bound_key") && f["bound_key"].is_string()) d.bound_key = f["bound_key"].get<std::string>();
  if (f.contains("detail") && f["detail"].is_string()) d.detail = f["detail"].get<std::string>();
  return d;
}

std::optional<Divergence> check_divergence(const Scenario& scenario, const PlantSnapshot& s, int64_t step) {
  // Non-finite first: a NaN fails every bound check below silently.
  std::optional<Divergence> d;
  auto finite = [&](const std::string& prefix, const auto& v, const char* suffixes = nullptr) {
    if (!d) d = first_not_finite(prefix, v, suffixes);
  };
  finite("base_q", s.base_quaternion, "wxyz");
  finite("base_", s.base_position_m, "xyz");
  finite("base_w", s.base_angular_velocity_rad_s, "xyz");
  finite("base_v", s.base_linear_velocity_m_s, "xyz");
  finite("joint_angle_", s.joint_angles_rad);
  finite("joint_rate_", s.joint_rates_rad_s);
  finite("wheel_angle_", s.wheel_angles_rad);
  finite("wheel_speed_", s.wheel_speeds_rad_s);
  if (!d && !std::isfinite(s.kinetic_energy_J)) {
    d = Divergence{};
    d->quantity = "kinetic_energy";
    d->value = s.kinetic_energy_J;
  }
  if (!d) {
    const PlantConfig& c = scenario.plant;
    auto past = [&](const std::string& quantity, double value, double bound, const std::string& key) {
      if (d || !(std::abs(value) > bound)) return;
      d = Divergence{};
      d->quantity = quantity;
      d->value = value;
      d->bound = bound;
      d->bound_key = key;
    };
    const auto& w = s.base_angular_velocity_rad_s;
    past("base_rate", std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]), c.max_base_rate_rad_s, "plant.max_base_rate_rad_s");
    for (size_t i = 0; i < s.joint_rates_rad_s.size(); ++i)
      past("joint_rate_" + std::to_string(i + 1), s.joint_rates_rad_s[i], c.max_joint_rate_rad_s, "plant.max_joint_rate_rad_s");
    for (size_t k = 0; k < s.wheel_speeds_rad_s.size() && k < scenario.robot.wheels.size(); ++k) {
      const bool given = c.max_wheel_speed_rad_s > 0;
      const WheelSpec& ws = scenario.robot.wheels[k];
      const std::string wk = "robot.wheels[" + std::to_string(k) + "]";
      // A DC-motor wheel's own limit is its no-load speed V_max / k_me.
      const double own = ws.motor ? ws.motor->voltage_limit_V / ws.motor->velocity_constant_V_s : ws.speed_limit_rad_s;
      past("wheel_speed_" + std::to_string(k + 1), s.wheel_speeds_rad_s[k], given ? c.max_wheel_speed_rad_s : 2 * own,
           given ? "plant.max_wheel_speed_rad_s"
                 : "plant.max_wheel_speed_rad_s, default 2 x " +
                       (ws.motor ? wk + ".motor's no-load speed" : wk + ".speed_limit_rad_s"));
    }
  }
  if (d) d->step = step;
  return d;
}

Divergence integrator_failure(int64_t step, const std::string& what) {
  Divergence d;
  d.step = step;
  d.quantity = "integrator";
  d.detail = what;
  return d;
}

}  // namespace ffsr

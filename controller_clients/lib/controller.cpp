#include "ffsr/controller.hpp"

#include <algorithm>
#include <cmath>
#include <functional>

#include "ffsr/wire.hpp"

namespace ffsr {

void ControllerOutput::set(const std::string& channel, std::vector<double> values) {
  for (auto& [name, v] : channels)
    if (name == channel) {
      v = std::move(values);
      return;
    }
  channels.emplace_back(channel, std::move(values));
}

void ControllerOutput::set_values(const std::string& channel, const double* values, size_t n) {
  for (auto& [name, v] : channels)
    if (name == channel) {
      v.assign(values, values + n);
      return;
    }
  for (auto it = spare_channels_.begin(); it != spare_channels_.end(); ++it)
    if (it->first == channel) {
      channels.push_back(std::move(*it));
      spare_channels_.erase(it);
      channels.back().second.assign(values, values + n);
      return;
    }
  channels.emplace_back(channel, std::vector<double>(values, values + n));
}

void ControllerOutput::set_diagnostics(const std::vector<std::string>& names, const double* values) {
  auto same_names = [&](const std::vector<std::pair<std::string, double>>& d) {
    if (d.size() != names.size()) return false;
    for (size_t k = 0; k < names.size(); ++k)
      if (d[k].first != names[k]) return false;
    return true;
  };
  if (!same_names(diagnostics)) {
    if (same_names(spare_diagnostics_)) {
      diagnostics.swap(spare_diagnostics_);
    } else {
      diagnostics.clear();
      diagnostics.reserve(names.size());
      for (const auto& name : names) diagnostics.emplace_back(name, 0.0);
    }
  }
  for (size_t k = 0; k < names.size(); ++k) diagnostics[k].second = values[k];
}

void ControllerOutput::recycle() {
  spare_channels_.clear();
  spare_channels_.swap(channels);
  spare_diagnostics_.clear();
  spare_diagnostics_.swap(diagnostics);
}

void fill_command(wire::CommandMsg& cmd, const std::string& run_id, const std::string& writer_id, int64_t step, int64_t t_ns,
                  const ControllerOutput& out) {
  cmd.header.run_id = run_id;
  cmd.header.epoch = 0;
  cmd.header.step = step;
  cmd.header.t_ns = t_ns;
  cmd.header.writer_id = writer_id;
  cmd.channels.resize(out.channels.size());
  for (size_t i = 0; i < out.channels.size(); ++i) {
    cmd.channels[i].channel = out.channels[i].first;
    cmd.channels[i].values = out.channels[i].second;
  }
  cmd.diagnostics = out.diagnostics;
}

int clip_to_limits(double* values, const std::vector<double>& limits) {
  int clipped = 0;
  for (std::size_t i = 0; i < limits.size(); ++i) {
    if (!(limits[i] > 0) || std::abs(values[i]) <= limits[i]) continue;
    values[i] = std::copysign(limits[i], values[i]);
    ++clipped;
  }
  return clipped;
}

ParamReader::ParamReader(const Scenario& scenario, const ControllerSpec& spec) : scenario_(scenario), spec_(spec) {
  size_t index = 0;
  for (size_t i = 0; i < scenario.controllers.size(); ++i)
    if (scenario.controllers[i].id == spec.id) index = i;
  prefix_ = "controllers[" + std::to_string(index) + "].params.";
}

void ParamReader::fail(const std::string& key, const std::string& expected, const std::string& got) const {
  throw ScenarioError(scenario_.file + ": " + prefix_ + key + ": expected " + expected + ", got " + got);
}

std::vector<double> ParamReader::vector(const std::string& key, size_t size, std::vector<double> fallback) const {
  auto it = spec_.params.find(key);
  if (it == spec_.params.end()) return fallback;
  if (it->second.size() == 1 && size > 1) return std::vector<double>(size, it->second[0]);  // a scalar fills all
  if (it->second.size() != size)
    fail(key, std::to_string(size) + " numbers", std::to_string(it->second.size()));
  return it->second;
}

std::vector<double> ParamReader::vector(const std::string& key, size_t size) const {
  if (spec_.params.find(key) == spec_.params.end()) fail(key, std::to_string(size) + " numbers", "missing");
  return vector(key, size, {});
}

double ParamReader::scalar(const std::string& key, double fallback) const {
  auto it = spec_.params.find(key);
  if (it == spec_.params.end()) return fallback;
  if (it->second.size() != 1) fail(key, "one number", std::to_string(it->second.size()) + " numbers");
  return it->second[0];
}

std::string ParamReader::text(const std::string& key, const std::string& fallback) const {
  auto it = spec_.string_params.find(key);
  return it == spec_.string_params.end() ? fallback : it->second;
}

void ParamReader::only(const std::vector<std::string>& known) const {
  auto check_key = [&](const std::string& key) {
    if (std::find(known.begin(), known.end(), key) == known.end()) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      fail(key, "one of " + list, "an unknown parameter");
    }
  };
  for (const auto& [key, v] : spec_.params) check_key(key);
  for (const auto& [key, v] : spec_.string_params) check_key(key);
}

// Defined next to each law.
std::unique_ptr<Controller> make_attitude_pd(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_joint_pd(const Scenario&, const ControllerSpec&);
// Chapter 4 coordination controllers (coordination_controllers.cpp).
std::unique_ptr<Controller> make_csmc(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_asmc(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_avsc(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_task_space_csmc(const Scenario&, const ControllerSpec&);
// Chapter 5 capture controllers (capture_base.cpp, capture_hybrid.cpp, capture_post.cpp).
std::unique_ptr<Controller> make_capture_base_attitude(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_capture_hybrid(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_post_capture_smc(const Scenario&, const ControllerSpec&);
// Chapter 3 attitude controllers and the magnetic unloading (deploying_clients.cpp).
std::unique_ptr<Controller> make_ch3_smc(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_ch3_cimsmc(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_ch3_tvimsmc(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_ch3_sqc2s(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_magnetic_unloading(const Scenario&, const ControllerSpec&);

namespace {
using Factory = std::function<std::unique_ptr<Controller>(const Scenario&, const ControllerSpec&)>;
const std::vector<std::pair<std::string, Factory>>& registry() {
  static const std::vector<std::pair<std::string, Factory>> r = {
      {"attitude_pd", make_attitude_pd},
      {"joint_pd", make_joint_pd},
      {"capture_base_attitude", make_capture_base_attitude},
      {"capture_hybrid", make_capture_hybrid},
      {"post_capture_smc", make_post_capture_smc},
      {"csmc", make_csmc},
      {"asmc", make_asmc},
      {"avsc", make_avsc},
      {"task_space_csmc", make_task_space_csmc},
      {"ch3_smc", make_ch3_smc},
      {"ch3_cimsmc", make_ch3_cimsmc},
      {"ch3_tvimsmc", make_ch3_tvimsmc},
      {"ch3_sqc2s", make_ch3_sqc2s},
      {"magnetic_unloading", make_magnetic_unloading},
  };
  return r;
}
}  // namespace

std::vector<std::string> known_controller_types() {
  std::vector<std::string> names;
  for (const auto& [name, f] : registry()) names.push_back(name);
  return names;
}

std::unique_ptr<Controller> make_controller(const Scenario& scenario, const ControllerSpec& spec) {
  for (const auto& [name, factory] : registry())
    if (name == spec.type) return factory(scenario, spec);
  check_controller_types(scenario, known_controller_types());
  throw ScenarioError(scenario.file + ": controller " + spec.id + ": unknown type " + spec.type);
}

void check_controllers(const Scenario& scenario) {
  check_controller_types(scenario, known_controller_types());
  for (const auto& spec : scenario.controllers) make_controller(scenario, spec);
}

}  // namespace ffsr

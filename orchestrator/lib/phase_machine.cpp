#include "ffsr/phase_machine.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "ffsr/protocol.hpp"

namespace ffsr {
namespace {

double norm3(const std::array<double, 3>& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }
double max_abs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}
// A guard signal: its name in the scenario file, how a person reads it, and its unit (the
// suffix of its name).
struct SignalInfo {
  const char* name;
  const char* what;
  const char* unit;
};
SignalInfo signal_info(Condition::Signal s) {
  switch (s) {
    case Condition::Signal::EeDistance: return {"ee_distance_m", "tip distance to its goal", "m"};
    case Condition::Signal::EeSpeed: return {"ee_speed_m_s", "tip speed", "m/s"};
    case Condition::Signal::BaseRate: return {"base_rate_rad_s", "base rate", "rad/s"};
    case Condition::Signal::JointRate: return {"joint_rate_rad_s", "joint rate", "rad/s"};
    case Condition::Signal::WheelSpeed: return {"wheel_speed_rad_s", "wheel speed", "rad/s"};
    case Condition::Signal::SimTime: return {"sim_time_s", "time", "s"};
    case Condition::Signal::PhaseTime: return {"phase_time_s", "phase time", "s"};
    case Condition::Signal::EeToGrappleDistance: return {"ee_to_grapple_distance_m", "tip distance to the grapple point", "m"};
    case Condition::Signal::EeToGrappleSpeed:
      return {"ee_to_grapple_speed_m_s", "tip speed relative to the grapple point", "m/s"};
    case Condition::Signal::ContactForce: return {"contact_force_N", "contact force", "N"};
    case Condition::Signal::TargetAttached: return {"target_attached", "target attached", ""};
    case Condition::Signal::InsertionDepth: return {"insertion_depth_m", "insertion depth", "m"};
    case Condition::Signal::TargetRate: return {"target_rate_rad_s", "target rate", "rad/s"};
  }
  return {"?", "?", ""};
}
const char* signal_name(Condition::Signal s) { return signal_info(s).name; }

std::array<double, 3> difference(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}

}  // namespace

std::vector<std::pair<std::string, std::string>> take_due_swaps(PendingSwaps& pending, int64_t step,
                                                                 std::map<std::string, std::string>& overrides) {
  std::vector<std::pair<std::string, std::string>> due;
  for (auto it = pending.begin(); it != pending.end() && it->first <= step; it = pending.erase(it)) {
    overrides[it->second.first] = it->second.second;
    due.push_back(it->second);
  }
  return due;
}

wire::Assignment effective_assignment(const Scenario& scenario, const PhaseSpec& phase,
                                      const std::map<std::string, std::string>& overrides,
                                      const std::map<std::string, std::set<std::string>>& extra_shadows,
                                      const std::set<std::string>& dead) {
  wire::Assignment a = phase_assignment(phase);
  for (auto& ca : a) {
    auto o = overrides.find(ca.channel);
    if (o != overrides.end()) ca.active = o->second;
    std::set<std::string> shadows(ca.shadows.begin(), ca.shadows.end());
    auto extra = extra_shadows.find(ca.channel);
    if (extra != extra_shadows.end()) shadows.insert(extra->second.begin(), extra->second.end());
    const ChannelSpec& spec = scenario.channels.at(ca.channel);
    if (spec.fault_policy == FaultPolicy::Failover) shadows.insert(spec.standby);  // a warm standby answers every step
    ca.shadows.clear();
    for (const auto& s : shadows)
      if (s != ca.active && !dead.count(s)) ca.shadows.push_back(s);
  }
  return a;
}

double condition_signal(const Condition& c, const PlantSnapshot& s, double sim_time_s, double phase_time_s) {
  switch (c.signal) {
    case Condition::Signal::EeDistance: {
      std::array<double, 3> d;
      for (int i = 0; i < 3; ++i) d[i] = s.end_effector_position_m[i] - c.goal_m[i];
      return norm3(d);
    }
    case Condition::Signal::EeSpeed: return norm3(s.end_effector_velocity_m_s);
    case Condition::Signal::BaseRate: return norm3(s.base_angular_velocity_rad_s);
    case Condition::Signal::JointRate: return max_abs(s.joint_rates_rad_s);
    case Condition::Signal::WheelSpeed: return max_abs(s.wheel_speeds_rad_s);
    case Condition::Signal::SimTime: return sim_time_s;
    case Condition::Signal::PhaseTime: return phase_time_s;
    case Condition::Signal::EeToGrappleDistance:
      return norm3(difference(s.end_effector_position_m, s.grapple_point_position_m));
    case Condition::Signal::EeToGrappleSpeed:
      return norm3(difference(s.end_effector_velocity_m_s, s.grapple_point_velocity_m_s));
    case Condition::Signal::ContactForce: return norm3(s.contact_force_N);
    case Condition::Signal::TargetAttached: return s.target_attached ? 1.0 : 0.0;
    case Condition::Signal::InsertionDepth: return s.insertion_depth_m;
    case Condition::Signal::TargetRate: return norm3(s.target_angular_velocity_rad_s);
  }
  return 0;
}

PhaseMachine::PhaseMachine(const Scenario& scenario) : scenario_(scenario), phase_(&scenario.phases.at(0)) {
  held_steps_.assign(phase_->exits.size(), 0);
}

std::string PhaseMachine::waiting_for(long step, const PlantSnapshot& state) const {
  if (phase_->exits.empty()) return "";
  const PhaseExit& exit = phase_->exits.front();
  const double t = step_time_s(step, scenario_.dt_s);
  const double phase_t = step_time_s(step - phase_start_, scenario_.dt_s);
  std::ostringstream out;
  out.precision(4);
  out << "-> " << exit.to << ":";
  const char* sep = " ";
  for (const auto& c : exit.when) {
    const SignalInfo text = signal_info(c.signal);
    const std::string unit = *text.unit ? std::string(" ") + text.unit : "";
    out << sep << text.what << " " << condition_signal(c, state, t, phase_t) << unit << " (needs " << (c.below ? "< " : "> ")
        << c.bound << unit << ")";
    sep = ", ";
  }
  if (!exit.when.empty() && exit.for_steps > 1) out << ", held " << held_steps_[0] << "/" << exit.for_steps << " steps";
  if (exit.after_s) out << sep << "after " << *exit.after_s << " s (now " << phase_t << " s)";
  return out.str();
}

PhaseMachine::Decision PhaseMachine::evaluate(long step, const PlantSnapshot& state) {
  const double t = step_time_s(step, scenario_.dt_s);
  const double phase_t = step_time_s(step - phase_start_, scenario_.dt_s);
  for (size_t i = 0; i < phase_->exits.size(); ++i) {
    const PhaseExit& exit = phase_->exits[i];
    // The reason's text is made only for the exit that fires (a stream per exit and step was
    // most of this function's cost).
    bool fires = false, by_time = false;
    // Phase time is an integer number of steps: compare with half a step of slack so that
    // after_s = 2.0 fires at exactly 2.0 s whatever the rounding of dt.
    if (exit.after_s && phase_t >= *exit.after_s - 0.5 * scenario_.dt_s) {
      fires = by_time = true;
    }
    if (!fires && !exit.when.empty()) {
      bool all = true;
      for (const auto& c : exit.when) {
        const double v = condition_signal(c, state, t, phase_t);
        all = all && (c.below ? v < c.bound : v > c.bound);
      }
      held_steps_[i] = all ? held_steps_[i] + 1 : 0;
      if (held_steps_[i] >= exit.for_steps) fires = true;
    }
    if (!fires) continue;
    std::ostringstream why;
    why << "exits[" << i << "]";
    if (by_time) {
      why << ": phase_time_s >= " << *exit.after_s;
    } else {
      why << ":";
      for (size_t j = 0; j < exit.when.size(); ++j)
        why << (j ? " and " : " ") << signal_name(exit.when[j].signal) << (exit.when[j].below ? " < " : " > ") << exit.when[j].bound;
      why << " for " << exit.for_steps << " steps";
      // The state that triggered it, for the target signals: their values now.
      bool first = true;
      for (const auto& c : exit.when) {
        if (!is_target_signal(c.signal)) continue;
        why << (first ? " (now " : ", ") << signal_name(c.signal) << " = " << condition_signal(c, state, t, phase_t);
        first = false;
      }
      if (!first) why << ")";
    }
    Decision d{exit.to, true, why.str()};
    if (exit.to != "end") {
      phase_ = scenario_.find_phase(exit.to);
      phase_start_ = step + 1;
      held_steps_.assign(phase_->exits.size(), 0);
    }
    return d;
  }
  return Decision{phase_->name, false, ""};
}

}  // namespace ffsr

// The phase sequence of a run as a pure function of the published state: exit guards on
// phase time and on state conditions held for N consecutive steps (no middleware).
#pragma once

#include <map>
#include <set>
#include <string>
#include <vector>

#include "ffsr/plant_state.hpp"
#include "ffsr/scenario.hpp"
#include "ffsr/wire.hpp"

namespace ffsr {

/// Value of a guard signal on a state (units of the signal's name).
double condition_signal(const Condition& c, const PlantSnapshot& s, double sim_time_s, double phase_time_s);

/// The channel assignment in force in `phase`: the phase table, with channels moved to
/// `overrides` (live swaps, fault substitutes), `extra_shadows` added, a failover channel's
/// standby as a warm shadow, and no shadow that is dead or the channel's active controller.
wire::Assignment effective_assignment(const Scenario& scenario, const PhaseSpec& phase,
                                      const std::map<std::string, std::string>& overrides,
                                      const std::map<std::string, std::set<std::string>>& extra_shadows,
                                      const std::set<std::string>& dead);

/// Channel swaps waiting for their step (scenario schedule, `ffsr ctl assign`):
/// step -> (channel, controller).
using PendingSwaps = std::multimap<int64_t, std::pair<std::string, std::string>>;
/// The swaps due by `step`: taken out of `pending` and applied to `overrides` for the rest of
/// the run; returned in order, for the log.
std::vector<std::pair<std::string, std::string>> take_due_swaps(PendingSwaps& pending, int64_t step,
                                                                 std::map<std::string, std::string>& overrides);

class PhaseMachine {
 public:
  explicit PhaseMachine(const Scenario& scenario);

  struct Decision {
    std::string next;    // phase for step k+1, or "end"
    bool switched = false;
    std::string reason;  // which exit fired, e.g. "exits[0]: ee_distance_m < 0.002 for 20 steps"
  };
  /// Evaluates the current phase's exits on State{k}. Call once per step, in order.
  Decision evaluate(long step, const PlantSnapshot& state);

  /// What the current phase's first exit waits for on State{k}, for the progress line: e.g.
  /// "-> capture: tip 0.1200 m from the grapple point (needs < 0.002 m), ... held 12/50 steps".
  std::string waiting_for(long step, const PlantSnapshot& state) const;

  const std::string& phase() const { return phase_->name; }
  long phase_start_step() const { return phase_start_; }

 private:
  const Scenario& scenario_;
  const PhaseSpec* phase_;
  long phase_start_ = 0;
  std::vector<int> held_steps_;  // per exit of the current phase
};

}  // namespace ffsr

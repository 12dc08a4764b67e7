// A diverging simulation: the published state is not finite, or a rate has passed its bound
// (scenario `plant.max_*`). Shared by the plant server and the in-process runner, so that both
// stop at the same state with the same message.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "ffsr/plant_state.hpp"
#include "ffsr/scenario.hpp"

namespace ffsr {

struct Divergence {
  int64_t step = 0;       // the state that diverged (also the last state published)
  std::string quantity;   // a state.csv column (`base_rate` is |base_wx, base_wy, base_wz|), or `integrator`
  double value = 0;       // NaN or inf when not finite
  double bound = 0;       // 0 when not finite or an integrator failure
  std::string bound_key;  // the scenario key that set the bound, empty otherwise
  std::string detail;     // an integrator failure's own text
  /// One line for end_detail and the terminal.
  std::string message() const;
  /// The `diverged` event's fields (JSON has no NaN: `value` is then a string).
  nlohmann::json fields() const;
  /// The inverse of fields(); nullopt if `fields` is not one.
  static std::optional<Divergence> from_fields(const nlohmann::json& fields);
};

/// The first non-finite quantity of `state`, else the first rate past its bound, else nullopt.
std::optional<Divergence> check_divergence(const Scenario& scenario, const PlantSnapshot& state, int64_t step);

/// The integrator failed while integrating towards `step`; the last state is `step - 1`'s.
Divergence integrator_failure(int64_t step, const std::string& what);

}  // namespace ffsr

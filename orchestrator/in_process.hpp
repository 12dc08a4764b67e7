// `ffsr run --in-process`: plant, phases and controllers in one process, no middleware.
#pragma once

#include <string>

#include "ffsr/scenario.hpp"

namespace ffsr {

/// Runs `scenario` to its end in this process and writes the results folder `out` (the same
/// files as the lockstep runtime; summary.json has "mode": "in-process"). Returns 0.
int run_in_process(const Scenario& scenario, const std::string& scenario_path, const std::string& run_id,
                   const std::string& out, bool mcap, bool quiet);

}  // namespace ffsr

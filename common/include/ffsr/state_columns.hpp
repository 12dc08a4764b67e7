// The columns of state.csv: one place that names them, for the recorder that writes the file
// and for the scenario loader, which checks the columns a `metrics` entry names.
#pragma once

#include <string>
#include <vector>

#include "ffsr/scenario.hpp"

namespace ffsr {

/// The state.csv header line of a scenario (ending in "\n"): `t {s}` first, every field with
/// its unit; a target's columns after the robot's, then the spacecraft block's.
std::string state_csv_header(const Scenario& scenario);
/// The header's column names without their units ("t", "step", "phase", "base_qw", ...).
std::vector<std::string> state_column_names(const Scenario& scenario);

}  // namespace ffsr

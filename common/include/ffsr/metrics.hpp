// The metrics a scenario declares (`metrics`, docs/scenario.md), evaluated at the end of a run
// into summary.json's `"metrics": {"<name>": number or null}`.
//
// They are evaluated from the results folder's state.csv once it is closed, not step by step
// in the loop: every run mode ends with that file (in one process, multi-process, and the
// launcher's summary of a dead orchestrator, which has nothing else), so one function serves
// them all and the loop pays nothing; and the numbers are those of the state log itself (its
// cells are shortest round-trip text, so they read back as exactly the doubles recorded).
#pragma once

#include <istream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ffsr/scenario.hpp"

namespace ffsr {

/// `metrics` from state.csv text (header line first). A value is null when it is undefined:
/// no row selected, a settling_time not in its band at the last row, or a non-finite result.
/// dt_s: the seconds a row counts for (time_saturated). A column missing from the header gives
/// null too (the loader checks every column against the scenario's header).
nlohmann::json evaluate_metrics(const std::vector<MetricSpec>& metrics, std::istream& state_csv, double dt_s);
/// The same from a results folder's state.csv; every value null if there is no such file.
/// `{}` without any metrics (the file is then not read).
nlohmann::json evaluate_metrics(const std::vector<MetricSpec>& metrics, const std::string& state_csv_path, double dt_s);

}  // namespace ffsr

// The summary of a run whose orchestrator died: the launcher rebuilds it from what the
// results folder holds, since the orchestrator, which knew how the run went, cannot write it.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "ffsr/recorder.hpp"

namespace ffsr {

/// Cuts every text file of `dir` (state.csv, commands.csv, diagnostics_*.csv, events.jsonl)
/// back to its last whole line, reads state.csv and events.jsonl back, and returns the
/// summary.json of a run whose orchestrator ended without one (`how`, e.g. "killed by signal 9
/// (SIGKILL)"): `fault`, with the orchestrator as a fault of kind `died`, if it was `killed`;
/// else `error` (it gave up by itself, e.g. with no room for the summary). `run` gives what the
/// launcher knows (ids, dt, wall time, participants); the steps, phases, faults, rejected
/// samples and state_log_sha256 come from the folder. `assignments` stays empty: only the
/// orchestrator knew them. Throws std::runtime_error naming the file and the cause.
nlohmann::json summary_of_dead_orchestrator(const std::string& dir, RunSummary run, const std::string& how, bool killed);

}  // namespace ffsr

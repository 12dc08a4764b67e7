#include "ffsr/recovery.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "ffsr/protocol.hpp"
#include "ffsr/results_io.hpp"
#include "ffsr/sha256.hpp"

namespace ffsr {
namespace {

bool is_text_result(const std::string& name) {
  const auto ends_with = [&](const std::string& tail) {
    return name.size() >= tail.size() && name.compare(name.size() - tail.size(), tail.size(), tail) == 0;
  };
  return ends_with(".csv") || ends_with(".jsonl");
}

/// The i-th comma-separated cell of a row.
std::string cell(const std::string& row, int i) {
  size_t start = 0;
  for (int c = 0; c < i; ++c) {
    start = row.find(',', start);
    if (start == std::string::npos) return "";
    ++start;
  }
  return row.substr(start, row.find(',', start) - start);
}

}  // namespace

nlohmann::json summary_of_dead_orchestrator(const std::string& dir, RunSummary run, const std::string& how, bool killed) {
  using nlohmann::json;
  // A row being written when the orchestrator died ends without its newline: cut it off, so
  // that every file holds whole rows only.
  json cut = json::array();
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (!entry.is_regular_file()) continue;
    const bool mcap = name.size() > 5 && name.compare(name.size() - 5, 5, ".mcap") == 0;
    if (!mcap && !is_text_result(name)) continue;
    const std::string path = entry.path().string();
    if (const uint64_t bytes = mcap ? cut_to_whole_mcap_records(path) : cut_to_whole_lines(path))
      cut.push_back({{"file", name}, {"bytes", bytes}});
  }
  if (ec) throw std::runtime_error("cannot list " + dir + ": " + ec.message());

  // state.csv: the steps recorded, their phases, and its hash (none if the orchestrator died
  // before it made the file).
  const std::string state_path = dir + "/state.csv";
  std::ifstream state(state_path, std::ios::binary);
  const bool have_state = state.is_open();
  Sha256 hash;
  std::vector<StepSpan> phases;
  std::string line;
  int64_t last_step = -1, rows = 0;
  for (bool header = true; have_state && std::getline(state, line); header = false) {
    hash.update(line + "\n");  // every line ends with one: the partial last line is cut off above
    if (header) continue;
    try {
      last_step = std::stoll(cell(line, 1));
    } catch (const std::exception&) {
      throw std::runtime_error(state_path + ": row " + std::to_string(rows + 1) + " has no step in its second column");
    }
    extend_span(phases, cell(line, 2), last_step);
    ++rows;
  }

  // events.jsonl: the faults and rejected samples before the death. A fault's line carries the
  // fault's own kind (timeout, misbehaving), so it is known by its policy.
  json faults = json::array();
  long rejected = 0;
  std::ifstream events(dir + "/events.jsonl");
  while (std::getline(events, line)) {
    const json e = json::parse(line, nullptr, false);
    if (!e.is_object()) continue;
    if (e.value("kind", "") == "rejected") ++rejected;
    if (e.value("kind", "") == "phase")  // what ended a phase: its event's reason
      for (auto& span : phases)
        if (span.name == e.value("from", "") && span.last == e.value("step", int64_t{-1})) span.ended_by = e.value("reason", "");
    if (e.contains("policy") && e.contains("participant")) {
      json f = e;
      f.erase("t_s");
      faults.push_back(f);
    }
  }
  const int64_t step = std::max<int64_t>(0, last_step);
  if (killed) {
    faults.push_back({{"participant", kOrchestratorId}, {"kind", "died"}, {"step", step}, {"detail", how},
                      {"channels", json::array()}, {"policy", "abort"}, {"wall_time_s", run.wall_time_s}});
    run.end_reason = "fault";
    run.end_detail = "orchestrator died (" + how + ") after step " + std::to_string(step);
  } else {  // it gave up by itself (its own message is in `how`), e.g. no room for the summary
    run.end_reason = "error";
    run.end_detail = "orchestrator ended (" + how + ") after step " + std::to_string(step);
  }
  run.end_detail += "; this summary is the launcher's, from the results folder";
  const std::map<std::string, std::vector<StepSpan>> unknown_assignments;
  run.steps = step;
  run.states_recorded = rows;
  run.phases = &phases;
  run.assignments = &unknown_assignments;
  run.faults = faults;
  run.rejected_samples = rejected;
  json s = summary_json(run);
  s["state_log_sha256"] = have_state ? hash.hex_digest() : "";
  s["written_by"] = "launcher";
  s["partial_lines_cut"] = cut;
  return s;
}

}  // namespace ffsr

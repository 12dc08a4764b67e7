#include "observer.hpp"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <fstream>
#include <iostream>
#include <stdexcept>
#include <thread>

#include "ffsr/cli.hpp"
#include "ffsr/protocol.hpp"
#include "ffsr/recorder.hpp"
#include "ffsr/run_folder.hpp"

namespace ffsr::observe {

int tool_main(int argc, char** argv, const std::string& name, const char* usage, const std::function<int(const Args&)>& body) {
  try {
    Args args(argc, argv, {"help"});
    if (args.has("help")) {
      std::cout << usage;
      return 0;
    }
    return body(args);
  } catch (const UsageError& e) {
    std::cerr << name << ": " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << name << ": " << e.what() << "\n";
    return 1;
  }
}

RunInfo find_run(const std::string& run) {
  const char* env_run = std::getenv("FFSR_RUN_ID");
  RunInfo info;
  info.folder = find_run_folder(run.empty() && env_run ? env_run : run);
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(info.folder + "/run.json"), nullptr, false);
  if (j.is_discarded() || !j.contains("run_id") || !j.contains("domain_id"))
    throw std::runtime_error(info.folder + "/run.json: missing or unreadable (run_id, domain_id expected)");
  info.run_id = j["run_id"].get<std::string>();
  info.domain_id = j["domain_id"].get<int>();
  info.discovery = j.value("discovery", "run");
  const std::string uri = j.value("cyclonedds_uri", "");
  if (!std::getenv("CYCLONEDDS_URI"))
    setenv("CYCLONEDDS_URI", (uri.empty() ? "file://" + wire::default_dds_config_path() : uri).c_str(), 1);
  const std::string secure = j.value("secure", "");
  if (!secure.empty()) wire::use_security(secure, "observer");  // read-only: it may create no writer
  return info;
}

void state_columns(const std::string& folder, double timeout_s, std::vector<std::string>& names,
                   std::vector<std::string>& units) {
  const double until = wall_seconds() + timeout_s;
  while (true) {
    std::ifstream f(folder + "/state.csv");
    std::string line;
    // A header line is whole once it ends with a newline (getline cannot tell: peek past it).
    if (f && std::getline(f, line) && !f.eof()) {
      split_header(line, names, units);
      return;
    }
    if (wall_seconds() > until) throw std::runtime_error(folder + "/state.csv: no header line within " + std::to_string(timeout_s) + " s");
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

std::string row_json(const std::vector<std::string>& names, const std::string& row) {
  std::string j = json_from_row(names, row, "phase");
  j.pop_back();
  return j + ",\"t_s\":" + row.substr(0, row.find(',')) + "}";
}

std::string state_json(const std::vector<std::string>& names, const wire::StateMsg& state) {
  return row_json(names, state_csv_row(state));
}

bool state_rows(const std::string& folder, int64_t first, int64_t end, std::vector<std::string>& rows) {
  rows.clear();
  std::ifstream f(folder + "/state.csv");
  std::string line;
  std::getline(f, line);  // the header
  int64_t last = -1;
  while (std::getline(f, line) && !f.eof()) {  // whole lines only
    const int64_t step = std::strtoll(line.c_str() + line.find(',') + 1, nullptr, 10);
    last = step;
    if (step >= first && step < end) rows.push_back(line + "\n");
  }
  return last >= end - 1;
}

void AssignmentHistory::add(int64_t step, const wire::Assignment& assignment) {
  by_step_[step] = assignment;
  while (by_step_.size() > kKept) by_step_.erase(by_step_.begin());
}

const wire::Assignment& AssignmentHistory::at(int64_t step) const {
  static const wire::Assignment none;
  if (by_step_.empty()) return none;
  auto found = by_step_.upper_bound(step);
  return found == by_step_.begin() ? found->second : std::prev(found)->second;
}

const wire::Assignment* AssignmentHistory::exactly(int64_t step) const {
  auto found = by_step_.find(step);
  return found == by_step_.end() ? nullptr : &found->second;
}

std::string command_role(const wire::Assignment& assignment, const std::string& channel, const std::string& controller) {
  for (const auto& a : assignment) {
    if (a.channel != channel) continue;
    if (a.active == controller) return "active";
    if (std::find(a.shadows.begin(), a.shadows.end(), controller) != a.shadows.end()) return "shadow";
  }
  return "unapplied";
}

namespace {
double seconds(int64_t t_ns) { return static_cast<double>(t_ns) * 1e-9; }
}  // namespace

std::vector<nlohmann::ordered_json> command_records(const wire::CommandMsg& c, const wire::Assignment& assignment) {
  std::vector<nlohmann::ordered_json> out;
  for (const auto& ch : c.channels)
    out.push_back({{"step", c.header.step}, {"t_s", seconds(c.header.t_ns)}, {"controller", c.header.writer_id},
                   {"role", command_role(assignment, ch.channel, c.header.writer_id)}, {"channel", ch.channel},
                   {"values", ch.values}});
  return out;
}

nlohmann::ordered_json diagnostics_record(const wire::CommandMsg& c, const wire::Assignment& assignment,
                                          std::vector<std::string>* units) {
  const std::string role = c.channels.empty() ? "unapplied" : command_role(assignment, c.channels[0].channel, c.header.writer_id);
  nlohmann::ordered_json r = {{"t", seconds(c.header.t_ns)}, {"step", c.header.step}, {"role", role}};
  for (const auto& [name, value] : c.diagnostics) {
    const size_t brace = name.find(" {");
    r[name.substr(0, brace)] = value;
    if (units) units->push_back(brace == std::string::npos ? "" : name.substr(brace + 2, name.size() - brace - 3));
  }
  return r;
}

std::string object_schema_of(const std::string& title, const std::vector<std::pair<std::string, std::string>>& properties) {
  nlohmann::ordered_json props = nlohmann::ordered_json::object();
  for (const auto& [name, type] : properties) {
    props[name] = {{"type", type}};
    if (type == "array") props[name]["items"] = {{"type", "number"}};
  }
  return nlohmann::ordered_json{{"title", title}, {"type", "object"}, {"properties", props}}.dump();
}

const std::vector<std::pair<std::string, std::string>>& command_fields() {
  static const std::vector<std::pair<std::string, std::string>> fields = {
      {"step", "integer"}, {"t_s", "number"}, {"controller", "string"}, {"role", "string"}, {"channel", "string"}, {"values", "array"}};
  return fields;
}

nlohmann::ordered_json event_record(const wire::EventMsg& e) {
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(e.json, nullptr, false);
  if (j.is_object()) {
    if (!j.contains("kind")) j["kind"] = e.kind;
    return j;
  }
  return {{"kind", e.kind}, {"step", e.header.step}, {"t_s", seconds(e.header.t_ns)}, {"writer", e.header.writer_id},
          {"json", e.json}};
}

RunObserver::RunObserver(const RunInfo& run, const std::string& participant_id, double idle_s)
    : run_(run),
      idle_s_(idle_s),
      domain_(run.domain_id, run.run_id, participant_id, 0.5, wire::discovery_from_name(run.discovery)),
      states_(domain_, wire::Delivery::BestEffort),
      commands_(domain_, wire::Delivery::BestEffort),
      events_(domain_, wire::Delivery::BestEffort),
      status_(domain_, wire::Delivery::BestEffort) {
  last_heard_s_ = wall_seconds();
  // The orchestrator writes summary.json at the end (an earlier run's is removed at the start).
  if (access((run.folder + "/summary.json").c_str(), F_OK) == 0) end("the run had ended (summary.json)");
  states_.on_data([this] { wake(); });
  commands_.on_data([this] { wake(); });
  events_.on_data([this] { wake(); });
  status_.on_data([this] { wake(); });
}

void RunObserver::wake() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    pending_ = true;
  }
  cv_.notify_one();
}

void RunObserver::end(const std::string& why) {
  if (!end_why_.empty()) return;
  end_why_ = why;
  ended_at_s_ = wall_seconds();
}

RunObserver::Batch RunObserver::wait(double timeout_s) {
  {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [this] { return pending_; });
    pending_ = false;
  }
  Batch b;
  b.states = states_.take();
  b.commands = commands_.take();
  b.events = events_.take();
  const auto statuses = status_.take();
  const double now = wall_seconds();
  if (!b.states.empty() || !statuses.empty()) last_heard_s_ = now;
  // Hellos (step -1: a participant saying its stream reaches the others) are no samples of the run.
  auto hello = [](const auto& m) { return m.header.step < 0; };
  b.states.erase(std::remove_if(b.states.begin(), b.states.end(), hello), b.states.end());
  b.commands.erase(std::remove_if(b.commands.begin(), b.commands.end(), hello), b.commands.end());
  for (const auto& e : b.events)
    if (e.kind == "end" && e.header.writer_id == kOrchestratorId) end("end event");
  for (const auto& s : statuses)
    if (s.mode == "ended") end("run status ended");
  const auto writers = status_.matched_writer_ids();
  const bool orchestrator = std::find(writers.begin(), writers.end(), kOrchestratorId) != writers.end();
  if (orchestrator) orchestrator_seen_ = true;
  else if (orchestrator_seen_) end("orchestrator left");
  if (now - last_heard_s_ > idle_s_) end("no state or status for " + std::to_string(static_cast<int>(idle_s_)) + " s");
  return b;
}

bool RunObserver::over(double grace_s) const { return !end_why_.empty() && wall_seconds() - ended_at_s_ >= grace_s; }

}  // namespace ffsr::observe

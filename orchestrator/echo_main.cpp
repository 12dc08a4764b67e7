// ffsr-echo: one topic of a running run, printed as it goes (like `ros2 topic echo`). A pure
// observer (observer.hpp): it joins late, reads best-effort and writes nothing to the run.
//   ffsr-echo TOPIC [--run RUN_ID|RESULTS_DIR] [--fields a,b,c] [--format json|table] [--count N]
//             [--controller ID] [--idle-timeout 10]
// TOPIC: state (ffsr_state: the state.csv row, plus t_s), commands (ffsr_command: one line per
// command and channel), diagnostics (the commands' diagnostics: t, step, role, controller, ...),
// events (ffsr_event: the events.jsonl objects). Exit status 0, 1 on an error, 2 on a bad
// argument (an unknown topic or field).
#include <unistd.h>

#include <algorithm>
#include <iomanip>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include "ffsr/cli.hpp"
#include "observer.hpp"

namespace ffsr {
namespace {

using Record = nlohmann::ordered_json;

using observe::UsageError;

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

/// Throws UsageError naming the first of `fields` not in `valid`, with the valid ones.
void check_fields(const std::vector<std::string>& fields, const std::vector<std::string>& valid, const std::string& topic) {
  for (const auto& f : fields)
    if (std::find(valid.begin(), valid.end(), f) == valid.end())
      throw UsageError("unknown field \"" + f + "\" of " + topic + "; valid fields: " + join(valid));
}

class Printer {
 public:
  Printer(std::vector<std::string> fields, bool table) : fields_(std::move(fields)), table_(table) {}
  /// A whole record as JSON text already (state: the row's own number text).
  void print(const Record& r, const std::string* text = nullptr) {
    if (!table_) {
      if (fields_.empty()) std::cout << (text ? *text : r.dump()) << "\n";
      else {
        Record out = Record::object();
        for (const auto& f : fields_) out[f] = r.contains(f) ? r[f] : Record();
        std::cout << out.dump() << "\n";
      }
    } else {
      if (!header_done_ && fields_.empty())  // the columns of the first sample
        for (const auto& [k, v] : r.items()) fields_.push_back(k);
      const std::vector<std::string>& cols = fields_;
      if (!header_done_) {
        header_done_ = true;
        for (const auto& c : cols) widths_.push_back(std::max<size_t>(c.size(), 12));
        for (size_t i = 0; i < cols.size(); ++i) std::cout << (i ? "  " : "") << std::setw(static_cast<int>(widths_[i])) << cols[i];
        std::cout << "\n";
      }
      for (size_t i = 0; i < cols.size() && i < widths_.size(); ++i) {
        const Record v = r.contains(cols[i]) ? r[cols[i]] : Record();
        std::cout << (i ? "  " : "") << std::setw(static_cast<int>(widths_[i])) << (v.is_string() ? v.get<std::string>() : v.dump());
      }
      std::cout << "\n";
    }
    std::cout.flush();
    ++printed;
  }
  /// The table's columns, when no --fields chose them (default: the first sample's).
  void columns(const std::vector<std::string>& names) {
    if (fields_.empty() && table_) fields_ = names;
  }
  long printed = 0;

 private:
  std::vector<std::string> fields_;
  bool table_;
  bool header_done_ = false;
  std::vector<size_t> widths_;
};

int run_echo(const Args& args) {
  const auto& pos = args.positional();
  if (pos.size() != 1) throw UsageError("expected one TOPIC: state, commands, diagnostics or events");
  const std::string topic = pos[0];
  if (topic != "state" && topic != "commands" && topic != "diagnostics" && topic != "events")
    throw UsageError("unknown topic \"" + topic + "\"; valid topics: state, commands, diagnostics, events");
  const std::string format = args.get("format", "json");
  if (format != "json" && format != "table") throw UsageError("--format: json or table, got " + format);
  const std::vector<std::string> fields = split(args.get("fields", ""));
  const long count = static_cast<long>(args.number("count", 0));
  const std::string controller = args.get("controller", "");  // commands, diagnostics: only this one's

  const observe::RunInfo run = observe::find_run(args.get("run", ""));
  std::vector<std::string> names, units;
  if (topic == "state") {
    observe::state_columns(run.folder, args.number("timeout", 60.0), names, units);
    std::vector<std::string> valid = names;
    valid.push_back("t_s");
    check_fields(fields, valid, topic);
  } else if (topic == "commands") {
    std::vector<std::string> valid;
    for (const auto& [name, type] : observe::command_fields()) valid.push_back(name);
    check_fields(fields, valid, topic);
  }
  observe::RunObserver observer(run, "echo_" + std::to_string(getpid()), args.number("idle-timeout", 10.0));
  install_stop_handlers();
  Printer printer(fields, format == "table");
  observe::GapCounter state_gaps;
  std::map<std::string, observe::GapCounter> stream_gaps;  // commands, diagnostics: per controller (and channel)
  // A command for step k answers State{k}; its role comes from State{k}'s assignment. The two
  // topics may arrive in either order, so a command waits here until State{k+1} has come: the
  // plant publishes it only once every active command of step k is in, so by then the step's
  // commands are all here, and they are printed in step order. (A command older than the first
  // state seen, of a late joiner, takes that first state's assignment.)
  observe::AssignmentHistory assignments;
  int64_t last_state_step = -1;
  std::vector<wire::CommandMsg> held;
  bool diagnostics_checked = false;
  std::vector<Record> first_diagnostics;
  auto check_diagnostics = [&] {
    diagnostics_checked = true;
    std::vector<std::string> valid;
    for (const auto& d : first_diagnostics)
      for (const auto& [k, v] : d.items())
        if (std::find(valid.begin(), valid.end(), k) == valid.end()) valid.push_back(k);
    check_fields(fields, valid, topic);
    if (fields.empty()) printer.columns(valid);  // a table of every controller's diagnostics
    for (const auto& d : first_diagnostics)
      if (!(count > 0 && printer.printed >= count)) printer.print(d);
  };
  auto enough = [&] { return count > 0 && printer.printed >= count; };
  while (!g_stop_requested && !enough() && !observer.over(1.0)) {
    observe::RunObserver::Batch b = observer.wait(0.1);
    for (const auto& s : b.states) {
      assignments.add(s.header.step, s.assignment);
      last_state_step = std::max(last_state_step, s.header.step);
      if (topic != "state" || enough()) continue;
      state_gaps.add(s.header.step);
      const std::string text = observe::state_json(names, s);
      printer.print(fields.empty() && format == "json" ? Record() : Record::parse(text), &text);
    }
    // The commands whose state has come, in step order; the others wait (all of them at the end).
    for (auto& c : b.commands) held.push_back(std::move(c));
    std::stable_sort(held.begin(), held.end(), [](const wire::CommandMsg& x, const wire::CommandMsg& y) {
      return x.header.step < y.header.step;
    });
    const bool over = observer.over(0.0);
    // A step is complete when every controller State{k} names (active or shadow) has sent its
    // command for it, or, failing that, once State{k+3} is in.
    auto complete = [&](int64_t step) {
      if (over || step < last_state_step - 2) return true;
      const wire::Assignment* a = assignments.exactly(step);
      if (!a || step >= last_state_step) return false;
      for (const auto& ch : *a) {
        std::vector<std::string> who = ch.shadows;
        if (ch.active.rfind("$", 0) != 0) who.push_back(ch.active);
        for (const auto& id : who)
          if (std::none_of(held.begin(), held.end(), [&](const wire::CommandMsg& c) {
                return c.header.step == step && c.header.writer_id == id;
              }))
            return false;
      }
      return true;
    };
    std::vector<wire::CommandMsg> ready;
    size_t k = 0;
    while (k < held.size() && complete(held[k].header.step)) {
      const int64_t step = held[k].header.step;
      for (; k < held.size() && held[k].header.step == step; ++k) ready.push_back(held[k]);
    }
    held.erase(held.begin(), held.begin() + static_cast<std::ptrdiff_t>(k));
    if (topic == "commands" || topic == "diagnostics")
      for (const auto& c : ready) {
        if (enough()) continue;
        const wire::Assignment& assignment = assignments.at(c.header.step);
        if (topic == "commands") {
          if (!controller.empty() && c.header.writer_id != controller) continue;
          for (const auto& r : observe::command_records(c, assignment)) {
            stream_gaps[c.header.writer_id + "/" + r["channel"].get<std::string>()].add(c.header.step);
            if (!enough()) printer.print(r);
          }
          continue;
        }
        if (c.diagnostics.empty() || (!controller.empty() && c.header.writer_id != controller)) continue;
        Record r = observe::diagnostics_record(c, assignment);
        r["controller"] = c.header.writer_id;
        stream_gaps[c.header.writer_id].add(c.header.step);
        // The fields are checked against every controller's diagnostics of the first step seen,
        // once a later step shows they have all come; till then they wait.
        if (!diagnostics_checked && !first_diagnostics.empty() && c.header.step > first_diagnostics[0]["step"].get<int64_t>()) {
          // A late joiner's first step may hold only some controllers' commands (the others' had
          // left the reader's history): the fields come from a step that has them all.
          std::set<std::string> have, want;
          for (const auto& d : first_diagnostics) have.insert(d["controller"].get<std::string>());
          for (const auto& ch : assignment)
            if (ch.active.rfind("$", 0) != 0) want.insert(ch.active);
          if (std::includes(have.begin(), have.end(), want.begin(), want.end()) || over) check_diagnostics();
          else first_diagnostics.clear();
        }
        if (!diagnostics_checked) first_diagnostics.push_back(r);
        else if (!enough()) printer.print(r);
      }
    if (topic == "events")
      for (const auto& e : b.events)
        if (!enough()) printer.print(observe::event_record(e));
  }
  if (!diagnostics_checked && !first_diagnostics.empty()) check_diagnostics();
  long missed = state_gaps.missed;
  for (const auto& [k, g] : stream_gaps) missed += g.missed;
  const std::string why = g_stop_requested ? "stopped (signal)" : enough() ? "--count reached" : observer.end_reason();
  std::cerr << "ffsr-echo: " << topic << " of run " << run.run_id << ": printed " << printer.printed << ", missed " << missed
            << (topic == "events" ? " (not counted for events)" : " (step gaps)") << "; " << why << "\n";
  return 0;
}

}  // namespace
}  // namespace ffsr

int main(int argc, char** argv) {
  return ffsr::observe::tool_main(
      argc, argv, "ffsr-echo",
      "usage: ffsr-echo state|commands|diagnostics|events [--run RUN_ID|RESULTS_DIR] [--fields a,b,c]\n"
      "                 [--format json|table] [--count N] [--controller ID] [--idle-timeout 10]\n"
      "  prints each sample of a running run's topic (default run: the last one this user started)\n",
      ffsr::run_echo);
}

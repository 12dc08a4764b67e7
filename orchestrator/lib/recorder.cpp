#include "ffsr/recorder.hpp"
#include "ffsr/cli.hpp"
#include "ffsr/metrics.hpp"
#include "ffsr/protocol.hpp"

#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string_view>

namespace ffsr {
namespace {

void make_dirs(const std::string& path) {
  std::string partial;
  for (size_t i = 0; i <= path.size(); ++i) {
    if (i == path.size() || path[i] == '/') {
      if (!partial.empty() && mkdir(partial.c_str(), 0755) != 0 && errno != EEXIST)
        throw std::runtime_error("cannot create " + partial + ": " + std::strerror(errno));
    }
    if (i < path.size()) partial += path[i];
  }
}

/// A results file the run cannot go without: one that cannot be created stops it at the start.
std::unique_ptr<RowFile> open_file(const std::string& path) {
  auto f = std::make_unique<RowFile>(path);
  if (f->failed()) throw std::runtime_error(f->error());
  return f;
}

/// ",v" in the shortest text that reads back as exactly v (std::to_chars; several times faster
/// than %.17g).
void num(std::string& out, double v) {
  char buf[40];
  buf[0] = ',';
  const auto end = std::to_chars(buf + 1, buf + sizeof buf, v).ptr;
  out.append(buf, end);
}

/// v as a JSON number, shortest and exact, with ".0" when it reads as an integer (as
/// nlohmann::json writes a double); null when not finite.
void json_number(std::string& out, double v) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  char buf[40];
  const auto end = std::to_chars(buf, buf + sizeof buf, v).ptr;
  out.append(buf, end);
  if (std::find_if(buf, end, [](char c) { return c == '.' || c == 'e'; }) == end) out += ".0";
}

/// "t,step," at the start of a row.
void time_and_step(std::string& out, double t_s, int64_t step) {
  char buf[64];
  auto end = std::to_chars(buf, buf + sizeof buf, t_s).ptr;
  *end++ = ',';
  end = std::to_chars(end, buf + sizeof buf, static_cast<long long>(step)).ptr;
  *end++ = ',';
  out.append(buf, end);
}

void columns(std::string& out, const std::string& base, size_t count, const std::string& unit) {
  for (size_t i = 1; i <= count; ++i) out += "," + base + std::to_string(i) + " {" + unit + "}";
}

void target_row(std::string& r, const PlantSnapshot& p) {
  for (double v : p.end_effector_quaternion) num(r, v);
  for (double v : p.end_effector_angular_velocity_rad_s) num(r, v);
  for (double v : p.arm_on_base_force_N) num(r, v);
  for (double v : p.arm_on_base_torque_Nm) num(r, v);
  r += p.target_attached ? ",1" : ",0";
  for (double v : p.target_quaternion) num(r, v);
  for (const auto* a : {&p.target_position_m, &p.target_angular_velocity_rad_s, &p.target_linear_velocity_m_s,
                        &p.grapple_point_position_m, &p.grapple_point_velocity_m_s})
    for (double v : *a) num(r, v);
  r += p.contact_active ? ",1" : ",0";
  for (double v : p.contact_force_N) num(r, v);
  for (double v : p.contact_torque_Nm) num(r, v);
  num(r, p.contact_normal_force_N);
  num(r, p.contact_penetration_m);
  num(r, p.insertion_depth_m);
  num(r, p.screw_rotation_rad);
}

void spacecraft_row(std::string& r, const PlantSnapshot& p) {
  for (double v : p.orbit_quaternion) num(r, v);
  for (double v : p.orbit_euler_321_rad) num(r, v);
  for (double v : p.orbit_angular_velocity_rad_s) num(r, v);
  for (const auto* vec : {&p.hinge_angles_rad, &p.hinge_rates_rad_s})
    for (double v : *vec) num(r, v);
  for (double v : p.inertia_kgm2) num(r, v);
  for (const auto* a : {&p.cm_from_base_m, &p.magnetic_field_T, &p.applied_dipole_A_m2})
    for (double v : *a) num(r, v);
  r += p.dipole_saturated ? ",1" : ",0";
  for (const auto* a : {&p.gravity_gradient_torque_Nm, &p.aerodynamic_torque_Nm, &p.magnetic_torque_Nm})
    for (double v : *a) num(r, v);
  for (const auto* vec : {&p.wheel_torque_command_Nm, &p.wheel_voltage_V, &p.wheel_current_A, &p.wheel_energy_J})
    for (double v : *vec) num(r, v);
  for (uint8_t f : p.wheel_voltage_saturated) r += f ? ",1" : ",0";
}

}  // namespace

void split_header(const std::string& header, std::vector<std::string>& names, std::vector<std::string>& units) {
  size_t start = 0;
  const std::string line = header.substr(0, header.find('\n'));
  while (start <= line.size()) {
    size_t end = line.find(',', start);
    if (end == std::string::npos) end = line.size();
    const std::string cell = line.substr(start, end - start);
    const size_t brace = cell.find(" {");
    names.push_back(cell.substr(0, brace));
    units.push_back(brace == std::string::npos ? "" : cell.substr(brace + 2, cell.size() - brace - 3));
    start = end + 1;
  }
}

namespace {
std::string json_string(const std::string& s) { return nlohmann::json(s).dump(); }

/// out += json_string(s), without building a json for the common case: printable ASCII with
/// nothing to escape is quoted as it is (what nlohmann's dump() gives); anything else goes
/// through nlohmann as before.
void append_json_string(std::string& out, std::string_view s) {
  for (const char c : s)
    if (c == '"' || c == '\\' || static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) {
      out += json_string(std::string(s));
      return;
    }
  out += '"';
  out.append(s.data(), s.size());
  out += '"';
}

/// An MCAP log time: the simulated time in ns (never negative).
uint64_t log_time_ns(double t_s) { return static_cast<uint64_t>(std::llround(std::max(0.0, t_s) * 1e9)); }
}  // namespace

std::string json_from_row(const std::vector<std::string>& names, const std::string& row, const std::string& text_column) {
  std::string out = "{";
  out.reserve(row.size() + 32 * names.size());
  size_t start = 0, i = 0;
  const size_t len = row.size() - (row.empty() || row.back() != '\n' ? 0 : 1);
  while (start <= len && i < names.size()) {
    size_t end = row.find(',', start);
    if (end == std::string::npos || end > len) end = len;
    const std::string_view cell(row.data() + start, end - start);
    if (i) out += ',';
    append_json_string(out, names[i]);
    out += ':';
    const bool numeric = names[i] != text_column && !cell.empty() && cell.find_first_not_of("0123456789+-.e") == std::string_view::npos;
    if (numeric) out.append(cell.data(), cell.size());
    else append_json_string(out, cell);
    start = end + 1;
    ++i;
  }
  out += '}';
  return out;
}

std::string row_schema(const std::string& title, const std::vector<std::string>& names,
                       const std::vector<std::string>& units, const std::vector<std::string>& text) {
  nlohmann::json props = nlohmann::json::object();
  for (size_t i = 0; i < names.size(); ++i) {
    const bool is_text = std::find(text.begin(), text.end(), names[i]) != text.end();
    props[names[i]] = {{"type", is_text ? "string" : "number"}};
    if (!units[i].empty() && !is_text) props[names[i]]["description"] = units[i];
  }
  return nlohmann::json{{"title", title}, {"type", "object"}, {"properties", props}}.dump();
}

namespace {
void append_state_row(std::string& r, const wire::StateMsg& state) {
  const PlantSnapshot& p = state.plant;
  time_and_step(r, static_cast<double>(state.header.t_ns) * 1e-9, state.header.step);
  r += state.phase;
  for (double v : p.base_quaternion) num(r, v);
  for (double v : p.base_position_m) num(r, v);
  for (double v : p.base_angular_velocity_rad_s) num(r, v);
  for (double v : p.base_linear_velocity_m_s) num(r, v);
  for (const auto* vec : {&p.joint_angles_rad, &p.joint_rates_rad_s, &p.wheel_angles_rad, &p.wheel_speeds_rad_s})
    for (double v : *vec) num(r, v);
  for (double v : p.end_effector_position_m) num(r, v);
  for (double v : p.end_effector_velocity_m_s) num(r, v);
  for (double v : p.angular_momentum_Nms) num(r, v);
  for (double v : p.linear_momentum_Ns) num(r, v);
  num(r, p.kinetic_energy_J);
  num(r, p.max_body_angular_momentum_Nms);
  num(r, p.max_body_linear_momentum_Ns);
  for (double v : p.applied_joint_torque_Nm) num(r, v);
  for (double v : p.applied_wheel_torque_Nm) num(r, v);
  for (const auto* flags : {&p.joint_torque_saturated, &p.wheel_torque_saturated, &p.wheel_speed_saturated})
    for (uint8_t f : *flags) r += f ? ",1" : ",0";
  if (p.has_target) target_row(r, p);  // a robot alone keeps exactly the columns above
  if (p.has_spacecraft) spacecraft_row(r, p);
  r += "\n";
}
}  // namespace

std::string state_csv_row(const wire::StateMsg& state) {
  std::string r;
  r.reserve(2048);
  append_state_row(r, state);
  return r;
}

void extend_span(std::vector<StepSpan>& spans, const std::string& name, int64_t k) {
  if (spans.empty() || spans.back().name != name) spans.push_back({name, k, k, ""});
  else spans.back().last = k;
}

nlohmann::json summary_phases(const std::vector<StepSpan>& phases, const std::string& run_end) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& p : phases)
    out.push_back({{"name", p.name}, {"first_step", p.first}, {"last_step", p.last},
                   {"ended_by", p.ended_by.empty() && &p == &phases.back() ? "run end: " + run_end : p.ended_by}});
  return out;
}

nlohmann::json summary_assignments(const std::map<std::string, std::vector<StepSpan>>& by_channel) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [channel, spans] : by_channel) {
    // A channel no controller ever drove (joint_force in a scenario without a force
    // controller) is left out: it was zero throughout.
    if (std::all_of(spans.begin(), spans.end(), [](const StepSpan& s) { return s.name == kUnassignedZero; })) continue;
    for (const auto& s : spans)
      out.push_back({{"channel", channel}, {"controller", s.name}, {"first_step", s.first}, {"last_step", s.last}});
  }
  return out;
}

nlohmann::json summary_json(const RunSummary& run) {
  const double sim = step_time_s(run.steps, run.dt_s);
  return nlohmann::json{{"run_id", run.run_id},
                        {"scenario", run.scenario_name},
                        {"scenario_file", run.scenario_file},
                        {"end_reason", run.end_reason},
                        {"end_detail", run.end_detail},
                        {"steps", run.steps},
                        {"states_recorded", run.states_recorded},
                        {"dt_s", run.dt_s},
                        {"sim_time_s", sim},
                        {"wall_time_s", run.wall_time_s},
                        {"real_time_factor", run.wall_time_s > 0 ? sim / run.wall_time_s : 0.0},
                        {"phases", summary_phases(*run.phases, run.end_reason + " (" + run.end_detail + ")")},
                        {"assignments", summary_assignments(*run.assignments)},
                        {"faults", run.faults},
                        {"rejected_samples", run.rejected_samples},
                        {"participants", run.participants},
                        {"state_log_sha256", ""},
                        {"metrics", nlohmann::json::object()},
                        {"io_error", nullptr}};
}

Recorder::Recorder(const std::string& dir, const Scenario& scenario, bool mcap)
    : dir_(dir), width_joints_(scenario.robot.links.size()), width_wheels_(scenario.robot.wheels.size()),
      metrics_(scenario.metrics), dt_s_(scenario.dt_s) {
  make_dirs(dir);
  remove_stale(dir + "/summary.json");
  reserve_file(dir + "/summary.json", kSummaryReserveBytes);
  state_ = open_file(dir + "/state.csv");
  state_->hash_into(&state_hash_);  // the hash of what reaches the disk, whole rows only
  commands_ = open_file(dir + "/commands.csv");
  events_ = open_file(dir + "/events.jsonl");
  state_->append(state_csv_header(scenario));
  if (mcap) {
    mcap_ = std::make_unique<McapWriter>(dir + "/run.mcap", "", "ffsr-cosim");
    // The State as it travelled: its CDR bytes (the encapsulation header included) under the
    // wire's own IDL, which Foxglove decodes natively (docs/interface.md "run.mcap").
    mcap_state_ = mcap_->add_channel(mcap_->add_schema(wire::kStateIdlName, "omgidl", wire::idl_text()), "/ffsr/state", "cdr",
                                     {{"scenario", scenario.name}});
    const std::string command_schema =
        nlohmann::json{{"title", "ffsr.Command"},
                       {"type", "object"},
                       {"properties",
                        {{"step", {{"type", "integer"}}},
                         {"controller", {{"type", "string"}}},
                         {"role", {{"type", "string"}, {"description", "active, shadow or unapplied"}}},
                         {"channel", {{"type", "string"}}},
                         {"values", {{"type", "array"}, {"items", {{"type", "number"}}}, {"description", "N m"}}}}}}
            .dump();
    mcap_commands_ = mcap_->add_channel(mcap_->add_schema("ffsr.Command", "jsonschema", command_schema), "/ffsr/commands", "json");
    mcap_events_ = mcap_->add_channel(
        mcap_->add_schema("ffsr.Event", "jsonschema",
                          R"({"title":"ffsr.Event","type":"object","properties":{"kind":{"type":"string"},"step":{"type":"integer"}}})"),
        "/ffsr/events", "json");
  }
  const size_t width = std::max(width_joints_, width_wheels_);
  std::string ch = "t {s},step {1},controller {id},role {name},channel {name}";
  columns(ch, "value_", width, "N m");
  commands_->append(ch + "\n");
  worker_ = std::thread([this] { work(); });
}

Recorder::~Recorder() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    closing_ = true;
  }
  wake_.notify_one();
  worker_.join();  // writes what is still queued first
  write_out(true);
}

void Recorder::post(std::function<void()> job) {
  bool wake;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (finished_) return;  // after the summary: not part of the run's record
    queue_.push_back(std::move(job));
    wake = queue_.size() >= kWakeBatch;
  }
  if (wake) wake_.notify_one();
}

void Recorder::work() {
  // Below the loop's threads: formatting never takes a core from the plant, a controller, or the
  // orchestrator's own listener, which `ffsr run --pin-cpus` runs at nice 19 (so 10 was above it).
  setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 19);
  std::unique_lock<std::mutex> lock(mu_);
  for (;;) {
    // Woken by a full batch, a drain or the close, else every kWakePeriod: a wake-up per
    // queued row would cost the loop's core two context switches per row.
    wake_.wait_for(lock, kWakePeriod, [this] { return closing_ || draining_ || queue_.size() >= kWakeBatch; });
    // The flush is due also while the queue never empties (a run in one process outpaces
    // this thread): rows reach the files, and a full disk is found, on time.
    for (;;) {
      const bool flush_due = wall_seconds() - last_flush_s_ >= kFlushPeriodS || buffer_full();
      if (queue_.empty() && !flush_due) break;
      std::function<void()> job;
      if (!queue_.empty()) {
        job = std::move(queue_.front());
        queue_.pop_front();
      }
      busy_ = true;  // a drain waits for the flush too
      lock.unlock();
      try {
        if (job) job();
        if (flush_due) write_out(false);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "ffsr recorder: %s\n", e.what());
      }
      lock.lock();
      busy_ = false;
    }
    draining_ = false;  // else the wait above would return at once, holding the lock
    idle_.notify_all();
    if (closing_) return;  // everything written
  }
}

void Recorder::drain() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!queue_.empty() || busy_) {
    draining_ = true;
    wake_.notify_one();
    idle_.wait(lock);
  }
}

void JobQueue::push_back(std::function<void()> job) {
  if (size_ == ring_.size()) {
    std::vector<std::function<void()>> grown(std::max<size_t>(512, 2 * ring_.size()));
    for (size_t i = 0; i < size_; ++i) grown[i] = std::move(ring_[(head_ + i) % ring_.size()]);
    ring_.swap(grown);
    head_ = 0;
  }
  ring_[(head_ + size_) % ring_.size()] = std::move(job);
  ++size_;
}

void JobQueue::pop_front() {
  ring_[head_] = nullptr;
  head_ = (head_ + 1) % ring_.size();
  --size_;
}

std::unique_ptr<wire::StateMsg> Recorder::take_state() {
  std::lock_guard<std::mutex> lock(pool_mu_);
  if (free_states_.empty()) return std::make_unique<wire::StateMsg>();
  auto s = std::move(free_states_.back());
  free_states_.pop_back();
  return s;
}

std::unique_ptr<Recorder::CommandCopy> Recorder::take_command(const wire::CommandMsg& command, const std::string& role,
                                                              double t_s) {
  std::unique_ptr<CommandCopy> c;
  {
    std::lock_guard<std::mutex> lock(pool_mu_);
    if (free_commands_.empty()) {
      c = std::make_unique<CommandCopy>();
    } else {
      c = std::move(free_commands_.back());
      free_commands_.pop_back();
    }
  }
  c->command.header = command.header;
  c->role = role;
  c->t_s = t_s;
  return c;
}

void Recorder::give_back(wire::StateMsg* s) {
  s->cdr.reset();  // the received bytes go now, on this thread
  std::lock_guard<std::mutex> lock(pool_mu_);
  free_states_.emplace_back(s);
}

void Recorder::give_back(CommandCopy* c) {
  std::lock_guard<std::mutex> lock(pool_mu_);
  free_commands_.emplace_back(c);
}

// Each job works on a pooled copy (a pointer: the std::function holds it without allocating),
// and gives it back when done. A job dropped unrun (after finish) leaks its copy: never, in
// practice, as finish() runs every job queued before it.
void Recorder::state(const wire::StateMsg& state) {
  auto copy = take_state();
  *copy = state;
  wire::StateMsg* s = copy.release();
  post([this, s] {
    write_state(*s);
    give_back(s);
  });
}

// Each job copies only what it writes: the channels for commands.csv, the diagnostics for
// diagnostics_<id>.csv (a whole CommandMsg twice was the loop's largest copy).
void Recorder::command(const wire::CommandMsg& command, const std::string& role, double t_s) {
  auto copy = take_command(command, role, t_s);
  copy->command.channels = command.channels;
  CommandCopy* c = copy.release();
  post([this, c] {
    write_command(c->command, c->role, c->t_s);
    give_back(c);
  });
}

void Recorder::diagnostics(const wire::CommandMsg& command, const std::string& role, double t_s) {
  if (command.diagnostics.empty()) return;
  auto copy = take_command(command, role, t_s);
  copy->command.diagnostics = command.diagnostics;
  CommandCopy* c = copy.release();
  post([this, c] {
    write_diagnostics(c->command, c->role, c->t_s);
    give_back(c);
  });
}

void Recorder::event(const nlohmann::json& event) {
  const double t_s = event.contains("t_s") && event["t_s"].is_number() ? event["t_s"].get<double>() : 0.0;
  post([this, line = event.dump() + "\n", t_s] {
    events_->append(line);
    events_->flush();
    note(*events_);
    const uint64_t t = log_time_ns(t_s);
    if (mcap_) mcap_->message(mcap_events_, t, t, line.substr(0, line.size() - 1));
  });
}

void Recorder::write_state(const wire::StateMsg& state) {
  row_.clear();
  append_state_row(row_, state);
  state_->append(row_);
  const auto t = static_cast<uint64_t>(std::max<int64_t>(0, state.header.t_ns));
  // Received over DDS: the bytes that arrived; made in this process (a run in one process):
  // Cyclone's serializer on it, the bytes the plant's writer would have sent.
  if (mcap_) mcap_->message(mcap_state_, t, t, state.cdr ? *state.cdr : wire::state_cdr(state));
}

void Recorder::write_command(const wire::CommandMsg& command, const std::string& role, double t_s) {
  for (const auto& ch : command.channels) {
    std::string r;
    time_and_step(r, t_s, command.header.step);
    r += command.header.writer_id + "," + role + "," + ch.channel;
    for (double v : ch.values) num(r, v);
    r += "\n";
    commands_->append(r);
    if (!mcap_) continue;
    // {step, controller, role, channel, values} as JSON, written directly (nlohmann::json cost
    // the recorder more than the rest of the row), keys in nlohmann's sorted order.
    std::string m = "{\"channel\":";
    append_json_string(m, ch.channel);
    m += ",\"controller\":";
    append_json_string(m, command.header.writer_id);
    m += ",\"role\":";
    append_json_string(m, role);
    m += ",\"step\":" + std::to_string(command.header.step) + ",\"values\":[";
    for (size_t i = 0; i < ch.values.size(); ++i) {
      if (i) m += ',';
      json_number(m, ch.values[i]);
    }
    m += "]}";
    const uint64_t t = log_time_ns(t_s);
    mcap_->message(mcap_commands_, t, t, m);
  }
}

void Recorder::write_diagnostics(const wire::CommandMsg& command, const std::string& role, double t_s) {
  DiagnosticsFile& d = diagnostics_[command.header.writer_id];
  if (!d.file) {
    d.file = std::make_unique<RowFile>(dir_ + "/diagnostics_" + command.header.writer_id + ".csv");
    note(*d.file);  // one that cannot be created is a failed write like any other
    std::string header = "t {s},step {1},role {name}";
    for (const auto& [name, value] : command.diagnostics) {
      d.names.push_back(name);
      header += "," + name;
    }
    d.file->append(header + "\n");
    if (mcap_) {
      std::vector<std::string> units;
      split_header(header, d.columns, units);
      const std::string title = "ffsr.Diagnostics." + command.header.writer_id;
      d.mcap_channel = mcap_->add_channel(mcap_->add_schema(title, "jsonschema", row_schema(title, d.columns, units, {"role"})),
                                          "/ffsr/diagnostics/" + command.header.writer_id, "json");
    }
  }
  std::string r;
  time_and_step(r, t_s, command.header.step);
  r += role;
  const auto& diag = command.diagnostics;
  for (size_t i = 0; i < d.names.size(); ++i) {
    const std::string& name = d.names[i];
    // A controller names its diagnostics in the same order every step: look there first.
    auto it = i < diag.size() && diag[i].first == name
                  ? diag.begin() + static_cast<std::ptrdiff_t>(i)
                  : std::find_if(diag.begin(), diag.end(), [&](const auto& nv) { return nv.first == name; });
    if (it == diag.end()) r += ",";
    else num(r, it->second);
  }
  d.file->append(r + "\n");
  if (!mcap_) return;
  const uint64_t t = log_time_ns(t_s);
  mcap_->message(d.mcap_channel, t, t, json_from_row(d.columns, r, "role"));
}

void Recorder::note(const RowFile& file) {
  if (!file.failed() || failed_) return;
  std::lock_guard<std::mutex> lock(error_mu_);
  error_ = IoError{file.path(), file.cause(), file.error(), wall_seconds()};
  failed_ = true;
}

bool Recorder::buffer_full() const {
  for (const auto* f : {&state_, &events_, &commands_})
    if (*f && (*f)->buffered() >= kFlushBytes) return true;
  for (const auto& [id, d] : diagnostics_)
    if (d.file->buffered() >= kFlushBytes) return true;
  return mcap_ && mcap_->file().buffered() >= kFlushBytes;
}

// The state log first and run.mcap (a copy of the rest) last: on a disk that is filling, the
// files written first keep the most.
void Recorder::write_out(bool close) {
  last_flush_s_ = wall_seconds();
  auto out = [&](RowFile& f) {
    if (close) f.close();
    else f.flush();
    note(f);
  };
  for (auto* f : {&state_, &events_, &commands_})
    if (*f) out(**f);
  for (auto& [id, d] : diagnostics_) out(*d.file);
  if (mcap_) {
    if (close) mcap_->close();  // summary section and footer, after the last event
    else mcap_->flush();
    note(mcap_->file());
  }
  if (close && digest_.empty()) digest_ = state_hash_.hex_digest();
}

std::optional<IoError> Recorder::io_error() const {
  if (!failed_) return std::nullopt;
  std::lock_guard<std::mutex> lock(error_mu_);
  return error_;
}

nlohmann::json Recorder::finish(nlohmann::json summary, double started_s) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    finished_ = true;  // rows that come later are not part of the run's record
    queue_.push_back([this] { write_out(true); });
  }
  drain();
  summary["state_log_sha256"] = digest_;
  summary["metrics"] = evaluate_metrics(metrics_, dir_ + "/state.csv", dt_s_);  // the files are closed
  summary["states_recorded"] = state_->rows_written() > 0 ? state_->rows_written() - 1 : 0;  // the header is no state
  if (auto e = io_error()) {
    summary["io_error"] = {{"path", e->path}, {"error", e->cause}, {"wall_time_s", e->wall_s - started_s}};
    if (summary["end_reason"] != "error") {
      summary["end_detail"] = e->message + " (the run had ended " + summary["end_reason"].get<std::string>() + ": " +
                              summary["end_detail"].get<std::string>() + ")";
      summary["end_reason"] = "error";
    }
  }
  write_file_atomically(dir_ + "/summary.json", summary.dump(2) + "\n");
  return summary;
}

}  // namespace ffsr

// ffsr-bridge: a running run, live, for Foxglove (and any client of the Foxglove WebSocket
// protocol, subprotocol foxglove.websocket.v1). A pure observer (observer.hpp): it reads the run
// best-effort and writes nothing to it.
//   ffsr-bridge [--run RUN_ID|RESULTS_DIR] [--port 8765] [--host 127.0.0.1] [--queue-bytes 8388608]
//               [--viz-hz 30] [--idle-timeout 10] [--backfill 1000] [--socket-buffer-bytes 262144]
// Channels (JSON, JSON-schema): /ffsr/state, /ffsr/commands, /ffsr/events, /ffsr/diagnostics/<id>,
// /tf (foxglove.FrameTransforms), /scene (foxglove.SceneUpdate). Message timestamps are the
// step's simulated time (the `time` capability tells the client the current one). Joining
// late, it first serves on /ffsr/state the last --backfill steps before the first live one, from
// the run's state.csv.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <future>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <thread>

#include <unistd.h>

#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

#include "ffsr/cli.hpp"
#include "ffsr/recorder.hpp"
#include "observer.hpp"

namespace ffsr {
namespace {

using Server = websocketpp::server<websocketpp::config::asio>;
using Hdl = websocketpp::connection_hdl;
using nlohmann::json;
constexpr const char* kSubprotocol = "foxglove.websocket.v1";

// ---- JSON schemas of the Foxglove well-known types used (after foxglove/schemas' jsonschema) ----
json number() { return {{"type", "number"}}; }
json object(const std::string& title, json props) { return {{"title", title}, {"type", "object"}, {"properties", std::move(props)}}; }
json time_schema() { return object("time", {{"sec", {{"type", "integer"}, {"minimum", 0}}}, {"nsec", {{"type", "integer"}, {"minimum", 0}}}}); }
json vector3_schema() { return object("foxglove.Vector3", {{"x", number()}, {"y", number()}, {"z", number()}}); }
json quaternion_schema() { return object("foxglove.Quaternion", {{"x", number()}, {"y", number()}, {"z", number()}, {"w", number()}}); }
json point3_schema() { return object("foxglove.Point3", {{"x", number()}, {"y", number()}, {"z", number()}}); }
json color_schema() { return object("foxglove.Color", {{"r", number()}, {"g", number()}, {"b", number()}, {"a", number()}}); }
json pose_schema() { return object("foxglove.Pose", {{"position", vector3_schema()}, {"orientation", quaternion_schema()}}); }
json array_of(json items) { return {{"type", "array"}, {"items", std::move(items)}}; }

std::string frame_transforms_schema() {
  const json tf = object("foxglove.FrameTransform", {{"timestamp", time_schema()}, {"parent_frame_id", {{"type", "string"}}},
                                                     {"child_frame_id", {{"type", "string"}}}, {"translation", vector3_schema()},
                                                     {"rotation", quaternion_schema()}});
  return object("foxglove.FrameTransforms", {{"transforms", array_of(tf)}}).dump();
}

std::string scene_update_schema() {
  const json cube = object("foxglove.CubePrimitive", {{"pose", pose_schema()}, {"size", vector3_schema()}, {"color", color_schema()}});
  const json sphere = object("foxglove.SpherePrimitive", {{"pose", pose_schema()}, {"size", vector3_schema()}, {"color", color_schema()}});
  const json line = object("foxglove.LinePrimitive",
                           {{"type", {{"type", "integer"}, {"enum", {0, 1, 2}}, {"description", "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"}}},
                            {"pose", pose_schema()}, {"thickness", number()}, {"scale_invariant", {{"type", "boolean"}}},
                            {"points", array_of(point3_schema())}, {"color", color_schema()}, {"colors", array_of(color_schema())},
                            {"indices", array_of({{"type", "integer"}, {"minimum", 0}})}});
  const json kv = object("foxglove.KeyValuePair", {{"key", {{"type", "string"}}}, {"value", {{"type", "string"}}}});
  const json generic = {{"type", "object"}};  // primitives this bridge never sends
  const json entity = object("foxglove.SceneEntity",
                             {{"timestamp", time_schema()}, {"frame_id", {{"type", "string"}}}, {"id", {{"type", "string"}}},
                              {"lifetime", object("duration", {{"sec", {{"type", "integer"}}}, {"nsec", {{"type", "integer"}}}})},
                              {"frame_locked", {{"type", "boolean"}}}, {"metadata", array_of(kv)}, {"arrows", array_of(generic)},
                              {"cubes", array_of(cube)}, {"spheres", array_of(sphere)}, {"cylinders", array_of(generic)},
                              {"lines", array_of(line)}, {"triangles", array_of(generic)}, {"texts", array_of(generic)},
                              {"models", array_of(generic)}});
  const json deletion = object("foxglove.SceneEntityDeletion", {{"timestamp", time_schema()},
                                                                {"type", {{"type", "integer"}, {"enum", {0, 1}}}},
                                                                {"id", {{"type", "string"}}}});
  return object("foxglove.SceneUpdate", {{"deletions", array_of(deletion)}, {"entities", array_of(entity)}}).dump();
}

json stamp(int64_t t_ns) { return {{"sec", t_ns / 1000000000}, {"nsec", t_ns % 1000000000}}; }
json vec(const std::array<double, 3>& v) { return {{"x", v[0]}, {"y", v[1]}, {"z", v[2]}}; }
json quat(const std::array<double, 4>& q) { return {{"x", q[1]}, {"y", q[2]}, {"z", q[3]}, {"w", q[0]}}; }  // ours: w, x, y, z
json color(double r, double g, double b, double a = 1.0) { return {{"r", r}, {"g", g}, {"b", b}, {"a", a}}; }

/// world -> base, world -> end_effector, world -> target (with a target).
std::string frame_transforms(const wire::StateMsg& s) {
  const PlantSnapshot& p = s.plant;
  const json t = stamp(s.header.t_ns);
  auto tf = [&](const char* child, const std::array<double, 3>& x, const std::array<double, 4>& q) {
    return json{{"timestamp", t}, {"parent_frame_id", "world"}, {"child_frame_id", child}, {"translation", vec(x)}, {"rotation", quat(q)}};
  };
  json list = json::array({tf("base", p.base_position_m, p.base_quaternion),
                           tf("end_effector", p.end_effector_position_m, p.end_effector_quaternion)});
  if (p.has_target) list.push_back(tf("target", p.target_position_m, p.target_quaternion));
  return json{{"transforms", list}}.dump();
}

/// A cube for the base, a sphere for the end-effector with a line from the base to it (the arm,
/// straightened), a cube for the target and a sphere for its grapple point.
std::string scene_update(const wire::StateMsg& s) {
  const PlantSnapshot& p = s.plant;
  const json t = stamp(s.header.t_ns);
  auto entity = [&](const std::string& id) {
    return json{{"timestamp", t}, {"frame_id", "world"}, {"id", id}, {"lifetime", {{"sec", 0}, {"nsec", 0}}}, {"frame_locked", false},
                {"metadata", json::array()}, {"arrows", json::array()}, {"cubes", json::array()}, {"spheres", json::array()},
                {"cylinders", json::array()}, {"lines", json::array()}, {"triangles", json::array()}, {"texts", json::array()},
                {"models", json::array()}};
  };
  auto pose = [](const std::array<double, 3>& x, const std::array<double, 4>& q) { return json{{"position", vec(x)}, {"orientation", quat(q)}}; };
  const std::array<double, 4> identity{1, 0, 0, 0};
  json base = entity("base");
  base["cubes"].push_back({{"pose", pose(p.base_position_m, p.base_quaternion)}, {"size", vec({1, 1, 1})}, {"color", color(0.8, 0.8, 0.85)}});
  json arm = entity("end_effector");
  arm["spheres"].push_back({{"pose", pose(p.end_effector_position_m, identity)}, {"size", vec({0.1, 0.1, 0.1})}, {"color", color(1, 0.5, 0)}});
  arm["lines"].push_back({{"type", 0}, {"pose", pose({0, 0, 0}, identity)}, {"thickness", 0.03}, {"scale_invariant", false},
                          {"points", json::array({vec(p.base_position_m), vec(p.end_effector_position_m)})},
                          {"color", color(1, 0.5, 0)}, {"colors", json::array()}, {"indices", json::array()}});
  json entities = json::array({base, arm});
  if (p.has_target) {
    json target = entity("target");
    target["cubes"].push_back({{"pose", pose(p.target_position_m, p.target_quaternion)}, {"size", vec({0.5, 0.5, 0.5})},
                               {"color", color(0.2, 0.6, 1, p.target_attached ? 1.0 : 0.8)}});
    target["spheres"].push_back({{"pose", pose(p.grapple_point_position_m, identity)}, {"size", vec({0.06, 0.06, 0.06})}, {"color", color(0, 1, 0)}});
    entities.push_back(target);
  }
  return json{{"deletions", json::array()}, {"entities", entities}}.dump();
}

struct Channel {
  uint32_t id = 0;
  std::string topic, schema_name, schema;
  long served = 0;  // messages sent (one per subscriber)
};

struct Client {
  std::map<uint32_t, uint32_t> subscriptions;  // subscription id -> channel id
  long sent = 0, dropped = 0;
  std::string name;
};

/// The WebSocket side. Everything below runs on the server's one asio thread; the DDS loop
/// hands it work with post().
class Bridge {
 public:
  /// `queue_bytes`: a client's send queue bound; `socket_buffer_bytes`: its socket's send buffer
  /// (what the kernel holds for it besides, so that a stalled client is found out soon).
  Bridge(const std::string& run_id, size_t queue_bytes, int socket_buffer_bytes) : run_id_(run_id), queue_bytes_(queue_bytes) {
    server_.clear_access_channels(websocketpp::log::alevel::all);
    server_.clear_error_channels(websocketpp::log::elevel::all);
    server_.set_error_channels(websocketpp::log::elevel::fatal);
    server_.init_asio();
    server_.set_reuse_addr(true);
    server_.set_tcp_post_init_handler([this, socket_buffer_bytes](Hdl h) {
      websocketpp::lib::error_code ec;
      auto con = server_.get_con_from_hdl(h, ec);
      if (!con) return;
      websocketpp::lib::asio::error_code aec;
      con->get_socket().set_option(websocketpp::lib::asio::socket_base::send_buffer_size(socket_buffer_bytes), aec);
      if (aec) std::cerr << "ffsr-bridge: cannot set a client's send buffer: " << aec.message() << "\n";
      con->get_socket().set_option(websocketpp::lib::asio::ip::tcp::no_delay(true), aec);
    });
    server_.set_validate_handler([this](Hdl h) { return validate(h); });
    server_.set_open_handler([this](Hdl h) { open(h); });
    server_.set_close_handler([this](Hdl h) { close(h); });
    server_.set_message_handler([this](Hdl h, Server::message_ptr m) { message(h, m); });
  }

  /// Listens (port 0: any free one); returns the port.
  int listen(const std::string& host, int port) {
    websocketpp::lib::asio::error_code ec;
    server_.listen(websocketpp::lib::asio::ip::tcp::endpoint(websocketpp::lib::asio::ip::make_address(host), static_cast<uint16_t>(port)), ec);
    if (ec) throw std::runtime_error("cannot listen on " + host + ":" + std::to_string(port) + ": " + ec.message());
    server_.start_accept();
    const int bound = server_.get_local_endpoint(ec).port();
    thread_ = std::thread([this] { server_.run(); });
    return bound;
  }

  void post(std::function<void()> job) { websocketpp::lib::asio::post(server_.get_io_service(), std::move(job)); }

  /// A channel (advertised to every client now and on connection); returns its id.
  uint32_t add_channel(const std::string& topic, const std::string& schema_name, const std::string& schema) {
    const uint32_t id = next_channel_++;
    post([this, id, topic, schema_name, schema] {
      channels_[id] = Channel{id, topic, schema_name, schema, 0};
      const std::string ad = advertise({id});
      for (auto& [h, c] : clients_) send_text(h, ad);
    });
    return id;
  }

  /// One message on channel `id` to each of its subscribers, stamped `t_ns`.
  void publish(uint32_t id, int64_t t_ns, std::shared_ptr<const std::string> payload) {
    post([this, id, t_ns, payload] {
      auto ch = channels_.find(id);
      if (ch == channels_.end()) return;
      for (auto& [h, c] : clients_)
        for (const auto& [sub, channel] : c.subscriptions)
          if (channel == id) {
            std::string frame(13, '\0');
            frame[0] = 1;  // opcode: message data
            put_le(&frame[1], sub, 4);
            put_le(&frame[5], static_cast<uint64_t>(std::max<int64_t>(0, t_ns)), 8);
            frame += *payload;
            if (send_binary(h, c, frame)) ++ch->second.served;
          }
    });
  }

  /// The `time` capability: the current (simulated) time, to every client.
  void time(int64_t t_ns) {
    post([this, t_ns] {
      std::string frame(9, '\0');
      frame[0] = 2;  // opcode: time
      put_le(&frame[1], static_cast<uint64_t>(std::max<int64_t>(0, t_ns)), 8);
      for (auto& [h, c] : clients_) send_binary(h, c, frame, false);
    });
  }

  /// Closes every connection, stops the server; returns the summary.
  json stop() {
    std::promise<json> done;
    post([this, &done] {
      websocketpp::lib::error_code ec;
      server_.stop_listening(ec);
      for (auto& [h, c] : clients_) server_.close(h, websocketpp::close::status::going_away, "the run ended", ec);
      done.set_value(summary());
    });
    json s = done.get_future().get();
    // Give the close handshakes a moment, then stop the loop whatever the clients do.
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    server_.stop();
    thread_.join();
    return s;
  }

 private:
  static void put_le(char* out, uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) out[i] = static_cast<char>((v >> (8 * i)) & 0xff);
  }

  std::string advertise(const std::vector<uint32_t>& ids) {
    json list = json::array();
    for (uint32_t id : ids) {
      const Channel& c = channels_.at(id);
      list.push_back({{"id", c.id}, {"topic", c.topic}, {"encoding", "json"}, {"schemaName", c.schema_name},
                      {"schema", c.schema}, {"schemaEncoding", "jsonschema"}});
    }
    return json{{"op", "advertise"}, {"channels", list}}.dump();
  }

  bool validate(Hdl h) {
    auto con = server_.get_con_from_hdl(h);
    for (const auto& p : con->get_requested_subprotocols())
      if (p == kSubprotocol) {
        con->select_subprotocol(kSubprotocol);
        return true;
      }
    con->set_status(websocketpp::http::status_code::bad_request);
    return false;
  }

  void open(Hdl h) {
    Client c;
    websocketpp::lib::error_code ec;
    auto con = server_.get_con_from_hdl(h, ec);
    c.name = con ? con->get_remote_endpoint() : "?";
    clients_[h] = c;
    ++connections_;
    send_text(h, json{{"op", "serverInfo"}, {"name", "ffsr-bridge"}, {"capabilities", {"time"}}, {"supportedEncodings", json::array()},
                      {"metadata", {{"run_id", run_id_}}}, {"sessionId", run_id_}}
                     .dump());
    std::vector<uint32_t> ids;
    for (const auto& [id, ch] : channels_) ids.push_back(id);
    if (!ids.empty()) send_text(h, advertise(ids));
  }

  void close(Hdl h) {
    auto it = clients_.find(h);
    if (it == clients_.end()) return;
    gone_.push_back(it->second);
    clients_.erase(it);
  }

  void status(Hdl h, int level, const std::string& text) {
    send_text(h, json{{"op", "status"}, {"level", level}, {"message", text}}.dump());
  }

  void message(Hdl h, Server::message_ptr m) {
    auto it = clients_.find(h);
    if (it == clients_.end()) return;
    if (m->get_opcode() != websocketpp::frame::opcode::text) return status(h, 2, "this server takes no client messages");
    const json j = json::parse(m->get_payload(), nullptr, false);
    const std::string op = j.is_object() ? j.value("op", "") : "";
    Client& c = it->second;
    if (op == "subscribe" && j.contains("subscriptions") && j["subscriptions"].is_array()) {
      for (const auto& s : j["subscriptions"]) {
        const uint32_t sub = s.value("id", 0u), channel = s.value("channelId", 0u);
        if (!channels_.count(channel)) status(h, 1, "no channel " + std::to_string(channel));
        else c.subscriptions[sub] = channel;
      }
    } else if (op == "unsubscribe" && j.contains("subscriptionIds") && j["subscriptionIds"].is_array()) {
      for (const auto& s : j["subscriptionIds"])
        if (s.is_number_unsigned()) c.subscriptions.erase(s.get<uint32_t>());
    } else {
      status(h, 1, "unsupported operation " + (op.empty() ? std::string("(none)") : op));
    }
  }

  void send_text(Hdl h, const std::string& text) {
    websocketpp::lib::error_code ec;
    server_.send(h, text, websocketpp::frame::opcode::text, ec);
  }

  /// Sends unless this client's send queue already holds queue_bytes_: a stalled client loses
  /// frames, for itself only (counted).
  bool send_binary(Hdl h, Client& c, const std::string& frame, bool count = true) {
    websocketpp::lib::error_code ec;
    auto con = server_.get_con_from_hdl(h, ec);
    if (ec || !con) return false;
    if (con->get_buffered_amount() > queue_bytes_) {
      if (count) ++c.dropped;
      return false;
    }
    con->send(frame.data(), frame.size(), websocketpp::frame::opcode::binary);
    if (count) ++c.sent;
    return true;
  }

  json summary() {
    json per_channel = json::object();
    for (const auto& [id, ch] : channels_) per_channel[ch.topic] = ch.served;
    std::vector<Client> all = gone_;
    for (const auto& [h, c] : clients_) all.push_back(c);
    long sent = 0, dropped = 0;
    json per_client = json::array();
    for (const auto& c : all) {
      sent += c.sent;
      dropped += c.dropped;
      per_client.push_back({{"client", c.name}, {"sent", c.sent}, {"dropped", c.dropped}});
    }
    return {{"connections", connections_}, {"sent", sent}, {"dropped", dropped}, {"served", per_channel}, {"clients", per_client}};
  }

  Server server_;
  std::thread thread_;
  std::string run_id_;
  size_t queue_bytes_;
  std::atomic<uint32_t> next_channel_{1};
  std::map<uint32_t, Channel> channels_;
  std::map<Hdl, Client, std::owner_less<Hdl>> clients_;
  std::vector<Client> gone_;  // closed connections
  long connections_ = 0;
};

int run_bridge(const Args& args) {
  const observe::RunInfo run = observe::find_run(args.get("run", ""));
  std::vector<std::string> names, units;
  observe::state_columns(run.folder, args.number("timeout", 60.0), names, units);
  observe::RunObserver observer(run, "bridge_" + std::to_string(getpid()), args.number("idle-timeout", 10.0));
  Bridge bridge(run.run_id, static_cast<size_t>(args.number("queue-bytes", 8 << 20)),
                static_cast<int>(args.number("socket-buffer-bytes", 256 << 10)));
  const uint32_t state_ch = bridge.add_channel("/ffsr/state", "ffsr.State", row_schema("ffsr.State", names, units, {"phase"}));
  const uint32_t command_ch = bridge.add_channel(
      "/ffsr/commands", "ffsr.Command",
      observe::object_schema_of("ffsr.Command", observe::command_fields()));
  const uint32_t event_ch = bridge.add_channel(
      "/ffsr/events", "ffsr.Event", observe::object_schema_of("ffsr.Event", {{"kind", "string"}, {"step", "integer"}, {"t_s", "number"}}));
  const uint32_t tf_ch = bridge.add_channel("/tf", "foxglove.FrameTransforms", frame_transforms_schema());
  const uint32_t scene_ch = bridge.add_channel("/scene", "foxglove.SceneUpdate", scene_update_schema());
  std::map<std::string, uint32_t> diagnostics_ch;
  const int port = bridge.listen(args.get("host", "127.0.0.1"), static_cast<int>(args.number("port", 8765)));
  std::cout << "ffsr-bridge: run " << run.run_id << " on ws://" << args.get("host", "127.0.0.1") << ":" << port << " ("
            << kSubprotocol << ")" << std::endl;

  install_stop_handlers();
  const double viz_period_s = 1.0 / std::max(0.1, args.number("viz-hz", 30.0));
  double last_viz_s = -1e9;
  observe::GapCounter gaps;
  const int64_t backfill = static_cast<int64_t>(args.number("backfill", 1000));
  long backfilled = 0;
  int64_t backfill_to = backfill > 0 ? -1 : -2;  // -1: not yet joined, -2: done (or none)
  double backfill_until_s = 0;
  std::vector<wire::StateMsg> held;  // live states while the backfill waits for state.csv
  auto share = [](std::string s) { return std::make_shared<const std::string>(std::move(s)); };
  // A command's role comes from its own step's State. The plant writes State{k} to the
  // controllers before the observers, so a fast controller's Command{k} can come before
  // State{k}: it waits here for it (for at most kEarlyKept commands, or the run's end).
  observe::AssignmentHistory assignments;
  int64_t last_state_step = -1;
  std::vector<wire::CommandMsg> early;
  constexpr size_t kEarlyKept = 256;
  auto publish_command = [&](const wire::CommandMsg& c) {
    const wire::Assignment& assignment = assignments.at(c.header.step);
    for (const auto& r : observe::command_records(c, assignment)) bridge.publish(command_ch, c.header.t_ns, share(r.dump()));
    if (c.diagnostics.empty()) return;
    std::vector<std::string> diag_units;
    const nlohmann::ordered_json d = observe::diagnostics_record(c, assignment, &diag_units);
    auto ch = diagnostics_ch.find(c.header.writer_id);
    if (ch == diagnostics_ch.end()) {
      std::vector<std::string> diag_names, all_units = {"s", "1", "name"};
      for (const auto& [k, v] : d.items()) diag_names.push_back(k);
      all_units.insert(all_units.end(), diag_units.begin(), diag_units.end());
      const std::string title = "ffsr.Diagnostics." + c.header.writer_id;
      ch = diagnostics_ch.emplace(c.header.writer_id, bridge.add_channel("/ffsr/diagnostics/" + c.header.writer_id, title,
                                                                         row_schema(title, diag_names, all_units, {"role"})))
               .first;
    }
    bridge.publish(ch->second, c.header.t_ns, share(d.dump()));
  };
  while (!g_stop_requested && !observer.over(1.0)) {
    observe::RunObserver::Batch b = observer.wait(0.1);
    if (backfill_to == -1 && !b.states.empty()) {
      backfill_to = b.states.front().header.step;  // joined late: a run paused at step 0 has sent State{0} already
      backfill_until_s = wall_seconds() + 5.0;
    }
    if (backfill_to >= 0) {  // the steps before the first live one, from the run's own state.csv
      held.insert(held.end(), b.states.begin(), b.states.end());
      std::vector<std::string> rows;
      const bool complete = observe::state_rows(run.folder, std::max<int64_t>(0, backfill_to - backfill), backfill_to, rows);
      if (!complete && wall_seconds() < backfill_until_s && !observer.over(0)) {
        b.states.clear();
      } else {
        for (const auto& row : rows) {
          gaps.add(std::strtoll(row.c_str() + row.find(',') + 1, nullptr, 10));
          ++backfilled;
          bridge.publish(state_ch, std::llround(std::strtod(row.c_str(), nullptr) * 1e9), share(observe::row_json(names, row)));
        }
        b.states = std::move(held);
        held.clear();
        backfill_to = -2;  // done
      }
    }
    for (const auto& s : b.states) {
      gaps.add(s.header.step);
      assignments.add(s.header.step, s.assignment);
      last_state_step = std::max(last_state_step, s.header.step);
      bridge.time(s.header.t_ns);
      bridge.publish(state_ch, s.header.t_ns, share(observe::state_json(names, s)));
      const double now = wall_seconds();
      if (now - last_viz_s >= viz_period_s) {
        last_viz_s = now;
        bridge.publish(tf_ch, s.header.t_ns, share(frame_transforms(s)));
        bridge.publish(scene_ch, s.header.t_ns, share(scene_update(s)));
      }
    }
    std::vector<wire::CommandMsg> commands = std::move(early);
    early.clear();
    commands.insert(commands.end(), std::make_move_iterator(b.commands.begin()), std::make_move_iterator(b.commands.end()));
    const bool over = observer.over(0.0);
    for (auto& c : commands) {
      if (c.header.step > last_state_step && !over && early.size() < kEarlyKept) early.push_back(std::move(c));
      else publish_command(c);
    }
    for (const auto& e : b.events) bridge.publish(event_ch, e.header.t_ns, share(observe::event_record(e).dump()));
  }
  for (const auto& c : early) publish_command(c);
  json s = bridge.stop();
  s["run_id"] = run.run_id;
  s["states_received"] = gaps.received;
  s["states_missed"] = gaps.missed;
  s["states_backfilled"] = backfilled;
  s["end"] = g_stop_requested ? "stopped (signal)" : observer.end_reason();
  std::cout << "ffsr-bridge: served " << s.dump() << std::endl;
  return 0;
}

}  // namespace
}  // namespace ffsr

int main(int argc, char** argv) {
  return ffsr::observe::tool_main(
      argc, argv, "ffsr-bridge",
      "usage: ffsr-bridge [--run RUN_ID|RESULTS_DIR] [--port 8765] [--host 127.0.0.1] [--queue-bytes N]\n"
      "                   [--viz-hz 30] [--idle-timeout 10] [--backfill 1000] [--socket-buffer-bytes 262144]\n"
      "  serves a running run live over the Foxglove WebSocket protocol (foxglove.websocket.v1);\n"
      "  default run: the last one this user started. Exits when the run ends.\n",
      ffsr::run_bridge);
}

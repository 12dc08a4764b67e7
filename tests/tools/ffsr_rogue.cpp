// ffsr-rogue: an attacker for the integration tests, built from idl/ffsr.idl alone (the C types
// idlc generates and the Cyclone DDS C API; none of the project's own code). It joins a run's
// partitions as a participant of its own and forges what the run's processes write, each writer
// claiming in its USER_DATA the id it forges, as a careful attacker would:
//   --attack bad-commands  for --count States from --first-step on, four bad commands each: from
//                          a stranger, from another run, for a stale step, non-finite
//   --attack forge         once the run's readers have matched it: a Grant with every source
//                          zero, a Grant with stop, a RunStatus `ended`, a start grant, a State
//                          from a stranger, a State from `plant` one step ahead, a Command under
//                          --impersonate with valid values and one with NaN, and a ControlRequest
//                          `stop` without the token (--rounds times)
//   --attack follow        for --count States, at once a NaN Command under --impersonate for
//                          that step, racing the real controller
//   --attack listen        readers on every topic of the run (State, Command, Grant, RunStatus,
//                          Announcement, Event, ControlReply) for --listen-s seconds or until
//                          SIGTERM; prints "listening" once they exist, then what it received
//                          (counts per topic; the number of distinct State steps, the first, the last)
//   --attack writers       tries to create a writer on each of --topics (comma-separated) and
//                          prints, per topic, "ok" or the DDS error (e.g. Not Allowed By Security)
// With --keys DIR --secure-identity NAME it joins with DDS Security as identity NAME of an
// `ffsr keys init DIR` folder (the files' layout: docs/deployment.md, "Security").
// It prints one JSON line: its participant GUID and what it sent (or received), per topic.
#include <dds/dds.h>
#include <signal.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "ffsr.h"  // idlc, from idl/ffsr.idl

namespace {

std::map<std::string, std::string> parse(int argc, char** argv) {
  std::map<std::string, std::string> a;
  for (int i = 1; i + 1 < argc; i += 2)
    if (std::strncmp(argv[i], "--", 2) == 0) a[argv[i] + 2] = argv[i + 1];
  return a;
}

volatile sig_atomic_t g_stop = 0;

// DDS Security as identity `name` of an `ffsr keys init` folder: Cyclone's plugins, the
// participant QoS properties of the DDS Security specification.
void secure_qos(dds_qos_t* q, const std::string& dir, const std::string& name) {
  const std::string id = dir + "/identities/" + name;
  const std::string props[][2] = {
      {"dds.sec.auth.library.path", "dds_security_auth"},     {"dds.sec.auth.library.init", "init_authentication"},
      {"dds.sec.auth.library.finalize", "finalize_authentication"},
      {"dds.sec.crypto.library.path", "dds_security_crypto"}, {"dds.sec.crypto.library.init", "init_crypto"},
      {"dds.sec.crypto.library.finalize", "finalize_crypto"},
      {"dds.sec.access.library.path", "dds_security_ac"},     {"dds.sec.access.library.init", "init_access_control"},
      {"dds.sec.access.library.finalize", "finalize_access_control"},
      {"dds.sec.auth.identity_ca", "file:" + dir + "/ca.pem"},
      {"dds.sec.auth.identity_certificate", "file:" + id + ".pem"},
      {"dds.sec.auth.private_key", "file:" + id + ".key"},
      {"dds.sec.access.governance", "file:" + dir + "/governance.p7s"},
      {"dds.sec.access.permissions_ca", "file:" + dir + "/ca.pem"},
      {"dds.sec.access.permissions", "file:" + dir + "/permissions.p7s"},
  };
  for (const auto& p : props) dds_qset_prop(q, p[0].c_str(), p[1].c_str());
}

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

char* s(const std::string& x) { return const_cast<char*>(x.c_str()); }

dds_sequence_double doubles(std::vector<double>& v) {
  return dds_sequence_double{static_cast<uint32_t>(v.size()), static_cast<uint32_t>(v.size()), v.data(), false};
}

struct Rogue {
  std::string run_id, impersonate;
  size_t joints = 3, wheels = 3;
  dds_entity_t participant = 0, publisher = 0, subscriber = 0;
  std::map<std::string, long> sent;
  std::map<std::string, long> denied;  // writers its security permissions refused

  // A writer whose USER_DATA claims `claim`, with the QoS the run's readers ask for.
  dds_entity_t writer(const dds_topic_descriptor_t* desc, const char* topic, const std::string& claim, bool latched) {
    dds_entity_t t = dds_create_topic(participant, desc, topic, nullptr, nullptr);
    dds_qos_t* q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
    dds_qset_durability(q, latched ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, latched ? 1 : 64);
    dds_qset_userdata(q, claim.data(), claim.size());
    dds_entity_t w = dds_create_writer(publisher, t, q, nullptr);
    dds_delete_qos(q);
    if (w == DDS_RETCODE_NOT_ALLOWED_BY_SECURITY) {  // its permissions: it forges what it may
      std::fprintf(stderr, "rogue: writer on %s: %s (skipped)\n", topic, dds_strretcode(w));
      ++denied[topic];
    } else if (w < 0) {
      std::fprintf(stderr, "rogue: writer on %s: %s\n", topic, dds_strretcode(w));
      std::exit(1);
    }
    return w;
  }
  dds_entity_t reader(const dds_topic_descriptor_t* desc, const char* topic, bool latched) {
    dds_entity_t t = dds_create_topic(participant, desc, topic, nullptr, nullptr);
    dds_qos_t* q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
    dds_qset_durability(q, latched ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
    dds_qset_history(q, latched ? DDS_HISTORY_KEEP_LAST : DDS_HISTORY_KEEP_ALL, 1);
    dds_qset_ignorelocal(q, DDS_IGNORELOCAL_PARTICIPANT);
    dds_entity_t r = dds_create_reader(subscriber, t, q, nullptr);
    dds_delete_qos(q);
    return r;
  }
  void write(dds_entity_t w, const void* sample, const char* topic) {
    if (dds_write(w, sample) == DDS_RETCODE_OK) ++sent[topic];
  }

  // The strings must outlive the write: callers pass ones that do (members, constants, or
  // arguments of the call that writes).
  ffsr_wire_Header header(const std::string& run, const std::string& writer, int64_t step) {
    return ffsr_wire_Header{s(run), 0, step, step * 10000000, s(writer)};
  }
  const std::string orchestrator = "orchestrator", plant = "plant", stranger = "rogue_plant";

  void command(dds_entity_t w, const std::string& run, const std::string& writer, int64_t step, double value) {
    std::vector<double> v(joints, value);
    ffsr_wire_ChannelCommand ch{s("joints"), doubles(v)};
    ffsr_wire_Command c{};
    c.header = header(run, writer, step);
    c.channels = dds_sequence_ffsr_wire_ChannelCommand{1, 1, &ch, false};
    write(w, &c, "ffsr_command");
  }

  void state(dds_entity_t w, const std::string& writer, int64_t step) {
    std::vector<double> n(joints, 0.0), m(wheels, 0.0);
    std::vector<uint8_t> fn(joints, 0), fm(wheels, 0);
    ffsr_wire_State st{};
    st.header = header(run_id, writer, step);
    st.phase = s("reach");
    st.base_quaternion[0] = 1;
    st.joint_angles = st.joint_rates = st.applied_joint_torque = doubles(n);
    st.wheel_angles = st.wheel_speeds = st.applied_wheel_torque = doubles(m);
    st.joint_torque_saturated = dds_sequence_bool{static_cast<uint32_t>(joints), static_cast<uint32_t>(joints),
                                                  reinterpret_cast<bool*>(fn.data()), false};
    st.wheel_torque_saturated = st.wheel_speed_saturated = dds_sequence_bool{
        static_cast<uint32_t>(wheels), static_cast<uint32_t>(wheels), reinterpret_cast<bool*>(fm.data()), false};
    st.end_effector_quaternion[0] = 1;
    st.target_quaternion[0] = 1;
    write(w, &st, "ffsr_state");
  }
};

// Waits until `w` has matched at least `n` readers (then they can receive what it writes,
// once they have matched it too: see the settle time below).
bool matched(dds_entity_t w, uint32_t n, double until) {
  if (w < 0) return true;  // a writer it may not have: nothing to wait for
  while (now_s() < until) {
    dds_publication_matched_status_t st;
    if (dds_get_publication_matched_status(w, &st) == DDS_RETCODE_OK && st.current_count >= n) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

int64_t current_step(dds_entity_t status_reader, double until) {
  while (now_s() < until) {
    void* samples[1] = {nullptr};
    dds_sample_info_t info;
    if (dds_read(status_reader, samples, &info, 1, 1) > 0) {
      const int64_t k = info.valid_data ? static_cast<const ffsr_wire_RunStatus*>(samples[0])->step : -1;
      dds_return_loan(status_reader, samples, 1);
      if (info.valid_data) return k;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return -1;
}

}  // namespace

int main(int argc, char** argv) {
  auto a = parse(argc, argv);
  if (!a.count("run-id")) {
    std::fprintf(stderr, "usage: ffsr-rogue --run-id ID [--attack bad-commands|forge|follow] [--impersonate ID] ...\n");
    return 2;
  }
  auto get = [&](const char* k, const char* d) { return a.count(k) ? a[k] : std::string(d); };
  Rogue r;
  r.run_id = a["run-id"];
  r.impersonate = get("impersonate", "joint_pd");
  r.joints = std::stoul(get("joints", "3"));
  r.wheels = std::stoul(get("wheels", "3"));
  const std::string attack = get("attack", "bad-commands");
  const long count = std::stol(get("count", "5")), first = std::stol(get("first-step", "20"));
  const long rounds = std::stol(get("rounds", "1"));
  const double until = now_s() + std::stod(get("timeout", "60"));

  const std::string self = get("name", "rogue");
  // An informed attacker: it knows the run id, so it knows the run's discovery tag (docs/wire.md)
  // and joins the run's discovery, unless told to stay untagged (--untagged).
  if (!a.count("untagged")) {
    const char* given = std::getenv("CYCLONEDDS_URI");
    const std::string uri = std::string(given ? given : "") + (given ? "," : "") + "<Discovery><Tag>ffsr_" + r.run_id + "</Tag></Discovery>";
    setenv("CYCLONEDDS_URI", uri.c_str(), 1);
  }
  dds_qos_t* pq = dds_create_qos();
  dds_qset_userdata(pq, self.data(), self.size());
  if (a.count("secure-identity")) secure_qos(pq, get("keys", "."), a["secure-identity"]);
  r.participant = dds_create_participant(static_cast<dds_domainid_t>(std::stoi(get("domain", "0"))), pq, nullptr);
  dds_delete_qos(pq);
  if (r.participant < 0) {
    std::fprintf(stderr, "rogue: participant: %s\n", dds_strretcode(r.participant));
    return 1;
  }
  // It writes in the run's partition and in every controller's own (where each reads its
  // State: docs/interface.md), and reads in the run's.
  const std::string partition = "ffsr_run_" + r.run_id, controllers = partition + ".to.*";
  const char* parts[] = {partition.c_str(), controllers.c_str()};
  dds_qos_t* q = dds_create_qos();
  dds_qset_partition(q, 2, parts);
  r.publisher = dds_create_publisher(r.participant, q, nullptr);
  dds_qset_partition(q, 1, parts);
  r.subscriber = dds_create_subscriber(r.participant, q, nullptr);
  dds_delete_qos(q);

  if (attack == "writers") {  // which writers this participant may create
    const std::map<std::string, const dds_topic_descriptor_t*> descs = {
        {"ffsr_state", &ffsr_wire_State_desc},         {"ffsr_command", &ffsr_wire_Command_desc},
        {"ffsr_grant", &ffsr_wire_Grant_desc},         {"ffsr_status", &ffsr_wire_RunStatus_desc},
        {"ffsr_announce", &ffsr_wire_Announcement_desc}, {"ffsr_event", &ffsr_wire_Event_desc},
        {"ffsr_control", &ffsr_wire_ControlRequest_desc}, {"ffsr_control_reply", &ffsr_wire_ControlReply_desc}};
    std::string topics = get("topics", "ffsr_grant"), results;
    for (size_t at = 0; at <= topics.size();) {
      const size_t comma = std::min(topics.find(',', at), topics.size());
      const std::string topic = topics.substr(at, comma - at);
      at = comma + 1;
      auto d = descs.find(topic);
      if (d == descs.end()) {
        std::fprintf(stderr, "rogue: unknown topic %s\n", topic.c_str());
        return 2;
      }
      const dds_entity_t t = dds_create_topic(r.participant, d->second, topic.c_str(), nullptr, nullptr);
      const dds_entity_t w = t < 0 ? t : dds_create_writer(r.publisher, t, nullptr, nullptr);
      results += (results.empty() ? "" : ", ") + ("\"" + topic + "\": {\"rc\": " + std::to_string(w < 0 ? w : 0) +
                                                 ", \"result\": \"" + (w < 0 ? dds_strretcode(w) : "ok") + "\"}");
    }
    std::printf("{\"writers\": {%s}}\n", results.c_str());
    std::fflush(stdout);
    dds_delete(r.participant);
    return 0;
  }
  if (attack == "listen") {  // everything the run's processes write, counted per topic
    const std::pair<const dds_topic_descriptor_t*, const char*> topics[] = {
        {&ffsr_wire_State_desc, "ffsr_state"},     {&ffsr_wire_Command_desc, "ffsr_command"},
        {&ffsr_wire_Grant_desc, "ffsr_grant"},     {&ffsr_wire_RunStatus_desc, "ffsr_status"},
        {&ffsr_wire_Announcement_desc, "ffsr_announce"}, {&ffsr_wire_Event_desc, "ffsr_event"},
        {&ffsr_wire_ControlReply_desc, "ffsr_control_reply"}};
    std::vector<std::pair<dds_entity_t, std::string>> readers;
    for (const auto& [desc, topic] : topics) {
      const bool latched = std::string(topic) == "ffsr_announce" || std::string(topic) == "ffsr_status";
      readers.emplace_back(r.reader(desc, topic, latched), topic);
      if (readers.back().first < 0) {
        std::fprintf(stderr, "rogue: reader on %s: %s\n", topic, dds_strretcode(readers.back().first));
        return 1;
      }
    }
    signal(SIGTERM, [](int) { g_stop = 1; });
    signal(SIGINT, [](int) { g_stop = 1; });
    std::printf("listening\n");
    std::fflush(stdout);
    std::map<std::string, long> received;
    std::set<int64_t> state_steps;
    const double listen_until = now_s() + std::stod(get("listen-s", "60"));
    while (!g_stop && now_s() < listen_until) {
      for (const auto& [reader, topic] : readers) {
        void* samples[64] = {nullptr};
        dds_sample_info_t infos[64];
        const int n = dds_take(reader, samples, infos, 64, 64);
        for (int i = 0; i < n; ++i) {
          if (!infos[i].valid_data) continue;
          ++received[topic];
          const int64_t step = topic == "ffsr_state" ? static_cast<const ffsr_wire_State*>(samples[i])->header.step : -1;
          if (step >= 0) state_steps.insert(step);  // not the hellos: to show no step is missing once matched
        }
        if (n > 0) dds_return_loan(reader, samples, n);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    long total = 0;
    std::string counts;
    for (const auto& [topic, n] : received) {
      counts += (counts.empty() ? "" : ", ") + ("\"" + topic + "\": " + std::to_string(n));
      total += n;
    }
    const long long first = state_steps.empty() ? -1 : *state_steps.begin();
    const long long last = state_steps.empty() ? -1 : *state_steps.rbegin();
    std::printf("{\"received\": {%s}, \"total\": %ld, \"state_steps\": %zu, \"first_state_step\": %lld, "
                "\"last_state_step\": %lld}\n", counts.c_str(), total, state_steps.size(), first, last);
    std::fflush(stdout);
    dds_delete(r.participant);
    return 0;
  }

  const dds_entity_t states = r.reader(&ffsr_wire_State_desc, "ffsr_state", false);
  const dds_entity_t status = r.reader(&ffsr_wire_RunStatus_desc, "ffsr_status", true);
  const bool plain = attack == "bad-commands";  // the old rogue: a stranger under its own name
  const dds_entity_t commands = r.writer(&ffsr_wire_Command_desc, "ffsr_command", plain ? self : r.impersonate, false);
  int rc = 0;

  if (attack == "bad-commands" || attack == "follow") {
    if (attack == "follow") {  // ready once the plant and the orchestrator would get every command
      if (!matched(commands, std::stoul(get("command-readers", "2")), until)) {
        std::fprintf(stderr, "rogue: the run's command readers never matched\n");
        return 1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(std::stol(get("settle-ms", "1000"))));
      std::printf("ready\n");
      std::fflush(stdout);
    }
    long done = 0;
    while (done < count && now_s() < until) {
      void* samples[16] = {nullptr};
      dds_sample_info_t infos[16];
      const int n = dds_take(states, samples, infos, 16, 16);
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const int64_t k = static_cast<const ffsr_wire_State*>(samples[i])->header.step;
        if (k < (attack == "follow" ? 0 : first) || done >= count) continue;
        if (attack == "follow") {
          r.command(commands, r.run_id, r.impersonate, k, std::numeric_limits<double>::quiet_NaN());
        } else {
          r.command(commands, r.run_id, "rogue_stranger", k, 9.0);                                   // not a controller
          r.command(commands, "some_other_run", r.impersonate, k, 9.0);                               // another run's
          r.command(commands, r.run_id, r.impersonate, k >= 3 ? k - 3 : -2, 9.0);                     // stale (-1 is a hello)
          r.command(commands, r.run_id, "rogue_stranger", k, std::numeric_limits<double>::infinity());  // non-finite
        }
        ++done;
      }
      if (n > 0) dds_return_loan(states, samples, n);
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    rc = done == count ? 0 : 1;
  } else if (attack == "forge") {
    const dds_entity_t grants = r.writer(&ffsr_wire_Grant_desc, "ffsr_grant", "orchestrator", false);
    const dds_entity_t forged_status = r.writer(&ffsr_wire_RunStatus_desc, "ffsr_status", "orchestrator", true);
    const dds_entity_t plant_states = r.writer(&ffsr_wire_State_desc, "ffsr_state", "plant", false);
    const dds_entity_t stranger_states = r.writer(&ffsr_wire_State_desc, "ffsr_state", "rogue_plant", false);
    const dds_entity_t control = r.writer(&ffsr_wire_ControlRequest_desc, "ffsr_control", "ctl_1", false);
    // The readers of a pd_reach run: State: orchestrator and two controllers; Grant: the plant
    // and the orchestrator; RunStatus: plant, two controllers, launcher, orchestrator; Command:
    // plant and orchestrator; ControlRequest: the orchestrator.
    const bool ok = matched(plant_states, std::stoul(get("state-readers", "3")), until) &&
                    matched(stranger_states, std::stoul(get("state-readers", "3")), until) &&
                    matched(grants, std::stoul(get("grant-readers", "2")), until) &&
                    matched(forged_status, std::stoul(get("status-readers", "5")), until) &&
                    matched(commands, std::stoul(get("command-readers", "2")), until) &&
                    matched(control, 1, until);
    if (!ok) {
      std::fprintf(stderr, "rogue: the run's readers never matched\n");
      return 1;
    }
    // Each reader sees a match on its own: give theirs time, so that none misses a sample.
    std::this_thread::sleep_for(std::chrono::milliseconds(std::stol(get("settle-ms", "1000"))));
    const int64_t k = std::max<int64_t>(0, current_step(status, until));
    for (long round = 0; round < rounds; ++round) {
      ffsr_wire_ChannelSource zero[2] = {{s("joints"), ffsr_wire_SOURCE_ZERO, s("")}, {s("wheels"), ffsr_wire_SOURCE_ZERO, s("")}};
      ffsr_wire_Grant g{};
      g.header = r.header(r.run_id, r.orchestrator, k);
      g.revision = 9;  // later than any the orchestrator sent: it would replace the real grant
      g.sources = dds_sequence_ffsr_wire_ChannelSource{2, 2, zero, false};
      g.next_phase = s("reach");
      r.write(grants, &g, "ffsr_grant");  // every source zero

      ffsr_wire_Grant stop{};
      stop.header = r.header(r.run_id, r.orchestrator, k);
      stop.next_phase = s("");
      stop.stop = true;
      r.write(grants, &stop, "ffsr_grant");  // stop

      ffsr_wire_Grant start{};
      start.header = r.header(r.run_id, r.orchestrator, -1);
      start.next_phase = s("reach");
      r.write(grants, &start, "ffsr_grant");  // a start grant

      ffsr_wire_RunStatus ended{};
      ended.run_id = s(r.run_id);
      ended.step = k;
      ended.phase = s("reach");
      ended.mode = s("ended");
      ended.end_reason = s("completed");
      r.write(forged_status, &ended, "ffsr_status");

      r.state(stranger_states, r.stranger, k + 1);  // any writer id
      r.state(plant_states, r.plant, k + 1);        // the plant's, one step ahead

      r.command(commands, r.run_id, r.impersonate, k, 0.5);  // valid values
      r.command(commands, r.run_id, r.impersonate, k, std::numeric_limits<double>::quiet_NaN());

      const std::string request_id = "rogue_" + std::to_string(round);
      ffsr_wire_ControlRequest req{};
      req.run_id = s(r.run_id);
      req.request_id = s(request_id);
      req.verb = s("stop");
      req.token = s("");
      r.write(control, &req, "ffsr_control");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // reliable: let it all arrive
  } else {
    std::fprintf(stderr, "rogue: unknown --attack %s\n", attack.c_str());
    return 2;
  }

  dds_guid_t guid;
  dds_get_guid(r.participant, &guid);
  char hex[33];
  for (int i = 0; i < 16; ++i) std::snprintf(hex + 2 * i, 3, "%02x", guid.v[i]);
  long total = 0;
  std::string topics;
  for (const auto& [topic, n] : r.sent) {
    topics += (topics.empty() ? "" : ", ") + ("\"" + topic + "\": " + std::to_string(n));
    total += n;
  }
  std::printf("{\"participant_guid\": \"%s\", \"sent\": {%s}, \"total\": %ld}\n", hex, topics.c_str(), total);
  std::fflush(stdout);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  dds_delete(r.participant);
  return rc;
}

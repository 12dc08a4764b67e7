// The middleware layer: the only code that touches Cyclone DDS. Everything above it
// works with the plain message structs below; the topics, QoS and partitions are fixed
// here so that every process agrees on them (docs/interface.md lists them).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "ffsr/plant_state.hpp"

namespace ffsr::wire {

struct Header {
  std::string run_id;
  uint32_t epoch = 0;
  int64_t step = 0;
  int64_t t_ns = 0;
  std::string writer_id;
};

struct ChannelAssignment {
  std::string channel;
  std::string active;                 // controller id, or "$hold" / "$zero" after a fault
  std::vector<std::string> shadows;
  bool operator==(const ChannelAssignment& o) const {
    return channel == o.channel && active == o.active && shadows == o.shadows;
  }
};
using Assignment = std::vector<ChannelAssignment>;

struct StateMsg {
  Header header;
  std::string phase;
  Assignment assignment;
  uint32_t applied_grant_revision = 0;  // of Grant{k-1}, the one the plant applied over step k-1
  PlantSnapshot plant;
  /// The sample as it arrived, serialized (as state_cdr() describes): set by Reader<StateMsg>::take,
  /// null for a State made in this process. Shared: copies of the message do not copy it.
  std::shared_ptr<const std::string> cdr;
};

struct ChannelCommand {
  std::string channel;
  std::vector<double> values;
};

struct CommandMsg {
  Header header;
  std::vector<ChannelCommand> channels;
  std::vector<std::pair<std::string, double>> diagnostics;  // "name {unit}" -> value
  int64_t compute_ns = 0;
};

enum class SourceKind { Controller = 0, Hold = 1, Zero = 2 };
struct ChannelSource {
  std::string channel;
  SourceKind kind = SourceKind::Controller;
  std::string controller;
  bool operator==(const ChannelSource& o) const { return channel == o.channel && kind == o.kind && controller == o.controller; }
  bool operator!=(const ChannelSource& o) const { return !(*this == o); }
};

/// A participant id and the DDS participant pinned to it (see Domain).
struct Pin {
  std::string participant_id;
  std::string participant_guid;
  bool operator==(const Pin& o) const { return participant_id == o.participant_id && participant_guid == o.participant_guid; }
};

struct GrantMsg {
  Header header;
  uint32_t revision = 0;
  std::vector<ChannelSource> sources;
  std::string next_phase;
  Assignment next_assignment;
  bool stop = false;
  std::vector<Pin> roster;  // the orchestrator's pins, when they changed (the start grant has them all)
  /// What the plant does at step k+1's boundary (the orchestrator owns the phases; the plant
  /// knows no phase): kArmLatch.
  std::vector<std::string> next_actions;
};
/// A Grant action: make the rigid connection to the target if the latch envelope holds.
inline constexpr const char* kArmLatch = "arm_latch";

struct AnnouncementMsg {
  std::string participant_id;
  std::string run_id;
  std::string role;
  std::string controller_type;
  std::vector<std::string> channels;
  bool ready = false;
  std::vector<std::string> state_readers;
  std::vector<std::string> command_writers;
  int32_t pid = 0;
  std::string host;
};

struct EventMsg {
  Header header;
  std::string kind;
  std::string json;
};

struct ControlRequestMsg {
  std::string run_id;
  std::string request_id;
  std::string verb;
  std::vector<std::string> args;
  std::string token;  // the run's control token
};

struct ControlReplyMsg {
  std::string run_id;
  std::string request_id;
  bool ok = false;
  std::string message;
};

struct RunStatusMsg {
  std::string run_id;
  int64_t step = 0;
  double sim_time_s = 0;
  double wall_time_s = 0;
  std::string phase;
  std::string mode;
  std::string end_reason;
  Assignment assignment;
  std::string guard;  // e.g. "-> capture: tip 0.1200 m from the grapple point (needs < 0.002 m)"
};

/// Reliability of a reader: step traffic is reliable; an observer may ask for
/// best-effort so that it can never back-pressure the loop.
enum class Delivery { Reliable, BestEffort };

/// Who wrote a sample, as DDS discovery reports it, whatever the sample says of itself.
struct Sender {
  std::string participant_guid;  // 32 hex digits
  std::string writer_guid;
  std::string claimed_id;        // the writer's USER_DATA: anyone can put anything there
  std::string participant_name;  // its participant's USER_DATA (ours: the participant id)
  std::string host;              // the host name its participant advertises ("" if none)
  int32_t pid = 0;               // the process id it advertises (0 if none)
  /// "ID (participant GUID on HOST, pid PID)", for messages.
  const std::string& name() const { return participant_name.empty() ? claimed_id : participant_name; }
  std::string describe() const;
};

/// Every sample rejected from one participant (one sender), from its first on.
struct RejectedSender {
  Sender sender;  // as first rejected
  long samples = 0;
  std::map<std::string, long> by_topic;
  std::string first_reason;
};

/// DDS Security (`--secure DIR`, docs/deployment.md "Security"): the files `ffsr keys init DIR`
/// makes for one identity (a participant id, or `launcher`, `ctl`, `observer`), as paths.
struct SecurityFiles {
  std::string identity_ca;           // the CA's certificate (it signs identities and documents)
  std::string identity_certificate;  // this identity's certificate, subject C=NL,O=ffsr,CN=IDENTITY
  std::string private_key;           // its EC P-256 key (mode 0600)
  std::string governance;            // signed (S/MIME) governance: authentication, encryption
  std::string permissions_ca;
  std::string permissions;           // signed permissions: which identity may write and read which topic
};
SecurityFiles security_files(const std::string& keys_dir, const std::string& identity);

/// Every Domain this process makes from now on authenticates as `identity` with the files of
/// `keys_dir`, and talks only to participants whose certificates the same CA signed. Throws a
/// one-line std::runtime_error naming the first missing or unreadable file.
void use_security(const std::string& keys_dir, const std::string& identity);
/// The (absolute) keys folder use_security() set, "" for a plain run.
const std::string& security_dir();

/// Who a participant discovers (a scenario's runtime.discovery): only the participants of its
/// own run (Run: Cyclone's Discovery/Tag set to discovery_tag(run id), so that runs side by
/// side on one domain never exchange discovery data) or every participant of the domain
/// (Domain: what a DDS tool of another vendor needs to see the run).
enum class Discovery { Run, Domain };
Discovery discovery_from_name(const std::string& name);  // "run" or "domain"
/// The Cyclone DDS discovery tag of a run, "ffsr_" + run id. A tool joins a run with
/// CYCLONEDDS_URI="file://...localhost.xml,<Discovery><Tag>ffsr_RUN_ID</Tag></Discovery>".
/// It isolates, it does not protect: anyone who knows the run id can join (see --secure).
std::string discovery_tag(const std::string& run_id);

/// One DDS participant per process, joined to the run's partition. Its id is written
/// into every endpoint's user data, so writers can tell which participants they reach.
///
/// Senders are pinned: each participant id belongs to one DDS participant (its GUID), and a
/// reader of this domain accepts a sample that names an id (a header's writer_id, an
/// announcement's participant_id; RunStatus and ControlReply always name the orchestrator) only
/// from the publication of the participant pinned to it. An id is pinned to the first
/// participant that claims it with both its endpoints' USER_DATA and the sample, unless
/// trust_first_only() narrows that, and then only by pin() (the orchestrator's roster). Every
/// other sample is rejected before the caller sees it, counted per sender and logged once per
/// sender. ControlRequest is open to anyone: the orchestrator checks its token.
class Domain {
 public:
  /// `liveliness_lease_s`: every writer of this participant offers liveliness with this lease,
  /// asserted by a thread of this Domain every quarter lease, so that a reader anywhere learns
  /// within about that time that the process has died or stopped (see on_liveliness).
  /// A participant index that cannot be had (every index up to the configuration's
  /// MaxAutoParticipantIndex taken on this host and domain) throws a one-line error saying so.
  Domain(int domain_id, const std::string& run_id, const std::string& participant_id, double liveliness_lease_s = 0.5,
         Discovery discovery = Discovery::Run);
  ~Domain();
  Domain(const Domain&) = delete;
  Domain& operator=(const Domain&) = delete;

  const std::string& run_id() const { return run_id_; }
  const std::string& participant_id() const { return participant_id_; }
  /// This process's participant GUID.
  const std::string& guid() const { return guid_; }

  /// Only these ids are pinned to their first claimant; any other id only by pin(). Before
  /// that, such an id's hellos (Commands for step -1 with no channels) still pass, so that a
  /// start barrier can see them; nothing else does.
  void trust_first_only(const std::vector<std::string>& ids);
  /// Pins `id` to a participant (from the orchestrator's roster). False, and logged, if it is
  /// pinned to another one already.
  bool pin(const std::string& id, const std::string& participant_guid);
  /// Every pin so far, by id.
  std::vector<Pin> pins() const;
  /// The participant GUID pinned to `id` ("" if none).
  std::string pinned_guid(const std::string& id) const;

  /// Counts a rejected sample (the layer's own, and the callers' protocol rejections) and logs
  /// the first one of each sender. True for a sender's first.
  bool reject(const Sender& sender, const std::string& topic, const std::string& reason);
  /// Every sender rejected so far.
  std::vector<RejectedSender> rejections() const;
  /// The senders rejected for the first time since the last call.
  std::vector<RejectedSender> new_rejected_senders();

  /// Called (on a middleware thread) when a writer of a pinned participant that one of this
  /// domain's readers matches loses its liveliness (its lease expired: the process died or is
  /// stopped), leaves while alive (`alive` false), or regains it (`alive` true). The same
  /// change may be reported once per reader that matches one of its writers.
  using LivelinessCallback = std::function<void(const std::string& participant_id, bool alive, const Sender& writer)>;
  void on_liveliness(LivelinessCallback callback);
  double liveliness_lease_s() const { return liveliness_lease_s_; }

  int32_t participant_handle() const { return participant_; }
  /// The run's publisher and subscriber (partition ffsr_run_<run id>); with `to`, those of the
  /// run's partition for one participant, ffsr_run_<run id>.to.<to> (made on first use): what
  /// the plant sends one controller only (its State while it takes part; docs/interface.md).
  int32_t publisher_handle(const std::string& to = {});
  int32_t subscriber_handle(const std::string& to = {});
  /// The partition name of the run's traffic (`to` empty) or of one participant's.
  std::string partition(const std::string& to = {}) const;

  struct Impl;  // pins and rejections, shared by the readers (wire.cpp)
  Impl& impl() { return *impl_; }

 private:
  std::string run_id_, participant_id_, guid_;
  double liveliness_lease_s_ = 0.5;
  int32_t participant_ = 0, publisher_ = 0, subscriber_ = 0;
  std::map<std::string, std::pair<int32_t, int32_t>> to_;  // `to` -> its publisher, subscriber (made on first use)
  std::unique_ptr<Impl> impl_;
};

/// A writer of one message type on its fixed topic with its fixed QoS, in the run's partition
/// or (`to`) in one participant's (Domain::partition).
template <class Msg>
class Writer {
 public:
  explicit Writer(Domain& domain, const std::string& to = {});
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  void write(const Msg& msg);
  /// Participant ids of the readers this writer has matched.
  std::vector<std::string> matched_reader_ids() const;

 private:
  struct Kept;  // the arrays a write's C sample points into, reused (wire.cpp)
  Domain& domain_;
  int32_t writer_ = 0;
  std::unique_ptr<Kept> kept_;
};

/// A reader of one message type. The listener (if set) runs on a middleware thread
/// whenever data arrives; it should take() promptly.
template <class Msg>
class Reader {
 public:
  /// In the run's partition, or (`to`) in this participant's own (Domain::partition).
  explicit Reader(Domain& domain, Delivery delivery = Delivery::Reliable, const std::string& to = {});
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  void on_data(std::function<void()> callback);
  /// Everything received so far from pinned senders (Domain), oldest first, removed from the
  /// reader; with `senders`, who sent each.
  std::vector<Msg> take(std::vector<Sender>* senders = nullptr);
  /// The same into out[0..n), returning n: out's messages are overwritten whole, keeping their
  /// strings' and vectors' storage, and out never shrinks, so a caller that keeps `out` from
  /// call to call takes without allocating once warm (but for a State's `cdr`).
  size_t take_into(std::vector<Msg>& out, std::vector<Sender>* senders = nullptr);
  /// Participant ids of the writers this reader has matched.
  std::vector<std::string> matched_writer_ids() const;

 private:
  struct Publications;  // the matched publications' senders, and which one each id uses here
  struct Sample;        // the C sample every sample is read into, reused (wire.cpp)
  void install_listener();
  Domain& domain_;
  int32_t reader_ = 0;
  std::function<void()> callback_;
  std::unique_ptr<Publications> publications_;
  std::unique_ptr<Sample> sample_;
};

/// Topic names (docs/interface.md).
template <class Msg>
const char* topic_name();

/// The IDL of the wire interface (idl/ffsr.idl, embedded at build time): run.mcap's `omgidl`
/// schema for its CDR channels.
const char* idl_text();
/// The schema name of State in that IDL, as an omgidl reader resolves it.
inline constexpr const char* kStateIdlName = "ffsr_wire::State";

/// A State sample serialized exactly as the plant's writer puts it on the wire: the 4-byte
/// encapsulation header (CDR_LE: 00 01, then the options, whose last byte is the count of
/// padding bytes at the end) and the little-endian XCDR1 body that Cyclone DDS's own serializer
/// (dds_stream_write_sample) makes from the idlc type, padded to 4 bytes. Needs no Domain: a run in one
/// process records its States with it. It equals the bytes a DDS reader receives: tests/integration/test_mcap.py compares a
/// run in one process (which records state_cdr) with the same run over DDS (which records
/// StateMsg::cdr) byte by byte.
std::string state_cdr(const StateMsg& state);
/// The localhost-only configuration the project ships, used when CYCLONEDDS_URI is unset.
std::string default_dds_config_path();

}  // namespace ffsr::wire

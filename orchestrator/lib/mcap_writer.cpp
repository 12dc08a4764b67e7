#include "ffsr/mcap_writer.hpp"

#include <stdexcept>

namespace ffsr {
namespace {

// MCAP record opcodes (spec, format version 0).
constexpr uint8_t kHeader = 0x01, kFooter = 0x02, kSchema = 0x03, kChannel = 0x04, kMessage = 0x05,
                  kStatistics = 0x0B, kSummaryOffset = 0x0E, kDataEnd = 0x0F;
constexpr char kMagic[8] = {'\x89', 'M', 'C', 'A', 'P', '0', '\r', '\n'};

// Little-endian fields.
void put(std::string& out, uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void u8(std::string& out, uint8_t v) { put(out, v, 1); }
void u16(std::string& out, uint16_t v) { put(out, v, 2); }
void u32(std::string& out, uint32_t v) { put(out, v, 4); }
void u64(std::string& out, uint64_t v) { put(out, v, 8); }
void str(std::string& out, const std::string& s) {  // String and Bytes: uint32 length prefix
  u32(out, static_cast<uint32_t>(s.size()));
  out += s;
}

}  // namespace

McapWriter::McapWriter(const std::string& path, const std::string& profile, const std::string& library) : file_(path) {
  if (file_.failed()) throw std::runtime_error(file_.error());
  file_.append(std::string_view(kMagic, sizeof kMagic));
  offset_ = sizeof kMagic;
  std::string body;
  str(body, profile);
  str(body, library);
  record(kHeader, body);
}

McapWriter::~McapWriter() { close(); }

void McapWriter::record(uint8_t opcode, const std::string& body) {
  std::string r;
  r.reserve(9 + body.size());
  u8(r, opcode);
  u64(r, body.size());
  r += body;
  file_.append(r);  // one row: a reader never finds half a record
  offset_ += r.size();
}

std::string McapWriter::schema_body(const Schema& s) const {
  std::string b;
  u16(b, s.id);
  str(b, s.name);
  str(b, s.encoding);
  str(b, s.data);
  return b;
}

std::string McapWriter::channel_body(const Channel& c) const {
  std::string b, map;
  u16(b, c.id);
  u16(b, c.schema_id);
  str(b, c.topic);
  str(b, c.message_encoding);
  for (const auto& [k, v] : c.metadata) {
    str(map, k);
    str(map, v);
  }
  str(b, map);  // Map<String, String>: uint32 byte length, then the entries
  return b;
}

uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding, const std::string& data) {
  Schema s{static_cast<uint16_t>(schemas_.size() + 1), name, encoding, data};  // id 0 means "no schema"
  record(kSchema, schema_body(s));
  schemas_.push_back(s);
  return s.id;
}

uint16_t McapWriter::add_channel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                                 const std::map<std::string, std::string>& metadata) {
  Channel c{static_cast<uint16_t>(channels_.size()), schema_id, topic, message_encoding, metadata};
  record(kChannel, channel_body(c));
  channels_.push_back(c);
  return c.id;
}

void McapWriter::message(uint16_t channel_id, uint64_t log_time_ns, uint64_t publish_time_ns, const std::string& data) {
  if (closed_) return;
  uint64_t& count = channel_count_[channel_id];
  std::string b;
  u16(b, channel_id);
  u32(b, static_cast<uint32_t>(count++));
  u64(b, log_time_ns);
  u64(b, publish_time_ns);
  b += data;  // the rest of the record
  record(kMessage, b);
  if (message_count_ == 0 || log_time_ns < first_time_) first_time_ = log_time_ns;
  if (log_time_ns > last_time_) last_time_ = log_time_ns;
  ++message_count_;
}

void McapWriter::flush() { file_.flush(); }

void McapWriter::close() {
  if (closed_) return;
  closed_ = true;
  std::string end;
  u32(end, 0);  // data section CRC: not computed
  record(kDataEnd, end);

  // Summary: a copy of every schema and channel, then the statistics; each group indexed by a
  // Summary Offset record.
  const uint64_t summary_start = offset_;
  struct Group {
    uint8_t opcode;
    uint64_t start, length;
  };
  std::vector<Group> groups;
  uint64_t start = offset_;
  for (const auto& s : schemas_) record(kSchema, schema_body(s));
  if (!schemas_.empty()) groups.push_back({kSchema, start, offset_ - start});
  start = offset_;
  for (const auto& c : channels_) record(kChannel, channel_body(c));
  if (!channels_.empty()) groups.push_back({kChannel, start, offset_ - start});
  start = offset_;
  std::string st, counts;
  u64(st, message_count_);
  u16(st, static_cast<uint16_t>(schemas_.size()));
  u32(st, static_cast<uint32_t>(channels_.size()));
  u32(st, 0);  // attachments
  u32(st, 0);  // metadata
  u32(st, 0);  // chunks
  u64(st, first_time_);
  u64(st, last_time_);
  for (const auto& [id, n] : channel_count_) {
    u16(counts, id);
    u64(counts, n);
  }
  str(st, counts);  // Map<uint16, uint64>
  record(kStatistics, st);
  groups.push_back({kStatistics, start, offset_ - start});

  const uint64_t offsets_start = offset_;
  for (const auto& g : groups) {
    std::string b;
    u8(b, g.opcode);
    u64(b, g.start);
    u64(b, g.length);
    record(kSummaryOffset, b);
  }
  std::string footer;
  u64(footer, summary_start);
  u64(footer, offsets_start);
  u32(footer, 0);  // summary CRC: not computed
  record(kFooter, footer);
  file_.append(std::string_view(kMagic, sizeof kMagic));
  file_.close();
}

}  // namespace ffsr

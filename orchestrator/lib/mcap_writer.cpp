#include "ffsr/mcap_writer.hpp"

#include <zstd.h>

#include <algorithm>
#include <array>
#include <stdexcept>

namespace ffsr {
namespace {

// MCAP record opcodes (spec, format version 0).
constexpr uint8_t kHeader = 0x01, kFooter = 0x02, kSchema = 0x03, kChannel = 0x04, kMessage = 0x05,
                  kChunk = 0x06, kMessageIndex = 0x07, kChunkIndex = 0x08, kStatistics = 0x0B,
                  kSummaryOffset = 0x0E, kDataEnd = 0x0F;
constexpr const char* kCompression = "zstd";
// zstd's fastest regular level (1; its default, 3, compresses a little better at about twice
// the recorder thread's time: docs/performance.md).
constexpr int kZstdLevel = 1;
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

std::string framed(uint8_t opcode, const std::string& body) {
  std::string r;
  r.reserve(9 + body.size());
  u8(r, opcode);
  u64(r, body.size());
  return r += body;
}

// CRC-32 (ISO-HDLC, as zlib and the spec have it), continued from `crc`; eight bytes a step
// (slicing-by-8), as it runs over every message's bytes on the recorder thread.
uint32_t crc32(uint32_t crc, const char* data, size_t size) {
  static const auto t = [] {
    std::array<std::array<uint32_t, 256>, 8> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[0][i] = c;
    }
    for (uint32_t i = 0; i < 256; ++i)
      for (int s = 1; s < 8; ++s) t[s][i] = (t[s - 1][i] >> 8) ^ t[0][t[s - 1][i] & 0xff];
    return t;
  }();
  const auto* p = reinterpret_cast<const unsigned char*>(data);
  auto word = [&](int at) {
    return uint32_t{p[at]} | uint32_t{p[at + 1]} << 8 | uint32_t{p[at + 2]} << 16 | uint32_t{p[at + 3]} << 24;
  };
  crc = ~crc;
  for (; size >= 8; p += 8, size -= 8) {
    const uint32_t lo = crc ^ word(0), hi = word(4);
    crc = t[7][lo & 0xff] ^ t[6][(lo >> 8) & 0xff] ^ t[5][(lo >> 16) & 0xff] ^ t[4][lo >> 24] ^ t[3][hi & 0xff] ^
          t[2][(hi >> 8) & 0xff] ^ t[1][(hi >> 16) & 0xff] ^ t[0][hi >> 24];
  }
  for (; size > 0; ++p, --size) crc = t[0][(crc ^ *p) & 0xff] ^ (crc >> 8);
  return ~crc;
}
uint32_t crc32(uint32_t crc, const std::string& bytes) { return crc32(crc, bytes.data(), bytes.size()); }

}  // namespace

McapWriter::McapWriter(const std::string& path, const std::string& profile, const std::string& library) : file_(path) {
  if (file_.failed()) throw std::runtime_error(file_.error());
  zstd_ = ZSTD_createCCtx();
  if (!zstd_) throw std::runtime_error("cannot start zstd for " + path);
  emit(std::string(kMagic, sizeof kMagic));
  std::string body;
  str(body, profile);
  str(body, library);
  record(kHeader, body);
}

McapWriter::~McapWriter() {
  close();
  ZSTD_freeCCtx(zstd_);
}

void McapWriter::emit(const std::string& row) {
  file_.append(row);  // one row: a reader never finds half a record
  offset_ += row.size();
  crc_ = crc32(crc_, row);
}

void McapWriter::record(uint8_t opcode, const std::string& body) { emit(framed(opcode, body)); }

// The chunk, then its message indexes, in one row: a file cut at a row boundary never has a
// chunk without them.
void McapWriter::write_chunk() {
  if (chunk_.records.empty()) return;
  const std::string& raw = chunk_.records;
  packed_.resize(std::max(packed_.size(), ZSTD_compressBound(raw.size())));  // kept: no page faults per chunk
  size_t n = ZSTD_compressCCtx(zstd_, packed_.data(), packed_.size(), raw.data(), raw.size(), kZstdLevel);
  std::string compression = kCompression;
  const char* records = packed_.data();
  if (ZSTD_isError(n)) {  // never seen (the bound is always enough), and still a valid chunk
    records = raw.data();
    n = raw.size();
    compression.clear();
  }
  std::string body;
  u64(body, chunk_.start_time);
  u64(body, chunk_.end_time);
  u64(body, raw.size());
  u32(body, crc32(0, raw));
  str(body, compression);
  u64(body, n);  // records: Bytes with a uint64 length, unlike elsewhere
  body.append(records, n);
  std::string row = framed(kChunk, body);
  const uint64_t chunk_length = row.size();
  std::string index_offsets;
  for (const auto& [id, entries] : chunk_.index) {
    u16(index_offsets, id);
    u64(index_offsets, offset_ + row.size());
    std::string b;
    u16(b, id);
    str(b, entries);  // Array<Tuple<Timestamp, uint64>>: uint32 byte length, then the pairs
    row += framed(kMessageIndex, b);
  }
  std::string ci;
  u64(ci, chunk_.start_time);
  u64(ci, chunk_.end_time);
  u64(ci, offset_);
  u64(ci, chunk_length);
  str(ci, index_offsets);  // Map<uint16, uint64>
  u64(ci, row.size() - chunk_length);
  str(ci, compression);
  u64(ci, n);
  u64(ci, raw.size());
  chunk_indexes_.push_back(ci);
  emit(row);
  chunk_.records.clear();  // its capacity stays
  chunk_.index.clear();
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
  if (closed_ || file_.failed()) return;  // a failed file takes no more rows: nothing to compress for it
  uint64_t& count = channel_count_[channel_id];
  if (chunk_.records.empty()) {
    chunk_.opened = std::chrono::steady_clock::now();
    chunk_.start_time = chunk_.end_time = log_time_ns;
  }
  std::string& index = chunk_.index[channel_id];
  u64(index, log_time_ns);
  u64(index, chunk_.records.size());
  // Framed in place, as framed(kMessage, body) would: the opcode, the body's length, the body
  // (channel, sequence, the two times, then the data), with no temporary copy of the data.
  std::string& r = chunk_.records;
  u8(r, kMessage);
  u64(r, 2 + 4 + 8 + 8 + data.size());
  u16(r, channel_id);
  u32(r, static_cast<uint32_t>(count++));
  u64(r, log_time_ns);
  u64(r, publish_time_ns);
  r += data;
  chunk_.start_time = std::min(chunk_.start_time, log_time_ns);
  chunk_.end_time = std::max(chunk_.end_time, log_time_ns);
  if (message_count_ == 0 || log_time_ns < first_time_) first_time_ = log_time_ns;
  if (log_time_ns > last_time_) last_time_ = log_time_ns;
  ++message_count_;
  if (chunk_.records.size() >= kChunkBytes) write_chunk();
}

void McapWriter::flush() {
  if (!closed_ && !chunk_.records.empty() &&
      std::chrono::steady_clock::now() - chunk_.opened >= std::chrono::duration<double>(kChunkSeconds))
    write_chunk();
  file_.flush();
}

void McapWriter::close() {
  if (closed_) return;
  closed_ = true;
  write_chunk();
  std::string end;
  u32(end, crc_);  // of every byte before this record
  record(kDataEnd, end);

  // Summary: a copy of every schema and channel, the chunk indexes, then the statistics; each
  // group indexed by a Summary Offset record.
  const uint64_t summary_start = offset_;
  crc_ = 0;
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
  for (const auto& ci : chunk_indexes_) record(kChunkIndex, ci);
  if (!chunk_indexes_.empty()) groups.push_back({kChunkIndex, start, offset_ - start});
  start = offset_;
  std::string st, counts;
  u64(st, message_count_);
  u16(st, static_cast<uint16_t>(schemas_.size()));
  u32(st, static_cast<uint32_t>(channels_.size()));
  u32(st, 0);  // attachments
  u32(st, 0);  // metadata
  u32(st, static_cast<uint32_t>(chunk_indexes_.size()));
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
  // The summary CRC runs from the summary's start through the footer's fields before it.
  const std::string head = framed(kFooter, footer + std::string(4, '\0'));
  u32(footer, crc32(crc_, head.substr(0, head.size() - 4)));
  record(kFooter, footer);
  emit(std::string(kMagic, sizeof kMagic));
  file_.close();
}

}  // namespace ffsr

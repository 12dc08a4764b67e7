// A minimal MCAP writer (https://mcap.dev/spec, format version 0): the run's log in the
// robotics log format that Foxglove, PlotJuggler and the `mcap` tools open directly.
//
// Messages go into zstd-compressed Chunk records of at most kChunkBytes (1 MiB) of uncompressed
// records, each chunk followed by its Message Index records (one per channel in it); schemas and
// channels stay outside the chunks, written when they are added, so that they precede every
// chunk that uses them. close() writes the open chunk, DataEnd, and a summary section (schemas,
// channels, one Chunk Index per chunk, statistics) with the summary offsets: an indexed reader
// (Foxglove seeking in a long run) finds any time range without scanning the file.
//
// A chunk and its message indexes reach the file as one row (RowFile), so a file cut short by a
// crash or a full disk holds every chunk up to the cut, readable by a streaming reader. Messages
// of the open chunk are in memory only: a kill loses them from run.mcap (state.csv and the other
// files keep them). flush() therefore also writes a chunk once it has been open for
// kChunkSeconds (1 s) of wall time, which bounds that loss to about the last second (plus the
// caller's flush period).
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "ffsr/results_io.hpp"

struct ZSTD_CCtx_s;

namespace ffsr {

class McapWriter {
 public:
  static constexpr size_t kChunkBytes = 1 << 20;  // uncompressed records a chunk holds at most
  static constexpr double kChunkSeconds = 1.0;    // the longest a chunk stays open (wall time)

  /// Opens `path` and writes the magic and the Header record; throws std::runtime_error naming
  /// the file and the cause if it cannot be created.
  McapWriter(const std::string& path, const std::string& profile, const std::string& library);
  ~McapWriter();
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  /// Returns the schema id (>= 1).
  uint16_t add_schema(const std::string& name, const std::string& encoding, const std::string& data);
  /// Returns the channel id.
  uint16_t add_channel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                       const std::map<std::string, std::string>& metadata = {});
  /// log_time and publish_time in ns; here both are the simulated time of the step.
  void message(uint16_t channel_id, uint64_t log_time_ns, uint64_t publish_time_ns, const std::string& data);
  /// Writes the open chunk if it has been open for kChunkSeconds, then hands the file every
  /// whole record.
  void flush();
  /// Writes the open chunk, DataEnd, the summary section and the footer, and closes the file.
  /// Idempotent.
  void close();
  /// The file, for its write errors.
  const RowFile& file() const { return file_; }

 private:
  struct Schema {
    uint16_t id;
    std::string name, encoding, data;
  };
  struct Channel {
    uint16_t id, schema_id;
    std::string topic, message_encoding;
    std::map<std::string, std::string> metadata;
  };
  // The messages since the last chunk was written, framed, and their index.
  struct OpenChunk {
    std::string records;
    std::map<uint16_t, std::string> index;  // per channel: (log time, offset in records) pairs
    uint64_t start_time = 0, end_time = 0;
    std::chrono::steady_clock::time_point opened;
  };
  void emit(const std::string& row);
  void record(uint8_t opcode, const std::string& body);
  void write_chunk();
  std::string schema_body(const Schema& s) const;
  std::string channel_body(const Channel& c) const;

  RowFile file_;
  bool closed_ = false;
  uint64_t offset_ = 0;
  uint32_t crc_ = 0;  // of the bytes emitted since the last reset (data section, then summary)
  ZSTD_CCtx_s* zstd_ = nullptr;
  OpenChunk chunk_;
  std::string packed_;  // the compressed chunk
  std::vector<std::string> chunk_indexes_;  // Chunk Index bodies, for the summary
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  std::map<uint16_t, uint64_t> channel_count_;  // messages per channel, also the next sequence number
  uint64_t message_count_ = 0, first_time_ = 0, last_time_ = 0;
};

}  // namespace ffsr

// A minimal MCAP writer (https://mcap.dev/spec, format version 0): the run's log in the
// robotics log format that Foxglove, PlotJuggler and the `mcap` tools open directly.
//
// Records are written unchunked, in arrival order; close() adds a summary section (schemas,
// channels, statistics) with the summary offsets, so indexed readers can list the file's
// contents without scanning it. Records reach the file whole (RowFile), so a file cut short by
// a crash or a full disk holds every record up to the cut, readable by a streaming reader.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "ffsr/results_io.hpp"

namespace ffsr {

class McapWriter {
 public:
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
  void flush();
  /// Writes DataEnd, the summary section and the footer, and closes the file. Idempotent.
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
  void record(uint8_t opcode, const std::string& body);
  std::string schema_body(const Schema& s) const;
  std::string channel_body(const Channel& c) const;

  RowFile file_;
  bool closed_ = false;
  uint64_t offset_ = 0;
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  std::map<uint16_t, uint64_t> channel_count_;  // messages per channel, also the next sequence number
  uint64_t message_count_ = 0, first_time_ = 0, last_time_ = 0;
};

}  // namespace ffsr

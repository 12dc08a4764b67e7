// How the files of a results folder reach the disk, so that nothing a reader finds is half
// written: rows (a CSV row, a JSON line, an MCAP record) go out whole, a failed write is cut
// back to the last whole row, and whole files (summary.json, run.json) are replaced
// atomically, into space reserved before the run could fill the disk.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "ffsr/sha256.hpp"

namespace ffsr {

/// A results file written in whole rows. Rows are buffered and handed to write() only whole,
/// so the file ends at a row boundary whenever no write is in progress. A write that fails
/// (ENOSPC, EIO, ...) is cut back to the last whole row it carried, and the file takes no more
/// rows: a gap would be worse than an end. Not thread-safe: one thread writes it.
class RowFile {
 public:
  /// Creates (truncates) `path`; a failure to open leaves the file failed(), with its cause.
  explicit RowFile(std::string path);
  ~RowFile();  // flushes, then closes
  RowFile(const RowFile&) = delete;
  RowFile& operator=(const RowFile&) = delete;

  /// One whole row (its newline included, for text), kept until the next flush. Dropped once
  /// the file has failed.
  void append(std::string_view row);
  /// Writes every buffered row; returns false once the file has failed.
  bool flush();
  /// Flushes and closes; later rows are dropped.
  void close();

  bool failed() const { return !error_.empty(); }
  /// "cannot write PATH: CAUSE" once failed, else empty.
  const std::string& error() const { return error_; }
  /// The failure's own text (strerror), e.g. "No space left on device".
  const std::string& cause() const { return cause_; }
  const std::string& path() const { return path_; }
  /// Rows that reached the file.
  uint64_t rows_written() const { return rows_written_; }
  /// Bytes waiting for the next flush.
  size_t buffered() const { return buffer_.size(); }
  /// Every byte that reaches the file is also hashed here (the bytes of a cut row are not).
  void hash_into(Sha256* hash) { hash_ = hash; }

 private:
  void fail(int err);

  std::string path_;
  int fd_ = -1;
  std::string buffer_;
  std::vector<size_t> row_ends_;  // in buffer_
  uint64_t size_ = 0;             // bytes in the file, all whole rows
  uint64_t rows_written_ = 0;
  Sha256* hash_ = nullptr;
  std::string error_, cause_;
};

/// Makes `path` + ".tmp" hold `bytes` of allocated space, so that a later
/// write_file_atomically(path, ...) of up to that size succeeds on a full disk. Throws
/// std::runtime_error naming the file and the cause.
void reserve_file(const std::string& path, size_t bytes);

/// Replaces `path` with `text` atomically: writes `path` + ".tmp" in place (in the space
/// reserve_file made, if it did), fsyncs it, renames it over `path` and fsyncs the folder. A
/// reader sees the old file or the new one, never part of one. Throws std::runtime_error
/// naming the file and the cause.
void write_file_atomically(const std::string& path, const std::string& text);

/// Removes `path` if it is there (a file of an earlier run that would pass for this one's).
/// Throws std::runtime_error naming the file and the cause.
void remove_stale(const std::string& path);

/// Cuts a text file that does not end with a newline back to its last one (a row being
/// written when its writer died). Returns the bytes removed (0: it ended with a whole row, or
/// does not exist). Throws std::runtime_error naming the file and the cause.
uint64_t cut_to_whole_lines(const std::string& path);

/// The same for an MCAP file (magic, then records of opcode u8, length u64 LE, content): cuts a
/// record that a kill interrupted (a large write() can stop part-way on SIGKILL) back to the
/// last whole record, so that a reader of the unfinished file (no summary, no footer) reads every
/// record up to there. Returns the bytes removed.
uint64_t cut_to_whole_mcap_records(const std::string& path);

}  // namespace ffsr

#include "ffsr/results_io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <utility>

namespace ffsr {
namespace {

std::runtime_error io_error(const std::string& what, const std::string& path, int err) {
  return std::runtime_error(what + " " + path + ": " + std::strerror(err));
}

/// Writes all of `data` at `offset`; returns 0 or the errno of the failure.
int pwrite_all(int fd, const std::string& data, off_t offset) {
  size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = pwrite(fd, data.data() + done, data.size() - done, offset + static_cast<off_t>(done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return n < 0 ? errno : EIO;
    done += static_cast<size_t>(n);
  }
  return 0;
}

std::string folder_of(const std::string& path) {
  const size_t slash = path.rfind('/');
  return slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
}

// A results file to cut back after a crash: its descriptor and size, or nothing if it does not exist.
std::optional<std::pair<int, off_t>> open_to_cut(const std::string& path) {
  const int fd = open(path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) return std::nullopt;
    throw io_error("cannot open", path, errno);
  }
  struct stat st {};
  if (fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    throw io_error("cannot read", path, err);
  }
  return std::make_pair(fd, st.st_size);
}

// Truncates it to `keep` bytes and closes it; returns the bytes removed.
uint64_t cut_back(int fd, off_t size, off_t keep, const std::string& path, const char* what) {
  const uint64_t cut = static_cast<uint64_t>(size - keep);
  int err = 0;
  if (cut > 0 && ftruncate(fd, keep) != 0) err = errno;
  ::close(fd);
  if (err) throw io_error(what, path, err);
  return cut;
}

}  // namespace

RowFile::RowFile(std::string path) : path_(std::move(path)) {
  fd_ = open(path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) fail(errno);
}

RowFile::~RowFile() { close(); }

void RowFile::append(std::string_view row) {
  if (fd_ < 0) return;
  buffer_.append(row);
  row_ends_.push_back(buffer_.size());
}

bool RowFile::flush() {
  if (fd_ < 0) return !failed();
  size_t done = 0;
  int err = 0;
  while (done < buffer_.size()) {
    const ssize_t n = write(fd_, buffer_.data() + done, buffer_.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      err = n < 0 ? errno : EIO;
      break;
    }
    done += static_cast<size_t>(n);
  }
  // Only whole rows count: a row the failed write carried part of is cut off again.
  const auto whole = std::upper_bound(row_ends_.begin(), row_ends_.end(), done);
  const size_t keep = whole == row_ends_.begin() ? 0 : *(whole - 1);
  if (keep < done && ftruncate(fd_, static_cast<off_t>(size_ + keep)) != 0 && !err) err = errno;
  if (hash_) hash_->update(buffer_.data(), keep);
  rows_written_ += static_cast<uint64_t>(whole - row_ends_.begin());
  size_ += keep;
  buffer_.clear();
  row_ends_.clear();
  if (err) fail(err);
  return !failed();
}

void RowFile::close() {
  if (fd_ < 0) return;
  flush();
  if (fd_ < 0) return;  // the flush failed, and closed it
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) fail(errno);  // NFS and some others report a lost write only here
}

void RowFile::fail(int err) {
  if (failed()) return;
  cause_ = std::strerror(err);
  error_ = "cannot write " + path_ + ": " + cause_;
  buffer_.clear();
  row_ends_.clear();
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

void reserve_file(const std::string& path, size_t bytes) {
  const std::string tmp = path + ".tmp";
  const int fd = open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw io_error("cannot reserve space for", tmp, errno);
  const int err = posix_fallocate(fd, 0, static_cast<off_t>(bytes));  // returns the error, not errno
  ::close(fd);
  if (err) throw io_error("cannot reserve space for", tmp, err);
}

void write_file_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  // No O_TRUNC: the space a reserve_file() allocated is overwritten in place, not given back.
  const int fd = open(tmp.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw io_error("cannot write", tmp, errno);
  int err = pwrite_all(fd, text, 0);
  if (!err && ftruncate(fd, static_cast<off_t>(text.size())) != 0) err = errno;
  if (!err && fsync(fd) != 0) err = errno;
  if (::close(fd) != 0 && !err) err = errno;
  if (err) throw io_error("cannot write", tmp, err);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw io_error("cannot rename " + tmp + " to", path, errno);
  const int dir = open(folder_of(path).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {  // the rename itself survives a power cut only once the folder is synced
    fsync(dir);
    ::close(dir);
  }
}

void remove_stale(const std::string& path) {
  if (std::remove(path.c_str()) != 0 && errno != ENOENT) throw io_error("cannot remove the old", path, errno);
}

uint64_t cut_to_whole_lines(const std::string& path) {
  const auto opened = open_to_cut(path);
  if (!opened) return 0;
  const int fd = opened->first;
  const off_t size = opened->second;
  // Back from the end, a block at a time, to the last newline.
  off_t end = size, keep = 0;
  char block[4096];
  while (end > 0 && keep == 0) {
    const off_t start = std::max<off_t>(0, end - static_cast<off_t>(sizeof block));
    const ssize_t n = pread(fd, block, static_cast<size_t>(end - start), start);
    if (n <= 0) {
      const int err = n < 0 ? errno : EIO;
      ::close(fd);
      throw io_error("cannot read", path, err);
    }
    for (ssize_t i = n - 1; i >= 0; --i)
      if (block[i] == '\n') {
        keep = start + i + 1;
        break;
      }
    end = start;
  }
  return cut_back(fd, size, keep, path, "cannot cut the partial last line of");
}

uint64_t cut_to_whole_mcap_records(const std::string& path) {
  const auto opened = open_to_cut(path);
  if (!opened) return 0;
  const int fd = opened->first;
  const off_t size = opened->second;
  // Walk the record headers from the magic on: each says how long its record is.
  constexpr off_t kMagicSize = 8, kRecordHead = 9;
  off_t at = std::min<off_t>(kMagicSize, size), keep = at;
  unsigned char head[kRecordHead];
  while (at + kRecordHead <= size && pread(fd, head, sizeof head, at) == kRecordHead) {
    uint64_t length = 0;
    for (int i = 8; i >= 1; --i) length = (length << 8) | head[i];
    if (length > static_cast<uint64_t>(size - at - kRecordHead)) break;  // the interrupted one
    at += kRecordHead + static_cast<off_t>(length);
    keep = at;
  }
  return cut_back(fd, size, keep, path, "cannot cut the partial last record of");
}

}  // namespace ffsr

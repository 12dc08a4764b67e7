// How results files reach the disk: whole rows only, also when a write fails part-way (here
// made to fail by a file size limit, RLIMIT_FSIZE, as a full disk would), and whole files
// replaced atomically. And run.mcap's layout, read back byte by byte as the spec
// (https://mcap.dev/spec) lays it out: the messages in zstd chunks of bounded size, each followed
// by its message indexes, and a summary whose chunk indexes and statistics point at them
// (test_mcap.py reads whole runs with the reference reader; this pins the offsets it relies on).
#include <gtest/gtest.h>

#include <sys/resource.h>
#include <unistd.h>
#include <zstd.h>

#include <chrono>
#include <csignal>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>
#include <vector>

#include "ffsr/mcap_writer.hpp"
#include "ffsr/results_io.hpp"

namespace ffsr {
namespace {

std::string scratch_file(const std::string& name) {
  const std::string path = testing::TempDir() + "ffsr_results_io_" + std::to_string(getpid()) + "_" + name;
  std::remove(path.c_str());
  std::remove((path + ".tmp").c_str());
  return path;
}

std::string contents(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// Writes beyond `bytes` fail with EFBIG while it lives (the process's own limit).
class FileSizeLimit {
 public:
  explicit FileSizeLimit(rlim_t bytes) {
    std::signal(SIGXFSZ, SIG_IGN);  // else the write that crosses it kills the process
    getrlimit(RLIMIT_FSIZE, &old_);
    rlimit limit = old_;
    limit.rlim_cur = bytes;
    setrlimit(RLIMIT_FSIZE, &limit);
  }
  ~FileSizeLimit() { setrlimit(RLIMIT_FSIZE, &old_); }

 private:
  rlimit old_{};
};

TEST(RowFile, AFailedWriteIsCutBackToTheLastWholeRowAndTakesNoMore) {
  const std::string path = scratch_file("rows.csv");
  Sha256 hash;
  {
    RowFile f(path);
    f.hash_into(&hash);
    ASSERT_FALSE(f.failed()) << f.error();
    f.append("a,b\n");
    f.append("1,2\n");
    ASSERT_TRUE(f.flush());
    FileSizeLimit limit(18);  // room for 2 more rows of 4 bytes and half of the next
    for (int i = 3; i < 9; ++i) f.append(std::to_string(i) + ",x\n");
    EXPECT_FALSE(f.flush());
    EXPECT_TRUE(f.failed());
    EXPECT_EQ(f.cause(), "File too large");
    EXPECT_EQ(f.error(), "cannot write " + path + ": File too large");
    EXPECT_EQ(f.rows_written(), 4u);
    f.append("9,y\n");  // after the failure: a gap would be worse than an end
    f.close();
  }
  EXPECT_EQ(contents(path), "a,b\n1,2\n3,x\n4,x\n");
  Sha256 expected;
  expected.update(std::string("a,b\n1,2\n3,x\n4,x\n"));
  EXPECT_EQ(hash.hex_digest(), expected.hex_digest());
  std::remove(path.c_str());
}

TEST(RowFile, ACloseWritesEveryRowOut) {
  const std::string path = scratch_file("close.jsonl");
  {
    RowFile f(path);
    f.append("{\"a\":1}\n");
    f.close();
    f.append("{\"b\":2}\n");  // closed: dropped
  }
  EXPECT_EQ(contents(path), "{\"a\":1}\n");
  std::remove(path.c_str());
}

TEST(RowFile, AFileThatCannotBeCreatedSaysWhereAndWhy) {
  RowFile f("/nonexistent_ffsr_folder/state.csv");
  EXPECT_TRUE(f.failed());
  EXPECT_EQ(f.error(), "cannot write /nonexistent_ffsr_folder/state.csv: No such file or directory");
}

TEST(ResultsIo, WriteFileAtomicallyReplacesTheFileInItsReservedSpace) {
  const std::string path = scratch_file("summary.json");
  reserve_file(path, 64 * 1024);
  EXPECT_EQ(contents(path + ".tmp").size(), 64u * 1024);
  {
    FileSizeLimit limit(64 * 1024);  // the summary needs no more than the reserve
    write_file_atomically(path, "{\"end_reason\": \"error\"}\n");
  }
  EXPECT_EQ(contents(path), "{\"end_reason\": \"error\"}\n");
  EXPECT_NE(access((path + ".tmp").c_str(), F_OK), 0);
  write_file_atomically(path, "{}\n");  // and again, without a reserve
  EXPECT_EQ(contents(path), "{}\n");
  std::remove(path.c_str());
}

TEST(ResultsIo, CutToWholeLinesDropsAPartialLastLineOnly) {
  const std::string path = scratch_file("cut.csv");
  std::ofstream(path) << "t,step\n0,0\n0.01,1\n0.0";
  EXPECT_EQ(cut_to_whole_lines(path), 3u);
  EXPECT_EQ(contents(path), "t,step\n0,0\n0.01,1\n");
  EXPECT_EQ(cut_to_whole_lines(path), 0u);
  std::remove(path.c_str());
  EXPECT_EQ(cut_to_whole_lines(path), 0u);  // no file: nothing to cut
}

TEST(ResultsIo, CutToWholeMcapRecordsDropsAnInterruptedRecordOnly) {
  const std::string path = scratch_file("cut.mcap");
  auto record = [](uint8_t opcode, const std::string& body) {
    std::string r(1, static_cast<char>(opcode));
    for (int i = 0; i < 8; ++i) r += static_cast<char>((body.size() >> (8 * i)) & 0xff);
    return r + body;
  };
  const std::string magic = "\x89MCAP0\r\n", whole = magic + record(0x01, "header") + record(0x05, std::string(300, 'm'));
  std::ofstream(path, std::ios::binary) << whole << record(0x05, std::string(200, 'x')).substr(0, 120);
  EXPECT_EQ(cut_to_whole_mcap_records(path), 120u);
  EXPECT_EQ(contents(path), whole);
  EXPECT_EQ(cut_to_whole_mcap_records(path), 0u);
  std::ofstream(path, std::ios::binary) << whole << "\x05\x01";  // a record head cut short
  EXPECT_EQ(cut_to_whole_mcap_records(path), 2u);
  EXPECT_EQ(contents(path), whole);
  std::remove(path.c_str());
  EXPECT_EQ(cut_to_whole_mcap_records(path), 0u);
}

// run.mcap read back: a little-endian field of `b`.
uint64_t le(const std::string& b, size_t at, int bytes) {
  uint64_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(b.at(at + i));
  return v;
}

struct Record {
  uint8_t opcode;
  uint64_t offset;  // of its opcode byte
  std::string body;
};

// The records of `bytes` from `at` to its end (or to the closing magic).
std::vector<Record> records(const std::string& bytes, size_t at, size_t end) {
  std::vector<Record> out;
  while (at + 9 <= end) {
    const uint64_t length = le(bytes, at + 1, 8);
    out.push_back({static_cast<uint8_t>(bytes[at]), at, bytes.substr(at + 9, length)});
    at += 9 + length;
  }
  return out;
}

struct Chunk {
  uint64_t start_time, end_time, uncompressed_size;
  std::string compression, records;  // records decompressed
};

Chunk read_chunk(const std::string& body) {
  Chunk c{le(body, 0, 8), le(body, 8, 8), le(body, 16, 8), "", ""};
  const uint64_t name = le(body, 28, 4);
  c.compression = body.substr(32, name);
  const uint64_t packed = le(body, 32 + name, 8);
  c.records.resize(c.uncompressed_size);
  const size_t n = ZSTD_decompress(c.records.data(), c.records.size(), body.data() + 40 + name, packed);
  EXPECT_FALSE(ZSTD_isError(n));
  EXPECT_EQ(n, c.uncompressed_size);
  return c;
}

TEST(McapWriter, ChunksFollowedByTheirMessageIndexesAndIndexedInTheSummary) {
  const std::string path = scratch_file("layout.mcap");
  {
    McapWriter w(path, "", "test");
    const uint16_t schema = w.add_schema("s", "jsonschema", "{}");
    const uint16_t a = w.add_channel(schema, "/a", "json"), b = w.add_channel(schema, "/b", "json");
    for (uint64_t i = 0; i < 10; ++i) w.message(i % 3 ? a : b, 1000 + i, 1000 + i, "{\"i\":" + std::to_string(i) + "}");
    w.close();
  }
  const std::string f = contents(path), magic = "\x89MCAP0\r\n";
  ASSERT_GT(f.size(), 2 * magic.size());
  EXPECT_EQ(f.substr(0, 8), magic);
  EXPECT_EQ(f.substr(f.size() - 8), magic);
  const auto all = records(f, 8, f.size() - 8);
  std::vector<int> opcodes;
  for (const auto& r : all) opcodes.push_back(r.opcode);
  // Header, schema, 2 channels, the chunk and its 2 message indexes, DataEnd; the summary (schema,
  // channels, chunk index, statistics), 4 summary offsets, footer.
  EXPECT_EQ(opcodes, (std::vector<int>{0x01, 0x03, 0x04, 0x04, 0x06, 0x07, 0x07, 0x0F, 0x03, 0x04, 0x04, 0x08, 0x0B,
                                       0x0E, 0x0E, 0x0E, 0x0E, 0x02}));
  std::map<uint64_t, const Record*> at;
  for (const auto& r : all) at[r.offset] = &r;

  const Record& chunk_record = all[4];
  const Chunk chunk = read_chunk(chunk_record.body);
  EXPECT_EQ(chunk.compression, "zstd");
  EXPECT_EQ(chunk.start_time, 1000u);
  EXPECT_EQ(chunk.end_time, 1009u);
  const auto messages = records(chunk.records, 0, chunk.records.size());
  ASSERT_EQ(messages.size(), 10u);
  for (const auto& m : messages) EXPECT_EQ(m.opcode, 0x05);

  // Chunk index: times, the chunk's offset and framed length, each channel's message index.
  const std::string& ci = all[11].body;
  EXPECT_EQ(le(ci, 0, 8), 1000u);
  EXPECT_EQ(le(ci, 8, 8), 1009u);
  EXPECT_EQ(le(ci, 16, 8), chunk_record.offset);
  EXPECT_EQ(le(ci, 24, 8), 9 + chunk_record.body.size());
  const uint64_t map_bytes = le(ci, 32, 4);
  ASSERT_EQ(map_bytes, 2 * 10u);
  size_t indexed = 0;
  for (size_t e = 36; e < 36 + map_bytes; e += 10) {
    const uint16_t channel = static_cast<uint16_t>(le(ci, e, 2));
    const Record* index = at.count(le(ci, e + 2, 8)) ? at[le(ci, e + 2, 8)] : nullptr;
    ASSERT_TRUE(index && index->opcode == 0x07);
    EXPECT_EQ(le(index->body, 0, 2), channel);
    // Each entry: a log time and the offset of that message in the decompressed records.
    const uint64_t entries = le(index->body, 2, 4);
    for (size_t k = 6; k < 6 + entries; k += 16) {
      const uint64_t offset = le(index->body, k + 8, 8);
      ASSERT_LT(offset, chunk.records.size());
      EXPECT_EQ(chunk.records[offset], 0x05);
      EXPECT_EQ(le(chunk.records, offset + 9, 2), channel);
      EXPECT_EQ(le(chunk.records, offset + 9 + 2 + 4, 8), le(index->body, k, 8));
      ++indexed;
    }
  }
  EXPECT_EQ(indexed, 10u);
  EXPECT_EQ(le(ci, 36 + map_bytes, 8), all[7].offset - all[5].offset);  // the message indexes' length
  EXPECT_EQ(le(ci, 36 + map_bytes + 8 + 4 + 4 + 8, 8), chunk.uncompressed_size);

  const std::string& stats = all[12].body;
  EXPECT_EQ(le(stats, 0, 8), 10u);      // messages
  EXPECT_EQ(le(stats, 8 + 2 + 4 + 4 + 4, 4), 1u);  // chunks
  const std::string& footer = all.back().body;
  EXPECT_EQ(le(footer, 0, 8), all[8].offset);   // the summary's start
  EXPECT_EQ(le(footer, 8, 8), all[13].offset);  // the summary offsets' start
}

TEST(McapWriter, ChunksAreBoundedInSizeAndWrittenWithinASecond) {
  const std::string path = scratch_file("bounded.mcap");
  McapWriter w(path, "", "test");
  const uint16_t a = w.add_channel(w.add_schema("s", "jsonschema", "{}"), "/a", "json");
  const std::string payload(1000, 'x');
  const uint64_t n = 2 * McapWriter::kChunkBytes / payload.size() + 100;  // a bit over two chunks' worth
  const auto started = std::chrono::steady_clock::now();  // before the third chunk opened
  for (uint64_t i = 0; i < n; ++i) w.message(a, i, i, payload);
  w.flush();
  auto chunks = [&] {
    const std::string f = contents(path);
    std::vector<Chunk> out;
    for (const auto& r : records(f, 8, f.size()))
      if (r.opcode == 0x06) out.push_back(read_chunk(r.body));
    return out;
  };
  auto written = chunks();
  ASSERT_EQ(written.size(), 2u);  // the third is open, in memory
  for (const auto& c : written) EXPECT_LT(c.uncompressed_size, McapWriter::kChunkBytes + payload.size() + 64);
  w.message(a, n, n, payload);
  w.flush();
  // The open chunk stays in memory while it is younger than kChunkSeconds. That is known only
  // while the whole test so far took less (a busy machine can take longer; then it is not asked).
  if (std::chrono::steady_clock::now() - started < std::chrono::duration<double>(McapWriter::kChunkSeconds))
    EXPECT_EQ(chunks().size(), 2u);
  std::this_thread::sleep_for(std::chrono::duration<double>(McapWriter::kChunkSeconds + 0.05));
  w.flush();  // the open chunk is a second old: out it goes
  written = chunks();
  ASSERT_EQ(written.size(), 3u);
  EXPECT_EQ(written[2].end_time, n);
  w.close();
}

}  // namespace
}  // namespace ffsr

// FIPS 180-4's examples (and NIST's million 'a'), fed in pieces: the digest does not depend on
// how the input is split, which is how the recorder feeds it (row by row).
TEST(Sha256, KnownDigestsWhateverTheSplit) {
  using ffsr::Sha256;
  EXPECT_EQ(Sha256().hex_digest(), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  Sha256 abc;
  abc.update(std::string("a"));
  abc.update(std::string("bc"));
  EXPECT_EQ(abc.hex_digest(), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  Sha256 two_blocks;
  two_blocks.update(std::string("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"));
  EXPECT_EQ(two_blocks.hex_digest(), "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  Sha256 million;
  const std::string chunk(997, 'a');  // not a multiple of the 64-byte block
  size_t fed = 0;
  for (; fed + chunk.size() <= 1000000; fed += chunk.size()) million.update(chunk);
  million.update(std::string(1000000 - fed, 'a'));
  EXPECT_EQ(million.hex_digest(), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

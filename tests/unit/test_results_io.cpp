// How results files reach the disk: whole rows only, also when a write fails part-way (here
// made to fail by a file size limit, RLIMIT_FSIZE, as a full disk would), and whole files
// replaced atomically.
#include <gtest/gtest.h>

#include <sys/resource.h>
#include <unistd.h>

#include <csignal>
#include <fstream>
#include <sstream>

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

}  // namespace
}  // namespace ffsr

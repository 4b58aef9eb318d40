// Whole-file reading (plain and gzip) and atomic writing.
#include <gtest/gtest.h>
#include <zlib.h>

#include <fstream>
#include <stdexcept>
#include <string>

#include "mfm/io/error.hpp"
#include "mfm/io/text_file.hpp"
#include "test_data.hpp"

namespace {

namespace fs = std::filesystem;

std::string gzip(const std::string& s) {
  z_stream z{};
  deflateInit2(&z, Z_BEST_SPEED, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY);  // +16: gzip wrapper
  std::string out(deflateBound(&z, static_cast<uLong>(s.size())), '\0');
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(s.data()));
  z.avail_in = static_cast<uInt>(s.size());
  z.next_out = reinterpret_cast<Bytef*>(out.data());
  z.avail_out = static_cast<uInt>(out.size());
  EXPECT_EQ(deflate(&z, Z_FINISH), Z_STREAM_END);
  out.resize(z.total_out);
  deflateEnd(&z);
  return out;
}

std::string big_text() {
  std::string s;
  for (int i = 0; i < 20000; ++i) s += "ACCE;" + std::to_string(i) + ";1.0;2.0;3.0\n";
  return s;
}

TEST(TextFile, ReadsPlainAndGzipAlike) {
  const fs::path dir = mfm::test::scratch_dir("text_gzip");
  const std::string text = big_text();
  std::ofstream(dir / "a.txt", std::ios::binary) << text;
  std::ofstream(dir / "a.txt.gz", std::ios::binary) << gzip(text);
  std::ofstream(dir / "misnamed.txt", std::ios::binary) << gzip(text);  // detected by content
  EXPECT_EQ(mfm::io::read_text_file(dir / "a.txt"), text);
  EXPECT_EQ(mfm::io::read_text_file(dir / "a.txt.gz"), text);
  EXPECT_EQ(mfm::io::read_text_file(dir / "misnamed.txt"), text);
}

TEST(TextFile, TruncatedGzipIsAnError) {
  const fs::path dir = mfm::test::scratch_dir("text_gzip_cut");
  const std::string gz = gzip(big_text());
  std::ofstream(dir / "cut.gz", std::ios::binary) << gz.substr(0, gz.size() / 2);
  EXPECT_THROW(mfm::io::read_text_file(dir / "cut.gz"), mfm::io::InputError);
}

TEST(TextFile, MissingFileNamesTheFile) {
  try {
    mfm::io::read_text_file("/nonexistent/x.csv");
    FAIL();
  } catch (const mfm::io::InputError& e) {
    EXPECT_EQ(e.file(), "/nonexistent/x.csv");
    EXPECT_NE(e.message().find("cannot open"), std::string::npos);
  }
}

TEST(TextFile, AtomicWriteReplacesWholeAndLeavesNoTemporary) {
  const fs::path dir = mfm::test::scratch_dir("text_atomic");
  mfm::io::write_file_atomic(dir / "f.txt", "first\n");
  mfm::io::write_file_atomic(dir / "f.txt", "second\n");
  EXPECT_EQ(mfm::io::read_text_file(dir / "f.txt"), "second\n");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
}

TEST(TextFile, AtomicDirectoryIsRemovedWhenFillingFails) {
  const fs::path dir = mfm::test::scratch_dir("text_atomic_dir");
  EXPECT_THROW(mfm::io::write_directory_atomic(dir / "out", false,
                                               [](const fs::path& tmp) {
                                                 mfm::io::write_file_atomic(tmp / "a.csv", "x\n");
                                                 throw std::runtime_error("boom");
                                               }),
               std::runtime_error);
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(TextFile, CheckCanWriteRefusesAnExistingPathUnlessOverwriting) {
  const fs::path dir = mfm::test::scratch_dir("text_check_can_write");
  EXPECT_NO_THROW(mfm::io::check_can_write(dir / "new.csv", false));
  mfm::io::write_file_atomic(dir / "old.csv", "x\n");
  EXPECT_NO_THROW(mfm::io::check_can_write(dir / "old.csv", true));
  try {
    mfm::io::check_can_write(dir / "old.csv", false);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), (dir / "old.csv").string() + ": already exists (use --force to replace it)");
  }
}

}  // namespace

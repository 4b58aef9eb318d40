// Whole-file reading (plain and gzip) and atomic writing.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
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
  EXPECT_THROW(mfm::io::write_directory_atomic(dir / "out", false, mfm::io::OutputKind::kRecording,
                                               [](const fs::path& tmp) {
                                                 mfm::io::write_file_atomic(tmp / "a.csv", "x\n");
                                                 throw std::runtime_error("boom");
                                               }),
               std::runtime_error);
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(TextFile, CheckCanWriteRefusesAnExistingPathUnlessOverwriting) {
  using mfm::io::OutputKind;
  const fs::path dir = mfm::test::scratch_dir("text_check_can_write");
  EXPECT_NO_THROW(mfm::io::check_can_write(dir / "new.csv", false, OutputKind::kTrackCsv));
  mfm::io::write_file_atomic(dir / "old.csv", "t_s,x_m,y_m,sigma_m\n");
  EXPECT_NO_THROW(mfm::io::check_can_write(dir / "old.csv", true, OutputKind::kTrackCsv));
  try {
    mfm::io::check_can_write(dir / "old.csv", false, OutputKind::kTrackCsv);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), (dir / "old.csv").string() + ": already exists (use --force to replace it)");
  }
}

// --force replaces only an output of the same kind: a user's file or folder given as the output
// by mistake is refused, and left as it was.
TEST(TextFile, ForceReplacesOnlyAnOutputOfTheSameKind) {
  using mfm::io::OutputKind;
  const fs::path dir = mfm::test::scratch_dir("text_force_kind");
  mfm::io::write_file_atomic(dir / "thesis.txt", "precious\n");
  mfm::io::write_file_atomic(dir / "log.csv", "t_s,status,accepted,fix_x_m\n");
  EXPECT_THROW(mfm::io::check_can_write(dir / "thesis.txt", true, OutputKind::kTrackCsv), std::runtime_error);
  EXPECT_THROW(mfm::io::check_can_write(dir / "log.csv", true, OutputKind::kTrackCsv), std::runtime_error);
  EXPECT_NO_THROW(mfm::io::check_can_write(dir / "log.csv", true, OutputKind::kMatchLog));
  EXPECT_THROW(mfm::io::check_can_write(dir / "thesis.txt", true, OutputKind::kPng), std::runtime_error);

  // A folder of the user's is not a recording: write_directory_atomic with overwrite refuses it.
  const fs::path folder = dir / "folder";
  fs::create_directories(folder);
  mfm::io::write_file_atomic(folder / "notes.txt", "keep me\n");
  try {
    mfm::io::write_directory_atomic(folder, true, OutputKind::kRecording,
                                    [](const fs::path& tmp) { mfm::io::write_file_atomic(tmp / "meta.json", "{}\n"); });
    FAIL() << "a user's folder was replaced";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("is not a recording directory"), std::string::npos) << e.what();
  }
  EXPECT_EQ(mfm::io::read_text_file(folder / "notes.txt"), "keep me\n");
  // A recording directory (meta.json says so) is replaced as a whole.
  mfm::io::write_file_atomic(folder / "meta.json", "{\n  \"format\": \"mfm-recording\"\n}\n");
  mfm::io::write_directory_atomic(folder, true, OutputKind::kRecording,
                                  [](const fs::path& tmp) { mfm::io::write_file_atomic(tmp / "meta.json", "new\n"); });
  EXPECT_EQ(mfm::io::read_text_file(folder / "meta.json"), "new\n");
  EXPECT_FALSE(fs::exists(folder / "notes.txt"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 3);  // no temporaries
}

TEST(OutputSet, AnOutputMayNotBeAnInputNorHoldOne) {
  using mfm::io::OutputKind;
  const fs::path dir = mfm::test::scratch_dir("output_set_inputs");
  mfm::io::write_file_atomic(dir / "map.json", "{\"format\": \"mfm-map\"}\n");
  fs::create_directories(dir / "rec");
  mfm::io::OutputSet a(true, {dir / "map.json", dir / "rec"});
  EXPECT_THROW(a.declare(dir / "map.json", OutputKind::kMap), std::runtime_error);
  EXPECT_THROW(a.declare(dir / "." / "map.json", OutputKind::kMap), std::runtime_error);
  EXPECT_THROW(a.declare(dir, OutputKind::kRecording), std::runtime_error);  // holds both
  EXPECT_THROW(a.declare(dir / "rec/", OutputKind::kRecording), std::runtime_error);
  mfm::io::write_file_atomic(dir / "rec" / "truth.csv", "t_s,x_m,y_m,z_m\n");
  EXPECT_THROW(a.declare(dir / "rec" / "truth.csv", OutputKind::kTrackCsv), std::runtime_error);  // part of an input
  fs::create_hard_link(dir / "map.json", dir / "link.json");
  EXPECT_THROW(a.declare(dir / "link.json", OutputKind::kMap), std::runtime_error);
  a.declare(dir / "t.csv", OutputKind::kTrackCsv);
  EXPECT_THROW(a.declare(dir / "t.csv", OutputKind::kMatchLog), std::runtime_error);  // twice
  EXPECT_EQ(mfm::io::read_text_file(dir / "map.json"), "{\"format\": \"mfm-map\"}\n");
}

// A command's outputs are written all or nothing: when the second fails, the first is not written
// (and an older version of it stays), and no temporary is left.
TEST(OutputSet, OutputsAreWrittenAllOrNothing) {
  using mfm::io::OutputKind;
  const fs::path dir = mfm::test::scratch_dir("output_set_all_or_nothing");
  mfm::io::write_file_atomic(dir / "t.csv", "t_s,x_m,y_m,old\n");
  {
    mfm::io::OutputSet out(true);
    out.declare(dir / "t.csv", OutputKind::kTrackCsv);
    out.declare(dir / "plots" / "a.png", OutputKind::kPng);
    out.stage_file(dir / "t.csv", "t_s,x_m,y_m,new\n");
    try {
      out.stage(dir / "plots" / "a.png", [](const fs::path& tmp) {
        throw std::runtime_error(tmp.string() + ": cannot draw");
      });
      FAIL() << "no exception";
    } catch (const std::runtime_error& e) {
      // The message names the user's output, not the temporary.
      EXPECT_EQ(std::string(e.what()), (dir / "plots" / "a.png").string() + ": cannot draw");
    }
  }
  EXPECT_EQ(mfm::io::read_text_file(dir / "t.csv"), "t_s,x_m,y_m,old\n");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);  // no plots/, no temporaries

  mfm::io::OutputSet out(true);
  out.declare(dir / "t.csv", OutputKind::kTrackCsv);
  out.declare(dir / "plots" / "a.png", OutputKind::kPng);
  out.stage_file(dir / "t.csv", "t_s,x_m,y_m,new\n");
  out.stage_file(dir / "plots" / "a.png", "\x89PNG\r\n\x1a\n");
  EXPECT_EQ(mfm::io::read_text_file(dir / "t.csv"), "t_s,x_m,y_m,old\n");  // not before commit
  out.commit();
  EXPECT_EQ(mfm::io::read_text_file(dir / "t.csv"), "t_s,x_m,y_m,new\n");
  EXPECT_TRUE(fs::exists(dir / "plots" / "a.png"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 2);
}

// What a killed run (SIGKILL) left is removed by the next run that writes the same output; an
// output it had moved aside while replacing it is put back.
TEST(OutputSet, TheNextRunRemovesWhatAKilledRunLeft) {
  using mfm::io::OutputKind;
  const fs::path dir = mfm::test::scratch_dir("output_set_stale");
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) _exit(0);
  ASSERT_EQ(waitpid(child, nullptr, 0), child);  // a process id that is gone
  const std::string dead = std::to_string(child);
  mfm::io::write_file_atomic(dir / ("t.csv.tmp." + dead + ".0"), "t_s,x_m,y_m,partial\n");
  fs::create_directories(dir / ("rec.tmp." + dead + ".1"));
  mfm::io::write_file_atomic(dir / ("map.json.old." + dead + ".2"), "{\"format\": \"mfm-map\"}\n");
  mfm::io::write_file_atomic(dir / ("t.csv.tmp." + std::to_string(getpid()) + "9.3"), "x\n");  // another's
  mfm::io::write_file_atomic(dir / "t.csv.tmp.notes", "keep\n");                           // not ours
  mfm::io::check_can_write(dir / "t.csv", false, OutputKind::kTrackCsv);
  mfm::io::check_can_write(dir / "rec", false, OutputKind::kRecording);
  EXPECT_FALSE(fs::exists(dir / ("t.csv.tmp." + dead + ".0")));
  EXPECT_FALSE(fs::exists(dir / ("rec.tmp." + dead + ".1")));
  EXPECT_TRUE(fs::exists(dir / "t.csv.tmp.notes"));
  // map.json was moved aside and the new one never arrived: the old one comes back, and is then
  // an existing output.
  EXPECT_THROW(mfm::io::check_can_write(dir / "map.json", false, OutputKind::kMap), std::runtime_error);
  EXPECT_EQ(mfm::io::read_text_file(dir / "map.json"), "{\"format\": \"mfm-map\"}\n");
}

// SIGTERM (or SIGINT, SIGHUP) during a run: the temporaries of the outputs are removed and the
// process ends by the signal; the output is not written.
TEST(OutputSet, ASignalRemovesTheTemporaries) {
  using mfm::io::OutputKind;
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const fs::path dir = mfm::test::scratch_dir("output_set_signal");
  EXPECT_EXIT(
      {
        mfm::io::remove_temporaries_on_signals("test");
        mfm::io::OutputSet out(false);
        out.declare(dir / "t.csv", OutputKind::kTrackCsv);
        out.declare(dir / "rec", OutputKind::kRecording);
        out.stage_file(dir / "t.csv", "t_s,x_m,y_m\n");
        out.stage(dir / "rec", [](const fs::path& tmp) {
          fs::create_directories(tmp / "sub");
          mfm::io::write_file_atomic(tmp / "sub" / "a.csv", "x\n");
          kill(getpid(), SIGTERM);
          for (;;) pause();
        });
      },
      testing::KilledBySignal(SIGTERM), "test: interrupted");
  EXPECT_TRUE(fs::is_empty(dir));
}

}  // namespace

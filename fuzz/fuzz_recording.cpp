// libFuzzer target: the recording reader (io::read_recording: meta.json and the CSV streams) on
// arbitrary files (`./build.sh fuzz`). An input is a bundle of files, each introduced by a line
// "#FILE <name>" (names of the recording format only; the seeds, tools/fuzz_seeds.py, are real
// recordings cut short). The bundle is written to a scratch directory and read; a bad recording
// must end in io::InputError, nothing else.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "mfm/io/error.hpp"
#include "mfm/io/recording.hpp"

namespace fs = std::filesystem;

namespace {

constexpr std::string_view kMarker = "#FILE ";
constexpr std::string_view kNames[] = {"meta.json",       "acc.csv",       "gyro.csv", "mag.csv",
                                       "orientation.csv", "landmarks.csv", "wifi.csv", "foot_imu.csv",
                                       "truth.csv",       "reference_poses.csv"};

const fs::path& scratch() {
  static const fs::path dir = [] {
    const char* base = std::getenv("TMPDIR");
    fs::path d = fs::path(fs::exists("/dev/shm") ? "/dev/shm" : (base ? base : "/tmp")) /
                 ("mfm_fuzz_recording." + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view in(reinterpret_cast<const char*>(data), size);
  const fs::path& dir = scratch();
  for (const auto& e : fs::directory_iterator(dir)) fs::remove(e.path());
  std::size_t pos = in.find(kMarker);
  while (pos != std::string_view::npos) {
    const std::size_t name_end = in.find('\n', pos);
    if (name_end == std::string_view::npos) break;
    const std::string_view name = in.substr(pos + kMarker.size(), name_end - pos - kMarker.size());
    const std::size_t next = in.find(kMarker, name_end + 1);
    const std::string_view body = in.substr(name_end + 1, (next == std::string_view::npos ? in.size() : next) - name_end - 1);
    for (std::string_view known : kNames)
      if (name == known) std::ofstream(dir / std::string(name), std::ios::binary).write(body.data(), std::streamsize(body.size()));
    pos = next;
  }
  try {
    (void)mfm::io::read_recording(dir);
  } catch (const mfm::io::InputError& e) {
    if (std::getenv("MFM_FUZZ_VERBOSE")) std::fprintf(stderr, "%s\n", e.what());
  }
  return 0;
}

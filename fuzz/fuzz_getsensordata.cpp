// libFuzzer target: the GetSensorData importer on arbitrary log text (`./build.sh fuzz`). A bad
// log must end in io::InputError (file, line, field), nothing else: no crash, hang, leak or other
// exception. Seeded from the real logs (tools/fuzz_seeds.py).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "mfm/io/error.hpp"
#include "mfm/io/getsensordata.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  mfm::io::GetSensorDataOptions options;
  options.origin = mfm::io::GeodeticOrigin{49.46115181, 11.11114911, 0.0};
  try {
    mfm::io::GetSensorDataReport report;
    (void)mfm::io::parse_getsensordata(text, "fuzz.txt", "fuzz.txt", options, &report);
  } catch (const mfm::io::InputError& e) {
    if (std::getenv("MFM_FUZZ_VERBOSE")) std::fprintf(stderr, "%s\n", e.what());
  }
  return 0;
}

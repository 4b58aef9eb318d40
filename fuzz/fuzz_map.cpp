// libFuzzer target: the map reader on arbitrary text (`./build.sh fuzz`). A bad map must end in
// io::InputError naming its field, nothing else. Seeded from a small map of the simulation.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "mfm/io/error.hpp"
#include "mfm/map/magnetic_map.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    (void)mfm::map::parse_map(text, "fuzz.json");
  } catch (const mfm::io::InputError& e) {
    if (std::getenv("MFM_FUZZ_VERBOSE")) std::fprintf(stderr, "%s\n", e.what());
  }
  return 0;
}

// libFuzzer target: the core Locator's push API fed arbitrary sample streams (`./build.sh fuzz`):
// accelerometer, gyroscope and magnetometer samples at arbitrary times (backwards, repeated,
// jumps) and values (NaN, inf, huge), on the synthetic field of the core tests, in float and double.
// Besides no crash, hang or leak (and no UBSan report), every output epoch must have a finite
// position and a positive finite sigma: a bad stream may stop the positioner, never make it lie
// in NaN. Seeded by walks of the core tests' simulation (tools/fuzz_seeds.py).
#include <cstddef>
#include <cstdint>

void fuzz_locator_float(const std::uint8_t* data, std::size_t size);   // fuzz_locator_float.cpp
void fuzz_locator_double(const std::uint8_t* data, std::size_t size);  // fuzz_locator_double.cpp

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  if (data[0] & 1)
    fuzz_locator_float(data + 1, size - 1);
  else
    fuzz_locator_double(data + 1, size - 1);
  return 0;
}

// The Locator fuzz target's float half (fuzz_locator_run.hpp).
#include "fuzz_locator_run.hpp"

void fuzz_locator_float(const std::uint8_t* data, std::size_t size) { run<float>(data, size); }

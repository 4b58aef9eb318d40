// The Locator fuzz target's double half (fuzz_locator_run.hpp).
#include "fuzz_locator_run.hpp"

void fuzz_locator_double(const std::uint8_t* data, std::size_t size) { run<double>(data, size); }

#pragma once
// Where tests find ../shared/data and scratch space. Under CI (CI=true) missing data is a failure;
// elsewhere the test is skipped with a message.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace mfm::test {

inline std::filesystem::path data_dir() {
  if (const char* env = std::getenv("MFM_DATA_DIR")) return env;
  return MFM_TEST_DATA_DIR;
}

inline bool running_in_ci() {
  const char* ci = std::getenv("CI");
  return ci && std::string(ci) == "true";
}

/// A fresh empty directory for one test.
inline std::filesystem::path scratch_dir(const std::string& name) {
  const char* base = std::getenv("MFM_TEST_TMP");
  std::filesystem::path dir = std::filesystem::path(base ? base : std::filesystem::temp_directory_path().string()) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace mfm::test

/// Declares `const std::filesystem::path var` = data_dir()/sub, or skips / fails the test if missing.
#define MFM_REQUIRE_DATA(var, sub)                                                              \
  const std::filesystem::path var = ::mfm::test::data_dir() / (sub);                            \
  if (!std::filesystem::exists(var)) {                                                          \
    if (::mfm::test::running_in_ci()) FAIL() << "real data missing under CI: " << var;          \
    GTEST_SKIP() << "real data not found at " << var << " (set MFM_DATA_DIR); skipping";        \
  }

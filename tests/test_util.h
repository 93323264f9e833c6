#pragma once
// Shared helpers for tests: fixture paths, the real data folder (skip when absent), temp
// folders, and running the CLI.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace treerecon::test {

inline std::string fixture(const std::string& name) { return std::string(TREERECON_TEST_DATA) + "/" + name; }

inline std::string shared_data(const std::string& name) {
  return std::string(TREERECON_SHARED_DATA) + "/" + name;
}

// GTEST_SKIP unless the shared real-data file exists.
#define TREERECON_REQUIRE_SHARED(path)                                              \
  do {                                                                              \
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data absent: " << (path); \
  } while (0)

// A fresh, empty folder for this test.
inline std::filesystem::path temp_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const char* base = std::getenv("TREERECON_TMP");
  std::filesystem::path dir = base ? std::filesystem::path(base) : std::filesystem::temp_directory_path() / "treerecon-tests";
  dir /= std::string(info->test_suite_name()) + "." + info->name();
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// A whole file's bytes ("" when it cannot be read).
std::string slurp(const std::filesystem::path& p);

struct CliResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

// Runs `treerecon <args>` through the shell, capturing stdout and stderr.
CliResult run_cli(const std::string& args);
// Runs `<program> <args>` the same way (another executable, e.g. treerecon-full).
CliResult run_program(const std::string& program, const std::string& args);

}  // namespace treerecon::test

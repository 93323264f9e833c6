#pragma once
// Test helpers for LAZ: whole-file reads and the laz-perf reference decoder (node +
// tests/lazperf/decode.js).
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace treerecon::test {

inline std::vector<std::uint8_t> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

inline std::string lazperf_dir() { return std::string(TREERECON_SOURCE_DIR) + "/tests/lazperf"; }

inline bool lazperf_available() {
  static const bool ok = std::filesystem::exists(lazperf_dir() + "/node_modules/laz-perf/package.json") &&
                         std::system("node --version > /dev/null 2>&1") == 0;
  return ok;
}

// The raw point records laz-perf decodes from `laz` (empty when it fails).
inline std::vector<std::uint8_t> lazperf_decode(const std::string& laz, const std::filesystem::path& out) {
  const std::string cmd = "node '" + lazperf_dir() + "/decode.js' '" + laz + "' '" + out.string() + "' > /dev/null 2>&1";
  if (std::system(cmd.c_str()) != 0) return {};
  return read_bytes(out.string());
}

}  // namespace treerecon::test

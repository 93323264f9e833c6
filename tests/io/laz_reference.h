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

// The raw point records laz-perf decodes from each file in `laz` (one node run for all; an
// empty vector for a file it fails on). Outputs go to `dir`.
inline std::vector<std::vector<std::uint8_t>> lazperf_decode_all(const std::vector<std::string>& laz,
                                                                 const std::filesystem::path& dir) {
  std::string cmd = "node '" + lazperf_dir() + "/decode.js'";
  std::vector<std::string> outs;
  for (std::size_t i = 0; i < laz.size(); ++i) {
    outs.push_back((dir / ("lazperf_" + std::to_string(i) + ".bin")).string());
    std::filesystem::remove(outs.back());
    cmd += " '" + laz[i] + "' '" + outs.back() + "'";
  }
  cmd += " > /dev/null 2>&1";
  (void)std::system(cmd.c_str());
  std::vector<std::vector<std::uint8_t>> result;
  for (const auto& o : outs) result.push_back(std::filesystem::exists(o) ? read_bytes(o) : std::vector<std::uint8_t>{});
  return result;
}

}  // namespace treerecon::test

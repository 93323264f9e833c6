// Our LAZ decoder against the reference decoder laz-perf (npm, WebAssembly, run by node through
// tests/lazperf/decode.js): the same point records, byte for byte. Skips when node or the
// package (installed by scripts/setup-deps.sh) is absent.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "io/laz_decoder.h"
#include "io/laz_reference.h"
#include "test_util.h"

namespace treerecon {
namespace {

TEST(LazReference, SharedFilesDecodeLikeLazPerf) {
  if (!test::lazperf_available()) GTEST_SKIP() << "node or tests/lazperf/node_modules/laz-perf absent";
  std::vector<std::string> paths;
  for (const char* name : {"treels_spruce", "treels_pine", "treels_pine_plot", "lidr_forest_plot", "pytreedb_oak_als_leafon"}) {
    const std::string path = test::shared_data(std::string("laz/") + name + ".laz");
    if (std::filesystem::exists(path)) paths.push_back(path);
  }
  if (paths.empty()) GTEST_SKIP() << "shared LAZ files absent";
  const auto theirs = test::lazperf_decode_all(paths, test::temp_dir());
  for (std::size_t i = 0; i < paths.size(); ++i) {
    SCOPED_TRACE(paths[i]);
    const auto file = test::read_bytes(paths[i]);
    const auto ours = io::read_las_records(file.data(), file.size(), paths[i]);
    ASSERT_EQ(ours.size(), theirs[i].size());
    EXPECT_TRUE(ours == theirs[i]);
  }
}

}  // namespace
}  // namespace treerecon

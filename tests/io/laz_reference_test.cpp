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
  int seen = 0;
  for (const char* name : {"treels_spruce", "treels_pine", "treels_pine_plot", "lidr_forest_plot", "pytreedb_oak_als_leafon"}) {
    const std::string path = test::shared_data(std::string("laz/") + name + ".laz");
    if (!std::filesystem::exists(path)) continue;
    SCOPED_TRACE(path);
    ++seen;
    const auto file = test::read_bytes(path);
    const auto ours = io::read_las_records(file.data(), file.size(), path);
    const auto theirs = test::lazperf_decode(path, test::temp_dir() / (std::string(name) + ".bin"));
    ASSERT_EQ(ours.size(), theirs.size());
    EXPECT_TRUE(ours == theirs);
  }
  if (seen == 0) GTEST_SKIP() << "shared LAZ files absent";
}

}  // namespace
}  // namespace treerecon

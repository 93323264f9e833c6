// LAZ decoding: known answers (the shared LAZ files against their laz-perf decodings, byte for
// byte) and bad input (truncated, corrupt chunk table, unknown versions, missing VLR).
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <iterator>

#include "io/laz_decoder.h"
#include "io/readers.h"
#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/io/file_info.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace {

std::vector<std::uint8_t> slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

struct Pair {
  const char* laz;
  const char* las;
};

// The shared LAZ files and their decodings by laz-perf (same point records, byte for byte).
const Pair kPairs[] = {{"laz/treels_spruce.laz", "clouds/treels_spruce.las"},
                       {"laz/treels_pine.laz", "clouds/treels_pine.las"},
                       {"laz/treels_pine_plot.laz", "plots/treels_pine_plot.las"},
                       {"laz/lidr_forest_plot.laz", "plots/lidr_forest_plot.las"},
                       {"laz/pytreedb_oak_als_leafon.laz", "clouds/pytreedb_oak_als_leafon.las"}};

void expect_same_records(const Pair& p) {
  SCOPED_TRACE(p.laz);
  const std::string laz_path = test::shared_data(p.laz), las_path = test::shared_data(p.las);
  const auto laz = slurp(laz_path), las = slurp(las_path);
  io::LasHeader hz, hs;
  const auto rz = io::read_las_records(laz.data(), laz.size(), laz_path, &hz);
  const auto rs = io::read_las_records(las.data(), las.size(), las_path, &hs);
  EXPECT_TRUE(hz.compressed);
  EXPECT_FALSE(hs.compressed);
  ASSERT_EQ(hz.format, hs.format);
  ASSERT_EQ(hz.record_length, hs.record_length);
  ASSERT_EQ(hz.count, hs.count);
  ASSERT_EQ(rz.size(), rs.size());
  // First differing record, for a readable failure.
  for (std::size_t i = 0; i < hz.count; ++i) {
    if (std::memcmp(rz.data() + i * hz.record_length, rs.data() + i * hs.record_length, hz.record_length) != 0) {
      ADD_FAILURE() << "record " << i << " of " << hz.count << " differs";
      break;
    }
  }
  const PointCloud cz = read_point_cloud(laz_path), cs = read_point_cloud(las_path);
  ASSERT_EQ(cz.size(), cs.size());
  EXPECT_EQ(cz.origin(), cs.origin());
  EXPECT_EQ(cz.positions(), cs.positions());
  EXPECT_EQ(cz.intensity(), cs.intensity());
  EXPECT_EQ(cz.colors(), cs.colors());
}

TEST(LazDecoder, Point10FilesMatchLazPerf) {
  for (int k = 0; k < 4; ++k) {
    const std::string path = test::shared_data(kPairs[k].laz);
    TREERECON_REQUIRE_SHARED(path);
    TREERECON_REQUIRE_SHARED(test::shared_data(kPairs[k].las));
    expect_same_records(kPairs[k]);
  }
}

TEST(LazDecoder, Point14LayeredFileMatchesLazPerf) {
  TREERECON_REQUIRE_SHARED(test::shared_data(kPairs[4].laz));
  TREERECON_REQUIRE_SHARED(test::shared_data(kPairs[4].las));
  expect_same_records(kPairs[4]);
}

TEST(LazDecoder, FileInfoNamesTheLaszipCoding) {
  const std::string path = test::fixture("laz/varied_fmt8.laz");
  const nlohmann::json j = describe_file(path);
  EXPECT_EQ(j["points"], 600);
  EXPECT_EQ(j["las"]["version"], "1.4");
  EXPECT_EQ(j["las"]["point_format"], 8);
  EXPECT_EQ(j["las"]["record_length"], 40);
  EXPECT_EQ(j["las"]["laz"]["compressor"], "layered chunked");
  EXPECT_EQ(j["las"]["laz"]["chunk_size"], 250);
  EXPECT_EQ(j["las"]["laz"]["items"], nlohmann::json({"POINT14 v3 (30 B)", "RGBNIR14 v3 (8 B)", "BYTE14 v3 (2 B)"}));
  EXPECT_EQ(j["properties"], nlohmann::json({"x", "y", "z", "colours", "intensity"}));
}

// ---- bad input, made from the committed fixture (format 3, 2,500 points in chunks of 1,000) ----

std::string error_of(const std::vector<std::uint8_t>& bytes) {
  try {
    (void)io::parse_las_point_cloud(bytes.data(), bytes.size(), "bad.laz");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

std::vector<std::uint8_t> fixture_laz() { return slurp(test::fixture("laz/varied_fmt3.laz")); }

// Byte offset of the LASzip VLR's payload (the file has one VLR, the LASzip one).
std::size_t laz_vlr_payload(const std::vector<std::uint8_t>& f) {
  std::uint16_t header_size;
  std::memcpy(&header_size, f.data() + 94, 2);
  return header_size + 54u;
}

TEST(LazDecoder, TruncatedFilesGiveOneClearError) {
  const auto f = fixture_laz();
  // Cut at many places: inside the header, the VLR, the chunks, the chunk table.
  for (const std::size_t keep : {std::size_t{100}, std::size_t{300}, std::size_t{330}, std::size_t{400}, f.size() / 2,
                                 f.size() - 30, f.size() - 10, f.size() - 1}) {
    SCOPED_TRACE(keep);
    const std::vector<std::uint8_t> cut(f.begin(), f.begin() + static_cast<std::ptrdiff_t>(keep));
    const std::string e = error_of(cut);
    EXPECT_NE(e, "");
    EXPECT_NE(e.find("bad.laz: "), std::string::npos) << e;
  }
  // Cut inside the chunk data but keep the chunk table position: the table now points past
  // the end of the file.
  const std::vector<std::uint8_t> half(f.begin(), f.begin() + static_cast<std::ptrdiff_t>(f.size() / 2));
  EXPECT_NE(error_of(half).find("truncated or the chunk table is missing"), std::string::npos) << error_of(half);
}

TEST(LazDecoder, CorruptChunkTableAndChunks) {
  const auto f = fixture_laz();
  std::int64_t table;
  std::uint32_t point_offset;
  std::memcpy(&point_offset, f.data() + 96, 4);
  std::memcpy(&table, f.data() + point_offset, 8);
  {
    auto g = f;  // wrong chunk count
    g[static_cast<std::size_t>(table) + 4] = 7;
    EXPECT_NE(error_of(g).find("corrupt LAZ chunk table: 7 chunks, but 2500 points in chunks of 1000 make 3"),
              std::string::npos)
        << error_of(g);
  }
  {
    auto g = f;  // unknown chunk table version
    g[static_cast<std::size_t>(table)] = 3;
    EXPECT_NE(error_of(g).find("LAZ chunk table version 3 is not supported"), std::string::npos) << error_of(g);
  }
  {
    auto g = f;  // garbage chunk sizes
    for (std::size_t i = static_cast<std::size_t>(table) + 8; i < g.size(); ++i) g[i] = 0xFF;
    EXPECT_NE(error_of(g).find("corrupt LAZ chunk table"), std::string::npos) << error_of(g);
  }
  {
    auto g = f;  // garbage inside the first chunk: decodes to wrong values or fails, never crashes
    for (std::size_t i = point_offset + 100; i < point_offset + 400; ++i) g[i] = static_cast<std::uint8_t>(i * 37);
    const std::string e = error_of(g);
    if (!e.empty()) {
      EXPECT_NE(e.find("chunk 0"), std::string::npos) << e;
    }
  }
}

TEST(LazDecoder, UnsupportedVlrContents) {
  const auto f = fixture_laz();
  const std::size_t vlr = laz_vlr_payload(f);
  {
    auto g = f;
    g[vlr] = 9;  // compressor
    EXPECT_NE(error_of(g).find("LAZ compressor 9 is not supported"), std::string::npos) << error_of(g);
  }
  {
    auto g = f;
    g[vlr + 2] = 1;  // coder
    EXPECT_NE(error_of(g).find("LAZ coder 1 is not supported"), std::string::npos) << error_of(g);
  }
  {
    auto g = f;
    g[vlr + 34 + 4] = 1;  // first item's version: POINT10 v1
    EXPECT_NE(error_of(g).find("LAZ item POINT10 version 1 is not supported"), std::string::npos) << error_of(g);
  }
  {
    auto g = f;
    g[vlr + 34] = 10;  // first item POINT14 in a point10 file
    EXPECT_NE(error_of(g).find("do not match point format 3"), std::string::npos) << error_of(g);
  }
  {
    auto g = f;
    g[vlr - 54 + 18] = 0;  // record id no longer 22204: no LASzip VLR
    EXPECT_NE(error_of(g).find("compression bit is set (LAZ) but there is no LASzip VLR"), std::string::npos)
        << error_of(g);
  }
}

}  // namespace
}  // namespace treerecon

// LAZ round trips over varied formats: synthetic LAS files (formats 0-3 and 6-8, with and
// without extra bytes, several chunks, scanner-channel switches, GPS time jumps) encoded by
// io::encode_laz, then decoded by our decoder and by the reference laz-perf: both must give
// the original records back, byte for byte.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "io/laz_decoder.h"
#include "io/laz_encoder.h"
#include "io/laz_reference.h"
#include "las_builder.h"
#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/core/random.h"

namespace treerecon {
namespace {

struct Case {
  int minor, format, extra;
  std::size_t points;
  std::uint32_t chunk;
  bool variable = false;  // variable-size chunks (point counts in the chunk table)
};

// A LAS file whose every field varies the way scans vary: coordinates walk, returns cycle,
// classes and flags change now and then, GPS time mostly steps regularly and sometimes jumps
// (new sequences, returns to old ones), 14-format points switch scanner channels.
std::vector<std::uint8_t> make_file(const Case& k, std::uint64_t seed) {
  test::LasSpec spec;
  spec.minor = k.minor;
  spec.format = k.format;
  spec.extra_bytes = k.extra;
  std::vector<test::LasPoint> pts(k.points);
  auto bytes = test::make_las(spec, pts);
  std::uint32_t offset;
  std::memcpy(&offset, bytes.data() + 96, 4);
  std::uint16_t len;
  std::memcpy(&len, bytes.data() + 105, 2);
  Rng rng(seed);
  auto put = [&](std::uint8_t* at, auto v) { std::memcpy(at, &v, sizeof(v)); };
  std::int32_t x = 1000, y = -2000, z = 300;
  double gps = 1.0e5;
  double gps_other = 3.0e8;
  int channel = 0, ret = 1, nret = 1;
  std::uint16_t r = 100, g = 200, b = 300, nir = 50;
  const bool p14 = k.format >= 6;
  const int gps_at = p14 ? 22 : 20;
  const int rgb_at = p14 ? 30 : (k.format == 2 ? 20 : 28);
  const bool has_gps = p14 || k.format == 1 || k.format == 3;
  const bool has_rgb = k.format == 2 || k.format == 3 || k.format == 7 || k.format == 8;
  static constexpr int kStd[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};
  for (std::size_t i = 0; i < k.points; ++i) {
    std::uint8_t* p = bytes.data() + offset + i * len;
    x += static_cast<std::int32_t>(rng.uniform(-300.0, 300.0));
    y += static_cast<std::int32_t>(rng.uniform(-300.0, 300.0));
    z += static_cast<std::int32_t>(rng.uniform(-50.0, 50.0));
    if (rng.uniform(0.0, 1.0) < 0.01) x += 2000000;  // a far jump
    put(p, x);
    put(p + 4, y);
    put(p + 8, z);
    put(p + 12, static_cast<std::uint16_t>(rng.uniform(0.0, 1.0) < 0.7 ? 1000 + (i % 7) : rng.uniform(0.0, 65535.0)));
    if (++ret > nret) {
      nret = 1 + static_cast<int>(rng.uniform(0.0, p14 ? 6.0 : 5.0));
      ret = 1;
    }
    if (rng.uniform(0.0, 1.0) < 0.02) ret = static_cast<int>(rng.uniform(0.0, p14 ? 15.9 : 7.9));  // odd numbering
    const bool new_pulse = ret == 1;
    if (new_pulse) {
      if (rng.uniform(0.0, 1.0) < 0.03) std::swap(gps, gps_other);  // back to another sequence
      gps += rng.uniform(0.0, 1.0) < 0.9 ? 1.0e-5 : rng.uniform(0.0, 1.0) < 0.5 ? 3.7 : 1.0e7;
    }
    const std::uint8_t cls = static_cast<std::uint8_t>(rng.uniform(0.0, 1.0) < 0.9 ? 2 : rng.uniform(0.0, 31.0));
    const std::uint8_t user = static_cast<std::uint8_t>(rng.uniform(0.0, 1.0) < 0.95 ? 7 : rng.uniform(0.0, 255.0));
    const std::uint16_t source = static_cast<std::uint16_t>(rng.uniform(0.0, 1.0) < 0.98 ? 12 : rng.uniform(0.0, 65535.0));
    const bool dir = rng.uniform(0.0, 1.0) < 0.5, edge = rng.uniform(0.0, 1.0) < 0.05;
    if (p14) {
      if (rng.uniform(0.0, 1.0) < 0.02) channel = static_cast<int>(rng.uniform(0.0, 3.99));
      p[14] = static_cast<std::uint8_t>((nret << 4) | ret);
      p[15] = static_cast<std::uint8_t>((edge ? 0x80 : 0) | (dir ? 0x40 : 0) | (channel << 4) |
                                        (rng.uniform(0.0, 1.0) < 0.05 ? static_cast<int>(rng.uniform(0.0, 15.0)) : 0));
      p[16] = cls;
      p[17] = user;
      put(p + 18, static_cast<std::int16_t>(rng.uniform(0.0, 1.0) < 0.8 ? -1200 : rng.uniform(-30000.0, 30000.0)));
      put(p + 20, source);
    } else {
      p[14] = static_cast<std::uint8_t>((edge ? 0x80 : 0) | (dir ? 0x40 : 0) | (nret << 3) | ret);
      p[15] = cls;
      p[16] = static_cast<std::uint8_t>(static_cast<std::int8_t>(rng.uniform(0.0, 1.0) < 0.8 ? -12 : rng.uniform(-90.0, 90.0)));
      p[17] = user;
      put(p + 18, source);
    }
    if (has_gps) put(p + gps_at, gps);
    if (has_rgb) {
      if (rng.uniform(0.0, 1.0) < 0.3) {
        r = static_cast<std::uint16_t>(r + rng.uniform(-600.0, 600.0));
        g = static_cast<std::uint16_t>(rng.uniform(0.0, 1.0) < 0.2 ? r : g + rng.uniform(-600.0, 600.0));
        b = static_cast<std::uint16_t>(rng.uniform(0.0, 1.0) < 0.2 ? r : b + rng.uniform(-300.0, 300.0));
      }
      put(p + rgb_at, r);
      put(p + rgb_at + 2, g);
      put(p + rgb_at + 4, b);
    }
    if (k.format == 8) {
      if (rng.uniform(0.0, 1.0) < 0.3) nir = static_cast<std::uint16_t>(nir + rng.uniform(-900.0, 900.0));
      put(p + 36, nir);
    }
    for (int e = 0; e < k.extra; ++e) {
      p[kStd[k.format] + e] = static_cast<std::uint8_t>(e == 0 ? i / 100 : rng.uniform(0.0, 1.0) < 0.5 ? 9 : rng.uniform(0.0, 255.0));
    }
  }
  return bytes;
}

const Case kCases[] = {
    {2, 0, 0, 2500, 1000}, {2, 1, 0, 2500, 1000}, {2, 2, 0, 2500, 1000}, {2, 3, 0, 2500, 1000}, {2, 0, 3, 2001, 1000},
    {2, 3, 2, 2500, 1000}, {4, 6, 0, 2500, 1000}, {4, 7, 0, 2500, 1000}, {4, 8, 0, 2500, 1000}, {4, 6, 3, 2001, 1000},
    {4, 8, 2, 2500, 1000}, {2, 1, 0, 1, 1000},    {4, 7, 0, 1, 1000},    {2, 3, 1, 2500, 900, true},
    {4, 7, 1, 2500, 900, true},
};

std::string name_of(const Case& k) {
  return "LAS 1." + std::to_string(k.minor) + " format " + std::to_string(k.format) + " +" + std::to_string(k.extra) +
         " bytes, " + std::to_string(k.points) + " points" +
         (k.variable ? ", variable chunks" : "");
}

TEST(LazRoundTrip, OurDecoderGivesTheRecordsBack) {
  std::uint64_t seed = 1;
  for (const Case& k : kCases) {
    SCOPED_TRACE(name_of(k));
    const auto las = make_file(k, seed++);
    const auto laz = io::encode_laz(las.data(), las.size(), "t.las", k.chunk, k.variable);
    EXPECT_LT(laz.size(), las.size() + 200);
    io::LasHeader h;
    const auto decoded = io::read_las_records(laz.data(), laz.size(), "t.laz", &h);
    EXPECT_TRUE(h.compressed);
    const auto original = io::read_las_records(las.data(), las.size(), "t.las");
    ASSERT_EQ(decoded.size(), original.size());
    for (std::size_t i = 0; i < k.points; ++i) {
      if (std::memcmp(decoded.data() + i * h.record_length, original.data() + i * h.record_length, h.record_length) != 0) {
        ADD_FAILURE() << "record " << i << " differs";
        break;
      }
    }
  }
}

TEST(LazRoundTrip, LazPerfDecodesOurFilesToTheSameRecords) {
  if (!test::lazperf_available()) GTEST_SKIP() << "node or tests/lazperf/node_modules/laz-perf absent";
  const auto dir = test::temp_dir();
  std::vector<std::string> paths;
  std::vector<std::vector<std::uint8_t>> originals;
  std::uint64_t seed = 1;
  for (const Case& k : kCases) {
    const auto las = make_file(k, seed++);
    const auto laz = io::encode_laz(las.data(), las.size(), "t.las", k.chunk, k.variable);
    paths.push_back((dir / ("f" + std::to_string(seed) + ".laz")).string());
    std::ofstream(paths.back(), std::ios::binary)
        .write(reinterpret_cast<const char*>(laz.data()), static_cast<std::streamsize>(laz.size()));
    originals.push_back(io::read_las_records(las.data(), las.size(), "t.las"));
  }
  const auto theirs = test::lazperf_decode_all(paths, dir);
  for (std::size_t i = 0; i < paths.size(); ++i) {
    SCOPED_TRACE(name_of(kCases[i]));
    EXPECT_EQ(theirs[i].size(), originals[i].size());
    EXPECT_TRUE(theirs[i] == originals[i]);
  }
}

// Compressor 1 (pointwise, one stream, no chunk table: LASzip files written without
// chunking): our chunked encoding of a single chunk, with the chunk table offset and the
// chunk table cut out and the VLR's compressor set to 1.
TEST(LazRoundTrip, PointwiseUnchunkedStream) {
  const Case k{2, 3, 2, 1500, 50000};
  const auto las = make_file(k, 42);
  auto laz = io::encode_laz(las.data(), las.size(), "t.las", k.chunk);
  std::uint32_t point_offset;
  std::memcpy(&point_offset, laz.data() + 96, 4);
  std::int64_t table;
  std::memcpy(&table, laz.data() + point_offset, 8);
  laz.resize(static_cast<std::size_t>(table));
  laz.erase(laz.begin() + point_offset, laz.begin() + point_offset + 8);
  const std::size_t vlr = point_offset - (34 + 6 * 4);  // the LASzip VLR (4 items) comes last before the points
  laz[vlr] = 1;
  const auto decoded = io::read_las_records(laz.data(), laz.size(), "t.laz");
  EXPECT_TRUE(decoded == io::read_las_records(las.data(), las.size(), "t.las"));
}

// The committed fixtures (tests/data/laz/, written by encode_laz from make_file; also the LAZ
// fuzzer's seeds): decoding them must keep giving the records their generator makes.
const struct Fixture {
  const char* name;
  Case k;
  std::uint64_t seed;
} kFixtures[] = {{"laz/varied_fmt3.laz", {2, 3, 2, 2500, 1000}, 6}, {"laz/varied_fmt8.laz", {4, 8, 2, 600, 250}, 11}};

TEST(LazRoundTrip, CommittedFixturesDecode) {
  for (const Fixture& f : kFixtures) {
    SCOPED_TRACE(f.name);
    const std::string path = test::fixture(f.name);
    const auto laz = test::read_bytes(path);
    ASSERT_FALSE(laz.empty()) << path;
    const auto las = make_file(f.k, f.seed);
    EXPECT_TRUE(io::read_las_records(laz.data(), laz.size(), path) == io::read_las_records(las.data(), las.size(), "t.las"));
  }
}

// Regenerates the fixture: treerecon_tests --gtest_also_run_disabled_tests --gtest_filter='*WriteFixture'
TEST(LazRoundTrip, DISABLED_WriteFixture) {
  std::filesystem::create_directories(test::fixture("laz"));
  for (const Fixture& f : kFixtures) {
    const auto las = make_file(f.k, f.seed);
    const auto laz = io::encode_laz(las.data(), las.size(), "t.las", f.k.chunk);
    std::ofstream(test::fixture(f.name), std::ios::binary)
        .write(reinterpret_cast<const char*>(laz.data()), static_cast<std::streamsize>(laz.size()));
  }
}

}  // namespace
}  // namespace treerecon

#include <gtest/gtest.h>

#include <fstream>

#include "io/readers.h"
#include "las_builder.h"
#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace {

std::vector<test::LasPoint> georeferenced_points() {
  return {{512345.678, 5412345.678, 401.234, 100, 65535, 32768, 256},
          {512345.679, 5412345.677, 401.235, 200, 0, 512, 1024},
          {512350.000, 5412340.000, 399.999, 65535, 1000, 2000, 3000}};
}

PointCloud parse(const std::vector<std::uint8_t>& bytes) {
  return io::parse_las_point_cloud(bytes.data(), bytes.size(), "t.las");
}

TEST(Las, FormatsAndVersionsKeepMillimetres) {
  struct Case {
    int minor, format;
  };
  const std::vector<Case> cases = {{2, 0}, {2, 1}, {2, 2}, {2, 3}, {0, 0}, {3, 3}, {4, 0}, {4, 1},
                                   {4, 2}, {4, 3}, {4, 6}, {4, 7}, {4, 8}, {4, 10}};
  const auto pts = georeferenced_points();
  for (const Case& k : cases) {
    SCOPED_TRACE("LAS 1." + std::to_string(k.minor) + " format " + std::to_string(k.format));
    test::LasSpec spec;
    spec.minor = k.minor;
    spec.format = k.format;
    spec.offset[0] = 512000;
    spec.offset[1] = 5412000;
    spec.offset[2] = 0;
    const PointCloud c = parse(test::make_las(spec, pts));
    ASSERT_EQ(c.size(), 3u);
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_NEAR(c.world(i).x(), pts[i].x, 1e-4);
      EXPECT_NEAR(c.world(i).y(), pts[i].y, 1e-4);
      EXPECT_NEAR(c.world(i).z(), pts[i].z, 1e-4);
    }
    // 1 mm apart in the file stays 1 mm apart.
    EXPECT_NEAR(c.world(1).x() - c.world(0).x(), 0.001, 1e-5);
    EXPECT_EQ(c.intensity(), (std::vector<float>{100, 200, 65535}));
    const bool rgb = k.format == 2 || k.format == 3 || k.format == 5 || k.format >= 7;
    ASSERT_EQ(c.has_colors(), rgb);
    if (rgb) {
      // 16-bit colours (max > 255) are scaled down by 256.
      EXPECT_EQ(c.colors()[0], (Rgb8{255, 128, 1}));
      EXPECT_EQ(c.colors()[2], (Rgb8{3, 7, 11}));
    }
  }
}

TEST(Las, EightBitColoursStay) {
  test::LasSpec spec;
  spec.format = 2;
  const PointCloud c = parse(test::make_las(spec, {{1, 2, 3, 0, 255, 10, 0}, {0, 0, 0, 0, 7, 8, 9}}));
  EXPECT_EQ(c.colors()[0], (Rgb8{255, 10, 0}));
  EXPECT_EQ(c.colors()[1], (Rgb8{7, 8, 9}));
  EXPECT_EQ(c.origin(), Eigen::Vector3d::Zero());
  EXPECT_EQ(c.positions()[0], Eigen::Vector3f(1, 2, 3));
}

TEST(Las, ExtraBytesAndVlrsAreSkipped) {
  test::LasSpec spec;
  spec.minor = 4;
  spec.format = 6;
  spec.extra_bytes = 13;
  spec.vlr_bytes = 54 + 100;
  const PointCloud c = parse(test::make_las(spec, {{1, 2, 3, 5}, {4, 5, 6, 6}, {-7, 8, -9, 7}}));
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c.positions()[2], Eigen::Vector3f(-7, 8, -9));
  EXPECT_EQ(c.intensity()[2], 7.0f);
}

TEST(Las, ReadThroughDispatcher) {
  const std::string path = (test::temp_dir() / "t.las").string();
  test::LasSpec spec;
  spec.format = 3;
  const auto bytes = test::make_las(spec, {{1, 2, 3}});
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  EXPECT_EQ(read_point_cloud(path).size(), 1u);
}

TEST(Las, HeaderErrors) {
  auto error_of = [](std::vector<std::uint8_t> b, std::size_t at, std::uint8_t value) {
    b[at] = value;
    try {
      parse(b);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const auto good = test::make_las(test::LasSpec{}, {{1, 2, 3}});
  EXPECT_EQ(error_of(good, 24, 2), "t.las: LAS version 2.2 is not supported (1.0-1.4)");
  EXPECT_EQ(error_of(good, 94, 100), "t.las: LAS 1.2 header size 100 is too small (at least 227)");
  EXPECT_EQ(error_of(good, 105, 10), "t.las: point record length 10 is shorter than format 0 needs (20)");
  EXPECT_EQ(error_of(good, 107, 0), "t.las: no points (the header's point count is 0)");
  EXPECT_EQ(error_of(good, 96, 10), "t.las: offset to point data 10 lies inside the header (227 bytes)");
  // Scale 0: the coordinates would collapse.
  auto zero_scale = good;
  std::fill(zero_scale.begin() + 131, zero_scale.begin() + 139, 0);
  EXPECT_THROW(parse(zero_scale), InputError);
  // 1.4 without the 64-bit count in the header.
  test::LasSpec s14;
  s14.minor = 4;
  auto short_header = test::make_las(s14, {{1, 2, 3}});
  short_header[94] = 227 & 0xff;
  short_header[95] = 0;
  EXPECT_THROW(parse(short_header), InputError);
}

struct SharedLas {
  const char* name;
  std::size_t points;
};

TEST(Las, SharedRealClouds) {
  for (const SharedLas& f : {SharedLas{"clouds/archi_tree2.las", 58219}, SharedLas{"clouds/pytlidar_tree2.las", 73641}}) {
    const std::string path = test::shared_data(f.name);
    TREERECON_REQUIRE_SHARED(path);
    SCOPED_TRACE(path);
    const PointCloud c = read_point_cloud(path);
    EXPECT_EQ(c.size(), f.points);
    c.validate(path);
    const Eigen::Vector3f size = c.bounds().sizes();
    EXPECT_GT(size.maxCoeff(), 1.0f);
    EXPECT_LT(size.maxCoeff(), 100.0f);
    EXPECT_TRUE(c.has_intensity());
  }
}

}  // namespace
}  // namespace treerecon

namespace treerecon {
namespace {

// A real scan converted to PLY and XYZ and read back: same points, same world coordinates.
TEST(Las, SharedCloudConvertsToPlyAndXyz) {
  const std::string path = test::shared_data("clouds/pytlidar_tree2.las");
  TREERECON_REQUIRE_SHARED(path);
  const PointCloud c = read_point_cloud(path);
  const auto dir = test::temp_dir();
  for (const char* name : {"tree.ply", "tree.xyz"}) {
    SCOPED_TRACE(name);
    const std::string out = (dir / name).string();
    write_point_cloud(out, c);
    const PointCloud back = read_point_cloud(out);
    ASSERT_EQ(back.size(), c.size());
    double worst = 0;
    for (std::size_t i = 0; i < c.size(); ++i) worst = std::max(worst, (back.world(i) - c.world(i)).norm());
    EXPECT_LT(worst, 1e-5);  // well under a millimetre
  }
}

}  // namespace
}  // namespace treerecon

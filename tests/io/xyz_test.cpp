#include <gtest/gtest.h>

#include <fstream>

#include "io/formats.h"
#include "io/readers.h"
#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace {

PointCloud parse(const std::string& s, const ReadOptions& o = {}, ReadStats* stats = nullptr) {
  return io::parse_xyz_point_cloud(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), "t.xyz", o, stats);
}

std::string error_of(const std::string& s) {
  try {
    parse(s);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(Xyz, CommaHeaderColoursAndTextColumn) {
  const PointCloud c = read_point_cloud(test::fixture("xyz/comma_header.csv"));
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.positions()[0], Eigen::Vector3f(1.5f, 2.5f, 3.5f));
  EXPECT_EQ(c.positions()[1], Eigen::Vector3f(-1, -2, -3));
  ASSERT_TRUE(c.has_colors());
  EXPECT_EQ(c.colors()[0], (Rgb8{255, 128, 0}));
  EXPECT_FALSE(c.has_normals());
}

TEST(Xyz, TabsCommentsBlankLinesExtraColumns) {
  const PointCloud c = read_point_cloud(test::fixture("xyz/tabs.txt"));
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.positions()[1], Eigen::Vector3f(4, 5, 6));
  EXPECT_FALSE(c.has_colors());
}

TEST(Xyz, SixColumnsAreRgb) {
  const PointCloud c = read_point_cloud(test::fixture("xyz/six_columns.xyz"));
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.colors()[1], (Rgb8{40, 50, 60}));
  // Six columns that are not 0..255 integers (here normals) are ignored.
  const PointCloud n = parse("0 0 0 0.6 0 0.8\n1 1 1 0 0 1\n");
  EXPECT_FALSE(n.has_colors());
  EXPECT_FALSE(n.has_normals());
}

TEST(Xyz, SlashHeaderNormalsIntensityGeoreferenced) {
  const PointCloud c = read_point_cloud(test::fixture("xyz/header_slash.asc"));
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.origin(), Eigen::Vector3d(512346, 5412346, 400));
  EXPECT_NEAR(c.world(0).x(), 512345.678, 1e-6);
  EXPECT_NEAR(c.world(1).y(), 5412345.679, 1e-6);
  EXPECT_NEAR(c.world(1).z() - c.world(0).z(), 0.001, 1e-6);
  EXPECT_EQ(c.normals()[1], Eigen::Vector3f(0, 1, 0));
  EXPECT_EQ(c.intensity(), (std::vector<float>{12, 13}));
}

TEST(Xyz, SemicolonsAndCrLf) {
  const PointCloud c = read_point_cloud(test::fixture("xyz/semicolon_crlf.csv"));
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.positions()[1], Eigen::Vector3f(4, 5, 6));
}

TEST(Xyz, DecimalCommasAreRecognised) {
  // Semicolon-separated with decimal commas, and a header.
  PointCloud c = parse("X;Y;Z\n1,5;2,25;3\n-4,5;0,125;6\n");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.world(0), Eigen::Vector3d(1.5, 2.25, 3.0));
  EXPECT_EQ(c.world(1), Eigen::Vector3d(-4.5, 0.125, 6.0));
  // Blank-separated with decimal commas.
  c = parse("1,5 2,25 3\n4 5,5 6,75\n");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.world(1), Eigen::Vector3d(4.0, 5.5, 6.75));
  // Plain comma-separated stays three numbers, also with blanks after the commas.
  EXPECT_EQ(parse("1,5,2\n").world(0), Eigen::Vector3d(1, 5, 2));
  EXPECT_EQ(parse("1, 5, 2\n").world(0), Eigen::Vector3d(1, 5, 2));
}

TEST(Xyz, HeaderColumnsInAnyOrder) {
  const PointCloud c = parse("id z y x intensity\n7 3 2 1 0.5\n8 6 5 4 0.25\n");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.positions()[0], Eigen::Vector3f(1, 2, 3));
  EXPECT_EQ(c.intensity(), (std::vector<float>{0.5f, 0.25f}));
  // A header without x/y/z names: the first three columns.
  EXPECT_EQ(parse("Easting Northing Elevation\n1 2 3\n").positions()[0], Eigen::Vector3f(1, 2, 3));
  EXPECT_EQ(error_of("x y q\n1 2 3\n"), "t.xyz: header line names only some of the x, y, z columns (missing z)");
}

TEST(Xyz, ErrorsNameTheLine) {
  EXPECT_EQ(error_of("1 2 3\n\n# c\n4 5\n"), "t.xyz: line 4: expected 3 numbers, found 2");
  EXPECT_EQ(error_of("1,2,3\n4,x,6\n"), "t.xyz: line 2, column 2: 'x' is not a number");
  EXPECT_EQ(error_of("1 2 3\n1 2 nan\n"), "t.xyz: line 2: coordinate is not finite (nan)");
  EXPECT_EQ(error_of("1 2 3\n4 5 6e999\n"), "t.xyz: line 2: coordinate is not finite (inf)");
  EXPECT_EQ(error_of(""), "t.xyz: no points (the file is empty or holds only comments)");
  EXPECT_EQ(error_of("x y z\n"), "t.xyz: no points (the file holds only a header line)");
}

TEST(Xyz, TextColumnOnFirstLineIsNotAHeader) {
  const PointCloud c = parse("1 2 3 trunk\n4 5 6 leaf\n");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.positions()[0], Eigen::Vector3f(1, 2, 3));
}

TEST(Xyz, PointCountLineIsSkipped) {
  const PointCloud c = parse("2\n1 2 3 -10 255 255 255\n4 5 6 -12 0 0 0\n");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.positions()[1], Eigen::Vector3f(4, 5, 6));
}

TEST(Xyz, DropNonFinite) {
  ReadStats stats;
  const PointCloud c = parse("1 2 3\ninf 0 0\n4 5 nan\n7 8 9\n", ReadOptions{.drop_non_finite = true}, &stats);
  EXPECT_EQ(c.size(), 2u);
  EXPECT_EQ(stats.dropped_non_finite, 2u);
  ReadStats s2;
  const PointCloud d = read_point_cloud(test::fixture("bad/inf.xyz"), ReadOptions{.drop_non_finite = true}, &s2);
  EXPECT_EQ(d.size(), 1u);
  EXPECT_EQ(s2.dropped_non_finite, 1u);
}

TEST(Xyz, RoundTripIsExact) {
  PointCloud c;
  for (int i = 0; i < 500; ++i) {
    const float t = static_cast<float>(i);
    c.positions().emplace_back(0.1f * t, std::sin(t), -std::cos(t) * 1e-3f);
    c.normals().push_back(Eigen::Vector3f(std::cos(t), std::sin(t), 0.3f).normalized());
    c.colors().push_back({static_cast<std::uint8_t>(i % 256), 0, 255});
    c.intensity().push_back(t / 7.0f);
  }
  const auto dir = test::temp_dir();
  for (const char* name : {"c.xyz", "c.csv"}) {
    const std::string path = (dir / name).string();
    write_point_cloud(path, c);
    const PointCloud back = read_point_cloud(path);
    EXPECT_EQ(back.positions(), c.positions());
    EXPECT_EQ(back.normals(), c.normals());
    EXPECT_EQ(back.colors(), c.colors());
    EXPECT_EQ(back.intensity(), c.intensity());
  }
  // Plain x y z: no header line.
  PointCloud plain;
  plain.positions() = {{1, 2, 3}};
  const std::string path = (dir / "p.xyz").string();
  write_point_cloud(path, plain);
  const auto bytes = read_file_bytes(path);
  EXPECT_EQ(std::string(bytes.begin(), bytes.end()), "1 2 3\n");
}

TEST(Xyz, GeoreferencedWritesWorldCoordinates) {
  PointCloud c;
  c.set_origin({512000, 5412000, 0});
  c.add_world({512345.678, 5412345.678, 400.001});
  const std::string path = (test::temp_dir() / "g.xyz").string();
  write_point_cloud(path, c);
  const auto bytes = read_file_bytes(path);
  const std::string text(bytes.begin(), bytes.end());
  EXPECT_EQ(text.substr(0, 11), "512345.6780");
  const PointCloud back = read_point_cloud(path);
  EXPECT_LT((back.world(0) - c.world(0)).norm(), 1e-5);
}

TEST(Xyz, WriteUnknownExtension) {
  PointCloud c;
  c.positions() = {{1, 2, 3}};
  EXPECT_THROW(write_point_cloud((test::temp_dir() / "c.e57").string(), c), InputError);
}

// The layouts of the shared corpus's text clouds, in small: each must give its points and
// columns exactly.
TEST(Xyz, QuotedHeaderAsInVoxR) {
  // VoxR's .asc: the first line is a quoted "x" "y" "z" header.
  const PointCloud c = parse("\"x\" \"y\" \"z\"\n-0.21034623 -0.25578769 5.42987073\n0.5 0.25 5.41546642999998\n");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_NEAR(c.world(0).x(), -0.21034623, 1e-7);
  EXPECT_NEAR(c.world(1).z(), 5.41546642999998, 1e-6);
  EXPECT_FALSE(c.has_colors());
}

TEST(Xyz, TrailingSpacesAsInAdTreeTree30) {
  const PointCloud c = parse("-7.84009437017705 0.751827320387734 3.18708970796893 \n-7.5 0.5 3.5 \n1 2 3  \t\n");
  ASSERT_EQ(c.size(), 3u);
  EXPECT_NEAR(c.world(0).x(), -7.84009437017705, 1e-6);
  EXPECT_NEAR(c.world(2).z(), 3.0, 1e-6);
}

TEST(Xyz, NormalsAndClassColumnsAreIgnoredAsInGinkgo) {
  // x y z nx ny nz class, no header: position only (7 columns are not x y z r g b).
  const PointCloud c =
      parse("21.59031105 -3.78688526 3.22519016 0.85962443 -0.46040685 -0.22152058 1\n"
            "21.59039116 -3.78688526 3.22729588 0.89405601 -0.41208617 -0.17563840 0\n");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_NEAR(c.world(1).x(), 21.59039116, 1e-6);
  EXPECT_NEAR(c.world(1).z(), 3.22729588, 1e-6);
  EXPECT_FALSE(c.has_colors());
  EXPECT_FALSE(c.has_normals());
}

TEST(Xyz, RgbWrittenAsDecimalsAsInRyuPeach) {
  // x y z r g b with colours written as 228.0: still 0..255 integers, so r g b.
  const PointCloud c = parse("-1.536364189028242 -1.7086737888186019 0.4718106379495435 228.0 202.0 173.0\n"
                             "-1.221904189028242 -0.9243407888186019 2.9622106379495428 127.0 91.0 75.0\n");
  ASSERT_EQ(c.size(), 2u);
  ASSERT_TRUE(c.has_colors());
  EXPECT_EQ(c.colors()[0], (Rgb8{228, 202, 173}));
  EXPECT_EQ(c.colors()[1], (Rgb8{127, 91, 75}));
  EXPECT_NEAR(c.world(1).y(), -0.9243407888186019, 1e-6);
}

struct SharedXyz {
  const char* name;
  std::size_t points;
};

TEST(Xyz, SharedRealClouds) {
  for (const SharedXyz& f : {SharedXyz{"clouds/adtree_tree1.xyz", 11855}, SharedXyz{"clouds/adtree_tree13.xyz", 6992},
                             SharedXyz{"clouds/adtree_tiny.xyz", 245}, SharedXyz{"clouds/adtree_tree30.xyz", 10503},
                             SharedXyz{"clouds/voxr_tree.asc", 49054},
                             SharedXyz{"clouds/ginkgo_poplar_sapling.txt", 25825},
                             SharedXyz{"clouds/ryu_peach.xyz", 10000}}) {
    const std::string path = test::shared_data(f.name);
    TREERECON_REQUIRE_SHARED(path);
    SCOPED_TRACE(path);
    const PointCloud c = read_point_cloud(path);
    EXPECT_EQ(c.size(), f.points);
    c.validate(path);
    const Aabb3f b = c.bounds();
    const Eigen::Vector3f size = b.sizes();
    // A single tree: a metre (the sapling) to a few tens of metres across.
    EXPECT_GT(size.maxCoeff(), 1.0f);
    EXPECT_LT(size.maxCoeff(), 100.0f);
  }
}

}  // namespace
}  // namespace treerecon

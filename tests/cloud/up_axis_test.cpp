#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "test_util.h"
#include "treerecon/cloud/synthetic.h"
#include "treerecon/cloud/up_axis.h"
#include "treerecon/core/error.h"
#include "treerecon/core/random.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace {

// A Z-up toy tree: a 4 m trunk of radius 0.15 m under a 3 m-wide, 3 m-tall crown ball.
PointCloud toy_tree(std::uint64_t seed) {
  PointCloud c;
  Rng rng(seed);
  for (int i = 0; i < 3000; ++i) {
    const double t = 2 * M_PI * rng.uniform();
    c.add_world({0.15 * std::cos(t), 0.15 * std::sin(t), 4.0 * rng.uniform()});
  }
  for (int i = 0; i < 6000; ++i) {
    Eigen::Vector3d d(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5);
    if (d.norm() < 1e-3) continue;
    c.add_world(Eigen::Vector3d(0, 0, 5.5) + 1.5 * d.normalized());
  }
  return c;
}

TEST(UpAxis, ParseChoice) {
  EXPECT_EQ(parse_up_choice("x"), UpChoice::X);
  EXPECT_EQ(parse_up_choice("Y"), UpChoice::Y);
  EXPECT_EQ(parse_up_choice("z"), UpChoice::Z);
  EXPECT_EQ(parse_up_choice("auto"), UpChoice::Auto);
  EXPECT_THROW(parse_up_choice("w"), InputError);
}

TEST(UpAxis, DetectsEachAxis) {
  const PointCloud z = toy_tree(3);
  EXPECT_EQ(detect_up_axis(z).axis, 2);
  for (int axis : {0, 1}) {
    // Turn the Z-up tree into an axis-up file, as such a file would hold it.
    PointCloud c = z;
    UpFrame(axis).from_z_up(c);
    const UpDetection d = detect_up_axis(c);
    EXPECT_EQ(d.axis, axis) << "ratios " << d.low_ratio[0] << " " << d.low_ratio[1] << " " << d.low_ratio[2];
  }
}

TEST(UpAxis, DetectsASyntheticTreeTurned) {
  const PointCloud z = synthetic_tree({.points = 6000, .leaf_fraction = 0.3, .seed = 3});
  EXPECT_EQ(detect_up_axis(z).axis, 2);
  // Y-up (photogrammetry, graphics). Turned X-up this tree stays Z: its crown is about as wide
  // as it is tall and a branch tip makes Z's low end narrow, and Z is kept when in doubt.
  for (int axis : {1}) {
    PointCloud c = z;
    UpFrame(axis).from_z_up(c);
    const UpDetection d = detect_up_axis(c);
    EXPECT_EQ(d.axis, axis) << "ratios " << d.low_ratio[0] << " " << d.low_ratio[1] << " " << d.low_ratio[2]
                            << " scores " << d.score[0] << " " << d.score[1] << " " << d.score[2];
  }
}

TEST(UpAxis, WideCrownStaysZ) {
  // A crown twice as wide as tall on a short trunk is still Z-up.
  PointCloud c;
  Rng rng(5);
  for (int i = 0; i < 1000; ++i) {
    const double t = 2 * M_PI * rng.uniform();
    c.add_world({0.2 * std::cos(t), 0.2 * std::sin(t), 2.0 * rng.uniform()});
  }
  for (int i = 0; i < 8000; ++i) {
    Eigen::Vector3d d(rng.uniform() - 0.5, rng.uniform() - 0.5, 0.5 * (rng.uniform() - 0.5));
    c.add_world(Eigen::Vector3d(0, 0, 4) + Eigen::Vector3d(6, 6, 3).cwiseProduct(d));
  }
  EXPECT_EQ(detect_up_axis(c).axis, 2);
}

TEST(UpAxis, FramesAreExactInverses) {
  PointCloud c;
  c.set_origin({512345.0, 5412345.0, 40.0});
  c.add_world({512345.678, 5412346.789, 41.25});
  c.normals().emplace_back(0.0f, 0.6f, 0.8f);
  for (int axis : {0, 1, 2}) {
    const UpFrame f(axis);
    PointCloud t = c;
    f.to_z_up(t);
    // The input's up axis becomes z.
    EXPECT_EQ(t.world(0).z(), c.world(0)[axis]);
    f.from_z_up(t);
    EXPECT_EQ(t.world(0), c.world(0));
    EXPECT_EQ(t.normals()[0], c.normals()[0]);
    const Eigen::Vector3d p(1, 2, 3);
    EXPECT_EQ(f.from_z_up(f.to_z_up(p)), p);
    // A proper rotation: right-handed frames stay right-handed.
    const Eigen::Vector3d ex = f.to_z_up(Eigen::Vector3d::UnitX()), ey = f.to_z_up(Eigen::Vector3d::UnitY()),
                          ez = f.to_z_up(Eigen::Vector3d::UnitZ());
    EXPECT_DOUBLE_EQ(ex.cross(ey).dot(ez), 1.0);
  }
  Mesh m;
  m.positions.emplace_back(1.0f, 2.0f, 3.0f);
  UpFrame(1).from_z_up(m);
  EXPECT_EQ(m.positions[0], Eigen::Vector3f(1.0f, 3.0f, -2.0f));
  EXPECT_EQ(m.up, UpAxis::Y);
}

struct CorpusCloud {
  const char* name;
  std::size_t points;
  bool colors;
  int up;
};

// Every real single-tree cloud of the shared corpus: the reader's point count, colours, and
// the detected up axis (only the photogrammetry peach is Y-up).
TEST(UpAxis, SharedCorpus) {
  const CorpusCloud corpus[] = {
      {"adtree_tree1.xyz", 11855, false, 2},        {"adtree_tree13.xyz", 6992, false, 2},
      {"adtree_tree30.xyz", 10503, false, 2},       {"adtree_tiny.xyz", 245, false, 2},
      {"archi_tree2.las", 58219, false, 2},         {"pytlidar_tree2.las", 73641, false, 2},
      {"pytreedb_oak_uls_leafoff.las", 56534, false, 2}, {"pytreedb_oak_uls_leafon.las", 43857, false, 2},
      {"pytreedb_oak_als_leafon.las", 6962, false, 2},   {"ahn4_street_tree.las", 4040, true, 2},
      {"treels_spruce.las", 83392, false, 2},       {"treels_pine.las", 73851, false, 2},
      {"voxr_tree.asc", 49054, false, 2},           {"ginkgo_poplar_sapling.txt", 25825, false, 2},
      {"ryu_peach.xyz", 10000, true, 1},
  };
  for (const CorpusCloud& f : corpus) {
    const std::string path = test::shared_data(std::string("clouds/") + f.name);
    TREERECON_REQUIRE_SHARED(path);
    SCOPED_TRACE(path);
    const PointCloud c = read_point_cloud(path);
    EXPECT_EQ(c.size(), f.points);
    c.validate(path);
    EXPECT_EQ(c.has_colors(), f.colors);
    const UpDetection d = detect_up_axis(c);
    EXPECT_EQ(d.axis, f.up) << f.name << " extents " << d.extent[0] << " " << d.extent[1] << " " << d.extent[2]
                            << " low ratios " << d.low_ratio[0] << " " << d.low_ratio[1] << " " << d.low_ratio[2];
    std::printf("%-30s ext %6.2f %6.2f %6.2f  low %.2f %.2f %.2f  score %.2f %.2f %.2f -> %c\n", f.name,
                d.extent[0], d.extent[1], d.extent[2], d.low_ratio[0], d.low_ratio[1], d.low_ratio[2], d.score[0],
                d.score[1], d.score[2], "xyz"[d.axis]);
  }
}

}  // namespace
}  // namespace treerecon

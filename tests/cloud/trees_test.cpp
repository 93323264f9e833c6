// Several trees in one scan (cloud/trees.h): synthetic stands of known count, a low fork that
// is one tree, and the shared single trees (never several) and plots (always several).
#include "treerecon/cloud/trees.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "test_util.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace {

constexpr double kPi = std::numbers::pi;

// A stem of radius r from (at, z0) along `dir` for `length` (surface points, ~2 cm apart).
void add_stem(PointCloud& c, std::mt19937& rng, Eigen::Vector3d at, Eigen::Vector3d dir, double r,
              double length) {
  std::uniform_real_distribution<double> u(0, 1);
  dir.normalize();
  const Eigen::Vector3d e1 = dir.unitOrthogonal(), e2 = dir.cross(e1);
  const int n = static_cast<int>(2 * kPi * r * length / (0.02 * 0.02));
  for (int i = 0; i < n; ++i) {
    const double a = 2 * kPi * u(rng);
    c.add_world(at + dir * (length * u(rng)) + r * (std::cos(a) * e1 + std::sin(a) * e2));
  }
}

void add_crown(PointCloud& c, std::mt19937& rng, Eigen::Vector3d centre, double radius, int n) {
  std::normal_distribution<double> g(0, 1);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d(g(rng), g(rng), g(rng));
    c.add_world(centre + radius * d.normalized());
  }
}

void add_ground(PointCloud& c, std::mt19937& rng, double half, int n) {
  std::uniform_real_distribution<double> u(-half, half), z(-0.02, 0.02);
  for (int i = 0; i < n; ++i) c.add_world({u(rng), u(rng), z(rng)});
}

TEST(TreesDetect, ThreeTrunksOnGround) {
  std::mt19937 rng(1);
  PointCloud c;
  add_ground(c, rng, 6.0, 40000);
  const Eigen::Vector2d at[] = {{-3.5, -2.0}, {0.4, 0.3}, {3.0, 3.5}};
  for (const auto& p : at) {
    add_stem(c, rng, {p.x(), p.y(), 0}, {0, 0, 1}, 0.15, 8.0);
    add_crown(c, rng, {p.x(), p.y(), 8.5}, 1.8, 5000);
  }
  const TreeDetection d = detect_trees(c);
  ASSERT_EQ(d.count(), 3u);
  EXPECT_EQ(d.kind, TreeDetection::Kind::Trunks);
  EXPECT_TRUE(d.several());
  const Eigen::Vector2d mid = d.trees[d.nearest_centre];
  EXPECT_NEAR(mid.x(), 0.4, 0.1);
  EXPECT_NEAR(mid.y(), 0.3, 0.1);
  // The Voronoi cut keeps the middle tree's stem and drops the others'.
  const std::vector<bool> keep = tree_points(c, d, d.nearest_centre);
  for (std::size_t i = 0; i < c.size(); ++i) {
    const Eigen::Vector2d p(c.positions()[i].x(), c.positions()[i].y());
    if (c.positions()[i].z() > 0.5 && c.positions()[i].z() < 8.0) {
      if ((p - at[1]).norm() < 0.2) {
        EXPECT_TRUE(keep[i]);
      }
      if ((p - at[0]).norm() < 0.2 || (p - at[2]).norm() < 0.2) {
        EXPECT_FALSE(keep[i]);
      }
    }
  }
}

TEST(TreesDetect, TwoTrunksWithoutGround) {
  std::mt19937 rng(2);
  PointCloud c;
  add_stem(c, rng, {0, 0, 0}, {0, 0, 1}, 0.2, 10.0);
  add_stem(c, rng, {3, 1, 0.3}, {0.05, 0, 1}, 0.12, 7.0);
  const TreeDetection d = detect_trees(c);
  EXPECT_EQ(d.count(), 2u);
}

// One tree forking at 0.8 m into two stems leaning 20 degrees apart each way: one tree.
TEST(TreesDetect, LowForkIsOneTree) {
  std::mt19937 rng(3);
  PointCloud c;
  add_ground(c, rng, 4.0, 20000);
  add_stem(c, rng, {0, 0, 0}, {0, 0, 1}, 0.2, 0.8);
  const double t = std::tan(20 * kPi / 180);
  add_stem(c, rng, {0, 0, 0.8}, {t, 0, 1}, 0.15, 6.0);
  add_stem(c, rng, {0, 0, 0.8}, {-t, 0, 1}, 0.15, 6.0);
  add_crown(c, rng, {0, 0, 7}, 3.0, 8000);
  const TreeDetection d = detect_trees(c);
  EXPECT_EQ(d.count(), 1u);
  EXPECT_FALSE(d.several());
  EXPECT_EQ(tree_points(c, d, 0), std::vector<bool>(c.size(), true));
}

// Airborne view: crowns only (no trunk points), two tall crowns with a gap, one with two leaders.
TEST(TreesDetect, SeparateCrownsWithoutTrunks) {
  std::mt19937 rng(4);
  PointCloud c;
  add_ground(c, rng, 10.0, 3000);
  add_crown(c, rng, {-4, 0, 15}, 3.0, 3000);
  add_crown(c, rng, {4.5, 0, 14}, 3.0, 3000);
  EXPECT_EQ(detect_trees(c).count(), 2u);
  EXPECT_EQ(detect_trees(c).kind, TreeDetection::Kind::Crowns);
  PointCloud one;
  add_ground(one, rng, 10.0, 3000);
  add_crown(one, rng, {-1.0, 0, 15}, 3.0, 3000);
  add_crown(one, rng, {1.5, 0, 14.5}, 3.0, 3000);  // two leaders of one crown, no dip between
  EXPECT_EQ(detect_trees(one).count(), 1u);
}

TEST(TreesDetect, YUpIsOneTree) {
  PointCloud c;
  c.add_world({0, 0, 0});
  c.set_up(UpAxis::Y);
  EXPECT_FALSE(detect_trees(c).several());
}

class TreesSharedSingle : public ::testing::TestWithParam<const char*> {};

// Single trees (leaf-on crowns, clipped stems, airborne, small saplings) are never several.
// ryu_peach.xyz is left out: it is Y-up in normalised units, which an .xyz file cannot say, so
// it is read as Z-up and its crown's lower limbs look like two trunks.
TEST_P(TreesSharedSingle, NeverSeveral) {
  const std::string path = test::shared_data(std::string("clouds/") + GetParam());
  TREERECON_REQUIRE_SHARED(path);
  const TreeDetection d = detect_trees(read_point_cloud(path));
  EXPECT_LE(d.count(), 1u) << d.kind_name();
  std::printf("%s: %zu %s\n", GetParam(), d.count(), d.kind_name());
}

INSTANTIATE_TEST_SUITE_P(Real, TreesSharedSingle,
                         ::testing::Values("adtree_tiny.xyz", "adtree_tree1.xyz",
                                           "adtree_tree13.xyz", "adtree_tree30.xyz",
                                           "ahn4_street_tree.las", "archi_tree2.las",
                                           "ginkgo_poplar_sapling.txt", "pytlidar_tree2.las",
                                           "pytreedb_oak_als_leafon.las",
                                           "pytreedb_oak_uls_leafoff.las",
                                           "pytreedb_oak_uls_leafon.las", "treels_pine.las",
                                           "treels_spruce.las", "voxr_tree.asc"));

class TreesSharedPlot : public ::testing::TestWithParam<const char*> {};

TEST_P(TreesSharedPlot, Several) {
  const std::string path = test::shared_data(std::string("plots/") + GetParam());
  TREERECON_REQUIRE_SHARED(path);
  const TreeDetection d = detect_trees(read_point_cloud(path));
  EXPECT_GE(d.count(), 2u) << d.kind_name();
  std::printf("%s: %zu %s\n", GetParam(), d.count(), d.kind_name());
}

INSTANTIATE_TEST_SUITE_P(Real, TreesSharedPlot,
                         ::testing::Values("treels_pine_plot.las", "lidr_forest_plot.las"));

}  // namespace
}  // namespace treerecon

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "treerecon/cloud/filters.h"
#include "treerecon/cloud/ground.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/cloud/synthetic.h"

namespace treerecon {
namespace {

struct Scene {
  std::vector<Eigen::Vector3f> points;
  std::size_t tree_points = 0;  // the first ones; the rest is ground
  double spacing = 0;
};

Scene tree_on_slope(double slope_deg, bool with_ground) {
  SyntheticTreeOptions o;
  o.points = 15000;
  o.trunk_height = 3.0;
  o.noise = 0.002;
  Scene s;
  s.points = synthetic_tree(o).positions();
  s.tree_points = s.points.size();
  if (with_ground) {
    const auto g = synthetic_ground(2.5, slope_deg, 0.03, o.trunk_radius, 0.002, 5);
    s.points.insert(s.points.end(), g.begin(), g.end());
  }
  KdTree tree(s.points);
  s.spacing = estimate_spacing(tree);
  return s;
}

TEST(Ground, SlopeRemovedTrunkKept) {
  const double slope = 15.0;
  Scene s = tree_on_slope(slope, true);
  GroundOptions go;
  go.spacing = s.spacing;
  std::vector<bool> keep(s.points.size(), true);
  const GroundResult g = remove_ground(s.points, go, keep);
  ASSERT_TRUE(g.found) << g.reason;
  EXPECT_NEAR(g.slope_deg, slope, 0.5);
  std::size_t ground_left = 0;
  for (std::size_t i = s.tree_points; i < s.points.size(); ++i) ground_left += keep[i] ? 1 : 0;
  const std::size_t ground = s.points.size() - s.tree_points;
  EXPECT_LE(static_cast<double>(ground_left), 0.01 * static_cast<double>(ground)) << ground_left << " of " << ground;
  // Tree points more than 1 cm above the true ground (z = y tan(slope)) are kept.
  const double tan_s = std::tan(slope * std::numbers::pi / 180.0);
  std::size_t above = 0, kept = 0, base_above = 0, base_kept = 0;
  for (std::size_t i = 0; i < s.tree_points; ++i) {
    const auto& p = s.points[i];
    const double h = (p.z() - p.y() * tan_s) * std::cos(slope * std::numbers::pi / 180.0);
    if (h <= 0.01) continue;
    ++above;
    kept += keep[i] ? 1 : 0;
    if (h < 0.2) {  // the trunk base, inside the removal band
      ++base_above;
      base_kept += keep[i] ? 1 : 0;
    }
  }
  EXPECT_GE(static_cast<double>(kept), 0.99 * static_cast<double>(above));
  ASSERT_GT(base_above, 50u);
  EXPECT_GE(static_cast<double>(base_kept), 0.99 * static_cast<double>(base_above)) << base_kept << " of " << base_above;
}

TEST(Ground, FlatGround) {
  Scene s = tree_on_slope(0.0, true);
  GroundOptions go;
  go.spacing = s.spacing;
  std::vector<bool> keep(s.points.size(), true);
  const GroundResult g = remove_ground(s.points, go, keep);
  ASSERT_TRUE(g.found) << g.reason;
  EXPECT_LT(g.slope_deg, 0.5);
  std::size_t ground_left = 0;
  for (std::size_t i = s.tree_points; i < s.points.size(); ++i) ground_left += keep[i] ? 1 : 0;
  EXPECT_LE(static_cast<double>(ground_left), 0.01 * static_cast<double>(s.points.size() - s.tree_points));
}

TEST(Ground, TreeWithoutGroundKeepsItsBase) {
  Scene s = tree_on_slope(0.0, false);
  GroundOptions go;
  go.spacing = s.spacing;
  std::vector<bool> keep(s.points.size(), true);
  const GroundResult g = remove_ground(s.points, go, keep);
  EXPECT_FALSE(g.found);
  EXPECT_FALSE(g.reason.empty());
  EXPECT_EQ(g.removed, 0u);
  EXPECT_EQ(std::count(keep.begin(), keep.end(), false), 0);
}

TEST(Ground, SteepPlaneIsNotGround) {
  Scene s = tree_on_slope(45.0, true);
  GroundOptions go;
  go.spacing = s.spacing;
  std::vector<bool> keep(s.points.size(), true);
  const GroundResult g = remove_ground(s.points, go, keep);
  EXPECT_FALSE(g.found && g.slope_deg > 30.0);
}

}  // namespace
}  // namespace treerecon

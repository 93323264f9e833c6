// The crown fills the volume (issue #4): the grown tree's front silhouette against a drawn mask
// and against the volume, leaves kept inside the volume, the space-colonization fill.
#include <gtest/gtest.h>

#include <cmath>

#include "growth/growth_test_util.h"
#include "treerecon/growth/growth.h"
#include "treerecon/growth/parameters.h"
#include "treerecon/growth/preview.h"
#include "treerecon/image/image.h"
#include "treerecon/sdf/volume.h"

namespace treerecon {
namespace {

// A drawn tree: an elliptical crown on a straight trunk, white on black, root at the bottom.
Mask drawn_tree_mask() {
  Mask m(240, 300);
  for (int y = 0; y < m.height; ++y) {
    for (int x = 0; x < m.width; ++x) {
      const double ex = (x + 0.5 - 120) / 90.0, ey = (y + 0.5 - 110) / 80.0;
      const bool crown = ex * ex + ey * ey <= 1.0;
      const bool trunk = x >= 112 && x < 128 && y >= 170 && y < 290;
      m.set(x, y, crown || trunk);
    }
  }
  return m;
}

TEST(GrowthFill, GrownTreeMatchesADrawnMask) {
  // What `treerecon image` measures: mask -> volume -> oak in summer -> front silhouette of
  // branches and leaves in the mask's own frame -> IoU against the mask.
  const Mask mask = drawn_tree_mask();
  VolumeOptions vo;
  vo.height_m = 10.0;
  const Volume v = build_volume(mask, vo, "drawn");
  GrowthVolume gv;
  gv.distance = [&v](const Eigen::Vector3d& p) { return v.distance(p); };
  gv.bounds = v.bounds();
  gv.height = v.height();
  gv.trunk_radius = v.trunk_radius();
  const GrowthParameters p = load_species("oak");
  const GrownTree t = grow_tree(gv, p, foliage_options(p, gv.height), Season::Summer, 1);
  const double s = v.scale_m_per_px;
  ASSERT_GT(s, 0);
  ViewBox box;
  box.x_min = -v.source.axis_px * s;
  box.x_max = (mask.width - v.source.axis_px) * s;
  box.y_max = v.source.root_row_px * s;
  box.y_min = (v.source.root_row_px - mask.height) * s;
  std::vector<std::uint8_t> tree = rasterize_front_silhouette(t.foliage, box, mask.width, mask.height);
  rasterize_skeleton_front_silhouette(t.skeleton, box, mask.width, mask.height, tree);
  const double iou = silhouette_iou(tree, mask.pixels);
  EXPECT_GE(iou, 0.90);  // the target is 0.85; a clean drawn ellipse does better
  // Nearly nothing of the tree lies outside the drawn tree.
  std::size_t both = 0, in_tree = 0;
  for (std::size_t i = 0; i < tree.size(); ++i) {
    both += (tree[i] && mask.pixels[i]) ? 1 : 0;
    in_tree += tree[i] ? 1 : 0;
  }
  EXPECT_GE(static_cast<double>(both) / static_cast<double>(in_tree), 0.97);
}

TEST(GrowthFill, PresetsFillTheirVolumeSilhouette) {
  // The preset check of issue #4 (summer IoU against the volume >= 0.85) for the preset that
  // missed it worst before (pine 0.783; now 0.878). Seed 1, as shipped; oak is checked in
  // growth_test.cpp, all seven over 24 runs in bench/growth_bench (BM_PresetFill), kept out of
  // the Debug suite for time.
  const GrowthVolume vol = test::ellipsoid_volume();
  for (const auto& [name, target] : {std::pair<const char*, double>{"pine", 0.85}}) {
    const GrowthParameters p = load_species(name);
    const GrownTree t = grow_tree(vol, p, foliage_options(p, vol.height), Season::Summer, 1);
    EXPECT_GE(t.fill.iou, target) << name;
    EXPECT_GE(t.fill.covered_fraction, target) << name;
  }
}

TEST(GrowthFill, LeavesStayInsideTheVolume) {
  // Cards are turned into the boundary's tangent plane and shrunk: (almost) no corner is out,
  // and those that are stay within a sliver of a leaf.
  const GrowthVolume vol = test::ellipsoid_volume();
  GrowthParameters p = load_species("pine");
  p.internode_length *= 2;
  const FoliageOptions fo = foliage_options(p, vol.height);
  const GrownTree t = grow_tree(vol, p, fo, Season::Summer, 3);
  ASSERT_GT(t.foliage.positions.size(), 4000u);
  const double card = fo.leaf_size * vol.height / 10.0 * 1.15;
  std::size_t out = 0;
  double worst = 0;
  for (const Eigen::Vector3f& v : t.foliage.positions) {
    const Eigen::Vector3d q = v.cast<double>();
    const double d = std::max(vol.distance(q), q.y() - vol.height);
    if (d > 1e-6) ++out;
    worst = std::max(worst, d);
  }
  EXPECT_LT(static_cast<double>(out), 0.01 * static_cast<double>(t.foliage.positions.size()));
  EXPECT_LT(worst, 0.2 * card);
  // Without clipping (a distance that is never positive) the same leaves poke out far more.
  FoliageOptions loose = fo;
  loose.clip_distance = [](const Eigen::Vector3d&) { return -1e9; };
  Rng rng(3 ^ 0x9e3779b97f4a7c15ULL);
  const Mesh free_leaves = make_foliage(t.skeleton, loose, Season::Summer, rng);
  ASSERT_EQ(free_leaves.positions.size(), t.foliage.positions.size());  // same cards, only moved
  std::size_t free_out = 0;
  for (const Eigen::Vector3f& v : free_leaves.positions) {
    const Eigen::Vector3d q = v.cast<double>();
    if (std::max(vol.distance(q), q.y() - vol.height) > 1e-6) ++free_out;
  }
  EXPECT_GT(free_out, 10 * out);
}

TEST(GrowthFill, SpaceColonizationFillsTheGapsAndStaysInside) {
  // Maple with 1.5x internodes (a third of the internodes, for a fast test): the cycles cover
  // 0.75 of the volume's silhouette, the fill brings it to 0.89.
  const GrowthVolume vol = test::ellipsoid_volume();
  GrowthParameters p = load_species("maple");
  p.internode_length *= 1.5;
  const FoliageOptions fo = foliage_options(p, vol.height);
  const GrownTree with = grow_tree(vol, p, fo, Season::Summer, 1);
  p.fill_cycles = 0;
  const GrownTree without = grow_tree(vol, p, fo, Season::Summer, 1);
  EXPECT_EQ(without.stats.fill_internodes, 0);
  EXPECT_GT(with.stats.fill_internodes, 100);
  EXPECT_GT(with.stats.fill_points, 0);
  EXPECT_EQ(with.stats.internodes, static_cast<int>(with.skeleton.size()) - 1);
  EXPECT_GT(with.stats.internodes, without.stats.internodes);
  EXPECT_GT(with.fill.covered_fraction, without.fill.covered_fraction + 0.08);
  // Every node the fill grew is inside the volume and below its height.
  for (std::size_t i = 1; i < with.skeleton.size(); ++i) {
    const Eigen::Vector3d& q = with.skeleton.node(static_cast<int>(i)).position;
    EXPECT_LE(vol.distance(q), 0.0) << "node " << i;
    EXPECT_LE(q.y(), vol.height) << "node " << i;
  }
}

}  // namespace
}  // namespace treerecon

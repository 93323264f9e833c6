// The mask -> tree mechanism on synthetic silhouettes with known trunks, leans, stems and lines.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "treerecon/core/error.h"
#include "treerecon/growth/foliage.h"
#include "treerecon/growth/parameters.h"
#include "treerecon/growth/preview.h"
#include "treerecon/growth/silhouette_tree.h"

namespace treerecon {
namespace {

struct Drawing {
  int w, h;
  std::vector<std::uint8_t> px;
  Drawing(int width, int height) : w(width), h(height), px(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), 0) {}
  bool at(int x, int y) const { return px[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)] != 0; }
  // Pixels whose centre is within r of the segment a-b.
  void capsule(double ax, double ay, double bx, double by, double r) {
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const double px_ = x + 0.5, py = y + 0.5, dx = bx - ax, dy = by - ay;
        const double t = std::clamp(((px_ - ax) * dx + (py - ay) * dy) / std::max(1e-12, dx * dx + dy * dy), 0.0, 1.0);
        if (std::hypot(px_ - ax - t * dx, py - ay - t * dy) <= r) px[static_cast<std::size_t>(y) * w + x] = 255;
      }
  }
  void disk(double cx, double cy, double r) { capsule(cx, cy, cx, cy, r); }
  // Bottom row of the drawing, for the frame.
  int bottom() const {
    for (int y = h - 1; y >= 0; --y)
      for (int x = 0; x < w; ++x)
        if (at(x, y)) return y;
    return -1;
  }
  int top() const {
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        if (at(x, y)) return y;
    return -1;
  }
};

struct Grown {
  SilhouetteTree tree;
  SilhouetteFrame frame;
};

Grown grow(const Drawing& d, Season season = Season::Summer, std::uint64_t seed = 1) {
  const int top = d.top(), bottom = d.bottom();
  const double height_m = 10.0;
  SilhouetteFrame f;
  f.scale_m_per_px = height_m / (bottom - top + 1);
  f.axis_px = d.w / 2.0;
  f.root_row_px = bottom + 1;
  GrowthParameters params;
  FoliageOptions fo = foliage_options(params, height_m);
  SilhouetteTreeOptions so;
  so.seed = seed;
  so.season = season;
  return {grow_silhouette_tree({d.w, d.h, &d.px}, f, params, fo, so, "test.png"), f};
}

// Front silhouette IoU of the tree (tubes as capsules, leaf cards) against the drawing.
double front_iou(const Drawing& d, const Grown& g) {
  const double s = g.frame.scale_m_per_px;
  ViewBox box;
  box.x_min = -g.frame.axis_px * s;
  box.x_max = (d.w - g.frame.axis_px) * s;
  box.y_max = g.frame.root_row_px * s;
  box.y_min = (g.frame.root_row_px - d.h) * s;
  std::vector<std::uint8_t> img = rasterize_front_silhouette(g.tree.foliage, box, d.w, d.h);
  rasterize_skeleton_front_silhouette(g.tree.skeleton, box, d.w, d.h, img);
  return silhouette_iou(img, d.px);
}

// Image pixel of a skeleton position.
Eigen::Vector2d to_px(const Grown& g, const Eigen::Vector3d& p) {
  return {p.x() / g.frame.scale_m_per_px + g.frame.axis_px, g.frame.root_row_px - p.y() / g.frame.scale_m_per_px};
}

TEST(SilhouetteTree, DistanceTransformIsExact) {
  const int w = 7, h = 5;
  std::vector<std::uint8_t> site(static_cast<std::size_t>(w * h), 0);
  site[static_cast<std::size_t>(2 * w + 1)] = 1;  // (1, 2)
  const auto d = squared_distance_transform(site, w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) EXPECT_FLOAT_EQ(d[static_cast<std::size_t>(y * w + x)], static_cast<float>((x - 1) * (x - 1) + (y - 2) * (y - 2)));
}

TEST(SilhouetteTree, ThinningLeavesAOnePixelLine) {
  const int w = 60, h = 20;
  std::vector<std::uint8_t> img(static_cast<std::size_t>(w * h), 0);
  for (int y = 8; y < 13; ++y)
    for (int x = 5; x < 55; ++x) img[static_cast<std::size_t>(y * w + x)] = 1;
  thin_zhang_suen(img, w, h);
  for (int x = 10; x < 50; ++x) {
    int n = 0;
    for (int y = 0; y < h; ++y) n += img[static_cast<std::size_t>(y * w + x)] ? 1 : 0;
    EXPECT_EQ(n, 1) << "column " << x;
  }
}

TEST(SilhouetteTree, LeaningTrunkKeepsItsWidthAndLean) {
  // Trunk 20 px wide leaning right (50 px over 200 px), a round crown on top.
  Drawing d(320, 420);
  d.capsule(120, 419, 170, 220, 10);
  d.disk(175, 140, 85);
  for (int x = 0; x < d.w; ++x)
    for (int y = 410; y < 420; ++y) d.px[static_cast<std::size_t>(y * d.w + x)] = 0;  // flat cut foot
  const Grown g = grow(d);
  EXPECT_FALSE(g.tree.wood.crown_only);
  EXPECT_NEAR(g.tree.wood.trunk_width_px, 20.0, 0.25 * 20.0);
  EXPECT_GT(g.tree.wood.trunk_lean, 0.12);
  EXPECT_LT(g.tree.wood.trunk_lean, 0.4);
  // The root sits under the drawn foot, not under the crown.
  EXPECT_NEAR(g.tree.wood.root_px, 120 + 50.0 * 9 / 200, 6.0);
  EXPECT_GT(g.tree.twigs, 20);
  EXPECT_GT(g.tree.leaf_cards, 100);
  EXPECT_GT(front_iou(d, g), 0.8);
}

TEST(SilhouetteTree, TwoStemsFromOneRoot) {
  Drawing d(400, 420);
  d.capsule(200, 419, 110, 170, 9);
  d.capsule(200, 419, 290, 170, 9);
  d.disk(100, 120, 70);
  d.disk(300, 120, 70);
  const Grown g = grow(d);
  EXPECT_EQ(g.tree.wood.stems, 2);
  EXPECT_NEAR(g.tree.wood.trunk_width_px, 18.0 * 1.4, 0.5 * 18.0);  // the two stems' union near the root
  EXPECT_GT(front_iou(d, g), 0.8);
}

TEST(SilhouetteTree, CrownOnlyGetsAnAllometricTrunkAndAWarning) {
  Drawing d(300, 300);
  d.disk(150, 150, 110);
  const Grown g = grow(d);
  EXPECT_TRUE(g.tree.wood.crown_only);
  ASSERT_FALSE(g.tree.warnings.empty());
  EXPECT_NE(g.tree.warnings.front().find("no trunk"), std::string::npos) << g.tree.warnings.front();
  // The trunk starts below the crown, under its centre, as wide as the allometry says.
  const auto& root = g.tree.skeleton.node(g.tree.skeleton.root());
  EXPECT_LT(root.position.y(), 0.0);
  EXPECT_NEAR(to_px(g, root.position).x(), 150.0, 2.0);
  EXPECT_NEAR(g.tree.wood.trunk_width_px, 0.06 * 220, 2.0);
  EXPECT_GT(front_iou(d, g), 0.8);
}

TEST(SilhouetteTree, LeaflessYHasTubesWhereTheLinesAre) {
  Drawing d(300, 420);
  d.capsule(150, 419, 150, 260, 10);
  d.capsule(150, 260, 70, 90, 6);
  d.capsule(150, 260, 230, 90, 6);
  const Grown g = grow(d, Season::Winter);
  EXPECT_EQ(g.tree.foliage.triangle_count(), 0u);
  EXPECT_LT(g.tree.wood.crown_pixels, g.tree.wood.wood_pixels / 50);  // all wood: no foliage mass
  EXPECT_EQ(g.tree.wood.stems, 1);  // a fork at 38 % of the height is a fork into limbs
  // Every node lies on the drawing, and both limb ends are reached.
  bool left = false, right = false;
  for (const auto& nd : g.tree.skeleton.nodes()) {
    const Eigen::Vector2d p = to_px(g, nd.position);
    const int x = std::clamp(static_cast<int>(p.x()), 0, d.w - 1), y = std::clamp(static_cast<int>(p.y()), 0, d.h - 1);
    EXPECT_TRUE(d.at(x, y) || d.at(std::min(x + 1, d.w - 1), y) || d.at(std::max(x - 1, 0), y)) << p.transpose();
    left = left || (p - Eigen::Vector2d(70, 90)).norm() < 12;
    right = right || (p - Eigen::Vector2d(230, 90)).norm() < 12;
  }
  EXPECT_TRUE(left);
  EXPECT_TRUE(right);
  EXPECT_NEAR(g.tree.wood.trunk_width_px, 20.0, 5.0);
  EXPECT_GT(front_iou(d, g), 0.8);
}

TEST(SilhouetteTree, EvenWidthLinesAreCentredToTheSubPixel) {
  // A leafless T drawn with lines exactly 2 px wide: the medial axis runs on one of the two middle
  // pixels, so uncorrected the tubes are half a pixel off and 1.5 px wide. Trunk: columns
  // 150-151 (centre x = 151.0, pixel edges at integers); limb: rows 120-121 (centre y = 121.0), x 60-240.
  Drawing d(300, 420);
  for (int y = 122; y < 420; ++y)
    for (int x = 150; x < 152; ++x) d.px[static_cast<std::size_t>(y * d.w + x)] = 255;
  for (int y = 120; y < 122; ++y)
    for (int x = 60; x < 240; ++x) d.px[static_cast<std::size_t>(y * d.w + x)] = 255;
  const Grown g = grow(d, Season::Winter);
  int trunk = 0, limb = 0;
  for (const auto& nd : g.tree.skeleton.nodes()) {
    const Eigen::Vector2d p = to_px(g, nd.position);
    const double r_px = nd.radius / g.frame.scale_m_per_px;
    if (p.y() > 160 && p.y() < 380) {  // trunk, away from the foot and the junction
      EXPECT_NEAR(p.x(), 151.0, 0.2) << p.transpose();
      EXPECT_NEAR(r_px, 1.0, 0.2) << p.transpose();
      ++trunk;
    } else if (std::abs(p.x() - 151.0) > 20 && p.x() > 70 && p.x() < 230) {  // limb
      EXPECT_NEAR(p.y(), 121.0, 0.2) << p.transpose();
      EXPECT_NEAR(r_px, 1.0, 0.2) << p.transpose();
      ++limb;
    }
  }
  EXPECT_GT(trunk, 10);
  EXPECT_GT(limb, 10);
  EXPECT_GT(front_iou(d, g), 0.85);
}

TEST(SilhouetteTree, SmallTreeInALargeFrame) {
  Drawing d(1920, 1080);
  d.capsule(1700, 1000, 1700, 975, 2.5);
  d.disk(1700, 962, 14);
  const Grown g = grow(d);
  // A 52 px tree: leaf cards are under 2 px there, so the bound is lower than for large trees.
  EXPECT_GT(front_iou(d, g), 0.6);
  EXPECT_NEAR(g.tree.wood.trunk_width_px, 5.0, 1.5);
  EXPECT_FALSE(g.tree.wood.crown_only);
}

TEST(SilhouetteTree, SameSeedSameTreeOtherSeedOtherLeaves) {
  Drawing d(200, 260);
  d.capsule(100, 259, 100, 150, 6);
  d.disk(100, 100, 60);
  const Grown a = grow(d, Season::Summer, 5), b = grow(d, Season::Summer, 5), c = grow(d, Season::Summer, 6);
  ASSERT_EQ(a.tree.skeleton.size(), b.tree.skeleton.size());
  for (std::size_t i = 0; i < a.tree.skeleton.size(); ++i)
    EXPECT_EQ(a.tree.skeleton.nodes()[i].position, b.tree.skeleton.nodes()[i].position);
  EXPECT_EQ(a.tree.foliage.positions, b.tree.foliage.positions);
  EXPECT_NE(a.tree.foliage.positions, c.tree.foliage.positions);
}

TEST(SilhouetteTree, EmptyAndFlatSilhouettesGiveClearErrors) {
  Drawing empty(50, 50);
  EXPECT_THROW(grow_silhouette_tree({50, 50, &empty.px}, {0.1, 25, 50}, GrowthParameters{}, FoliageOptions{}, {}, "e.png"),
               InputError);
  Drawing flat(50, 50);
  flat.capsule(5, 20, 45, 20, 2);
  EXPECT_THROW(grow_silhouette_tree({50, 50, &flat.px}, {0.1, 25, 50}, GrowthParameters{}, FoliageOptions{}, {}, "f.png"),
               InputError);
}

}  // namespace
}  // namespace treerecon

// The one-call pipelines (pipeline.h) on tiny synthetic inputs with known answers.
#include "treerecon/pipeline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "treerecon/cloud/synthetic.h"
#include "treerecon/core/error.h"

namespace treerecon {
namespace {

// A drawn tree: a trunk 12 px wide under an elliptic crown, standing on the bottom row.
Mask drawn_tree(int w = 160, int h = 240) {
  Mask m(w, h);
  const double cx = w / 2.0, cy = h * 0.38, rx = w * 0.4, ry = h * 0.33;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double dx = (x - cx) / rx, dy = (y - cy) / ry;
      const bool crown = dx * dx + dy * dy <= 1.0;
      const bool trunk = std::abs(x - cx) <= 6 && y > cy;
      m.set(x, y, crown || trunk);
    }
  return m;
}

SyntheticTreeOptions small_tree() {
  SyntheticTreeOptions o;
  o.points = 6000;
  o.branches = 4;
  o.trunk_radius = 0.15;
  o.trunk_height = 3.0;
  o.seed = 3;
  return o;
}

TEST(PipelinePhoto, DrawnMaskGivesATreeWithItsSilhouette) {
  PhotoOptions o;
  o.volume.height_m = 8.0;
  o.grow.measure = true;
  o.grow.lod = true;
  const PhotoTree t = tree_from_mask(drawn_tree(), o, "drawn");
  ASSERT_TRUE(t.mask.has_value());
  EXPECT_EQ(t.mask->mode, "mask");
  EXPECT_NEAR(t.volume.height(), 8.0, 0.5);
  ASSERT_EQ(t.lods.size(), 3u);
  EXPECT_GT(t.lods[0].triangle_count(), t.lods[1].triangle_count());
  EXPECT_GT(t.lods[1].triangle_count(), t.lods[2].triangle_count());
  EXPECT_GT(t.tree.skeleton.size(), 10u);
  ASSERT_TRUE(t.iou_mask.has_value());
  // The silhouette model's front view is the mask (growth/silhouette_tree.h).
  EXPECT_GE(*t.iou_mask, 0.6);
  // No Report* given: the call's own report holds its stages and metrics.
  EXPECT_GT(t.report.seconds("growth"), 0.0);
  EXPECT_EQ(t.report.metrics()["lod"]["0"]["triangles"], t.lods[0].triangle_count());
}

TEST(PipelinePhoto, SameSeedSameTreeOtherSeedOtherTree) {
  PhotoOptions o;
  o.grow.model = TreeModel::Silhouette;
  const Mask m = drawn_tree(120, 180);
  const PhotoTree a = tree_from_mask(m, o), b = tree_from_mask(m, o);
  o.grow.seed = 2;
  const PhotoTree c = tree_from_mask(m, o);
  ASSERT_EQ(a.lods.size(), 1u);
  EXPECT_EQ(a.lods[0].positions, b.lods[0].positions);
  EXPECT_NE(a.lods[0].positions, c.lods[0].positions);
}

TEST(PipelinePhoto, TwoDrawnTreesAreGrownAndTheWarningReachesTheListener) {
  const Mask one = drawn_tree(120, 180);
  Mask two(260, 180);
  for (int y = 0; y < 180; ++y)
    for (int x = 0; x < 120; ++x) two.set(x, y, one.at(x, y)), two.set(x + 135, y, one.at(x, y));
  std::vector<std::string> warnings;
  Progress progress(Progress::Output::None);
  progress.set_warning_listener([&](const std::string& w) { warnings.push_back(w); });
  const PhotoTree t = tree_from_mask(two, PhotoOptions{}, "two.png", progress);
  EXPECT_EQ(t.others.size(), 1u);
  bool said = false;
  for (const auto& w : warnings) said = said || w.find("two.png: the mask shows 2 trees") != std::string::npos;
  EXPECT_TRUE(said) << ::testing::PrintToString(warnings);
  EXPECT_EQ(progress.warnings(), warnings);
}

TEST(PipelinePhoto, EmptyMaskIsAnInputErrorNamingTheSource) {
  try {
    (void)tree_from_mask(Mask(64, 64), PhotoOptions{}, "blank.png");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "blank.png");
  }
  EXPECT_THROW((void)tree_from_mask(Mask(), PhotoOptions{}, "none"), InputError);
}

TEST(PipelinePhoto, CancelledBeforeTheWorkThrowsCancelled) {
  Progress p(Progress::Output::None);
  p.cancel();
  EXPECT_THROW((void)tree_from_mask(drawn_tree(), PhotoOptions{}, "drawn", p), Cancelled);
}

TEST(PipelinePhoto, ThinFoliageKeepsEveryStepthCardScaledAboutItsCentre) {
  Mesh leaves;
  for (int c = 0; c < 10; ++c) {
    const auto b = static_cast<std::uint32_t>(leaves.positions.size());
    for (int k = 0; k < 4; ++k)
      leaves.positions.emplace_back(static_cast<float>(10 * c + (k == 1 || k == 2)), static_cast<float>(k >= 2), 0.0f);
    leaves.indices.insert(leaves.indices.end(), {b, b + 1, b + 2, b, b + 2, b + 3});
  }
  const Mesh t = thin_foliage(leaves, 4);  // cards 0, 4, 8
  ASSERT_EQ(t.vertex_count(), 12u);
  ASSERT_EQ(t.triangle_count(), 6u);
  // Card 4 spans x 40..41 around its centre 40.5; scaled by sqrt(4) = 2: 39.5..41.5.
  EXPECT_FLOAT_EQ(t.positions[4].x(), 39.5f);
  EXPECT_FLOAT_EQ(t.positions[5].x(), 41.5f);
  EXPECT_FLOAT_EQ(t.positions[6].y(), 1.5f);
}

TEST(PipelinePhoto, OtherTreesOfADrawnMaskAreFound) {
  Mask raw(200, 120), kept(200, 120);
  for (int y = 20; y < 120; ++y)
    for (int x = 0; x < 200; ++x) {
      if (x >= 20 && x < 60) raw.set(x, y, true), kept.set(x, y, true);
      if (x >= 120 && x < 150 && y >= 50) raw.set(x, y, true);  // 70 px tall, same ground
      if (x >= 180 && x < 190 && y >= 100) raw.set(x, y, true);  // 20 px: too small
    }
  const std::vector<Mask> others = other_trees_in_mask(raw, kept);
  ASSERT_EQ(others.size(), 1u);
  EXPECT_EQ(others[0].count(), 30u * 70u);
}

TEST(PipelineCloud, SyntheticTreeGivesItsStemRadius) {
  CloudOptions o;
  o.leaves = false;
  o.up = UpChoice::Z;  // known (its wide branches would make the detection guess)
  const CloudTree t = tree_from_cloud(synthetic_tree(small_tree()), o, "synthetic");
  ASSERT_GT(t.cylinders.size(), 3u);
  EXPECT_GT(t.mesh.triangle_count(), 100u);
  EXPECT_TRUE(t.frame.identity());
  ASSERT_TRUE(std::isfinite(t.summary.dbh));
  EXPECT_NEAR(t.summary.dbh, 0.30, 0.03);  // trunk radius 0.15 m
  EXPECT_FALSE(t.error_map.has_value());
  EXPECT_EQ(t.classes.classes.size(), t.cleaned.size());
  EXPECT_TRUE(t.report.metrics().contains("qsm"));
}

TEST(PipelineCloud, YUpScanInDecimetresIsAnsweredInMetresInItsFrame) {
  PointCloud y_up = synthetic_tree(small_tree());
  Progress progress(Progress::Output::None);
  // Z up -> Y up, in decimetres.
  for (auto& q : y_up.positions()) q = 10.0f * Eigen::Vector3f(q.x(), q.z(), -q.y());
  CloudOptions o;
  o.leaves = false;
  o.up = UpChoice::Y;
  o.metres_per_unit = 0.1;
  const CloudTree t = tree_from_cloud(std::move(y_up), o, "scan.xyz", progress);
  EXPECT_EQ(t.frame.up_axis(), 1);
  EXPECT_NEAR(t.summary.dbh, 0.30, 0.03);  // trunk radius 0.15 m, as in metres and Z up
  // The mesh is in the input's frame: tall along Y.
  Eigen::Vector3f lo = t.mesh.positions[0], hi = lo;
  for (const auto& q : t.mesh.positions) lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
  EXPECT_GT(hi.y() - lo.y(), 2.0f * (hi.z() - lo.z()));
}

TEST(PipelineCloud, CancelledAndBadOptionsThrowTyped) {
  Progress p(Progress::Output::None);
  p.cancel();
  EXPECT_THROW((void)tree_from_cloud(synthetic_tree(small_tree()), CloudOptions{}, "c", p), Cancelled);
  CloudOptions bad;
  bad.segments = 2;
  EXPECT_THROW((void)tree_from_cloud(synthetic_tree(small_tree()), bad, "c"), InputError);
}

}  // namespace
}  // namespace treerecon

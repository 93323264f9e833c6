#include "treerecon/skeleton/skeletonize.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/core/random.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/skeleton/compare.h"
#include "treerecon/skeleton/synthetic_tree.h"

namespace treerecon {
namespace {

// A modest fixture so the Debug suite stays fast; bench/skeleton_bench.cpp measures 80k points.
const SyntheticTree& small_tree() {
  static const SyntheticTree t = [] {
    SyntheticTreeOptions o;
    o.points = 12000;
    o.seed = 7;
    o.origin = {500000.0, 5000000.0, 300.0};  // georeferenced: positions stay relative
    return make_synthetic_tree(o);
  }();
  return t;
}

void expect_one_tree(const Skeleton& s) {
  EXPECT_NO_THROW(s.validate("skeleton"));
  EXPECT_EQ(s.preorder().size(), s.size());  // everything reachable from the one root
}

TEST(Skeletonize, GraphMethodRecoversSyntheticAxes) {
  const auto& t = small_tree();
  Report report;
  SkeletonOptions o;
  o.method = SkeletonMethod::Graph;
  const Skeleton s = skeletonize(t.cloud, "synthetic", o, Progress::silent(), report);
  expect_one_tree(s);
  const SkeletonAccuracy acc = compare_to_axes(s, t.axes, 0.05, 0.01, 0.01);
  std::printf("graph: recall %.3f precision %.3f nodes %zu tips %d\n", acc.recall, acc.precision, s.size(), s.tip_count());
  EXPECT_GE(acc.recall, 0.95);
  EXPECT_GE(acc.precision, 0.95);
  // The root is the trunk base, in world coordinates.
  const Eigen::Vector3d base = s.node(s.root()).position - t.cloud.origin();
  EXPECT_LT(Eigen::Vector2d(base.x(), base.y()).norm(), 0.05);
  EXPECT_LT(std::abs(base.z()), 0.05);
  // Trunk radius 0.15 m: the nodes near 1 m height.
  for (const auto& n : s.nodes()) {
    const Eigen::Vector3d p = n.position - t.cloud.origin();
    if (p.z() > 0.8 && p.z() < 1.2) EXPECT_NEAR(n.radius, 0.15, 0.03);
  }
}

TEST(Skeletonize, L1MethodRecoversSyntheticAxes) {
  const auto& t = small_tree();
  Report report;
  SkeletonOptions o;
  o.method = SkeletonMethod::L1;
  const Skeleton s = skeletonize(t.cloud, "synthetic", o, Progress::silent(), report);
  expect_one_tree(s);
  const SkeletonAccuracy acc = compare_to_axes(s, t.axes, 0.05, 0.01, 0.01);
  std::printf("l1: recall %.3f precision %.3f nodes %zu tips %d\n", acc.recall, acc.precision, s.size(), s.tip_count());
  EXPECT_GE(acc.recall, 0.95);
  EXPECT_GE(acc.precision, 0.95);
}

}  // namespace
}  // namespace treerecon

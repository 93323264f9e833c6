// Branch bases (skeleton_graph.cpp, straighten_junctions): a trunk with one lateral branch, where
// path-length bins mix the trunk's ring with the branch base. Known answer: the branch axis
// starts on the trunk axis at z = 0.7 m, 25 degrees above the horizontal. One fixture (seed 4);
// bench/skeleton_bench.cpp measures the spread over seeds on full trees.
#include <gtest/gtest.h>

#include "treerecon/cloud/filters.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/skeleton/compare.h"
#include "treerecon/skeleton/graph_skeleton.h"
#include "treerecon/skeleton/skeleton_graph.h"
#include "treerecon/skeleton/synthetic_tree.h"

namespace treerecon {
namespace {

struct JunctionCase {
  SyntheticAxisTree tree;
  KdTree index;
  double spacing = 0;
  double step = 0;
  SkeletonGraph graph;
};

const JunctionCase& junction_case() {
  static const JunctionCase c = [] {
    JunctionCase j;
    SyntheticAxisTreeOptions o;
    o.points = 20000;   // about the benchmark's density (8 k points per m^2)
    o.trunk_height = 2.0;
    o.first_order = 1;  // one branch: r 0.08 m, 1.4 m long, from (0, 0, 0.7)
    o.second_order = 0;
    o.seed = 4;
    j.tree = make_synthetic_axis_tree(o);
    j.index.build(j.tree.cloud.positions());
    j.spacing = estimate_spacing(j.index);
    j.step = std::max(4 * j.spacing, static_cast<double>(j.tree.cloud.bounds().diagonal().norm()) / 150);
    GraphSkeletonOptions go;
    go.bin_width = j.step;
    j.graph = graph_skeleton(j.tree.cloud.positions(), j.index, j.spacing, go);
    return j;
  }();
  return c;
}

// Recall of one axis piece [a + t0 d, a + t1 d] of `axis`.
double piece_recall(const Skeleton& s, const AxisSegment& axis, double t0, double t1) {
  const Eigen::Vector3d d = (axis.b - axis.a).normalized();
  const AxisSegment piece{axis.a + t0 * d, axis.a + t1 * d, axis.radius};
  return compare_to_axes(s, {piece}, 0.05, 0.01, 0.01).recall;
}

TEST(SkeletonJunction, BranchBaseAndParentAxisAreRecovered) {
  const JunctionCase& c = junction_case();
  ASSERT_EQ(c.tree.axes.size(), 3u);
  const AxisSegment& trunk = c.tree.axes[0];  // z 0 .. 1.2
  const AxisSegment& branch = c.tree.axes[2];
  ASSERT_NEAR(branch.a.z(), 0.7, 1e-9);
  FinishOptions fo;
  fo.node_spacing = c.step;
  const Skeleton s = finish_skeleton(c.graph, c.tree.cloud, c.index, fo, "junction");
  // The base of the branch inside and just outside the trunk (0 .. 0.35 m) and the trunk
  // around the junction (z 0.4 .. 1.0) lie within 5 cm of the skeleton.
  EXPECT_GE(piece_recall(s, branch, 0.0, 0.35), 0.95);
  EXPECT_GE(piece_recall(s, trunk, 0.4, 1.0), 0.99);
}

TEST(SkeletonJunction, WithoutTheRebuildTheBaseIsLost) {
  // The same graph without the junction rebuild: the branch's first nodes run along the
  // trunk's surface and the trunk axis bends towards the branch.
  const JunctionCase& c = junction_case();
  FinishOptions fo;
  fo.node_spacing = c.step;
  fo.straighten = false;
  const Skeleton s = finish_skeleton(c.graph, c.tree.cloud, c.index, fo, "junction");
  EXPECT_LT(piece_recall(s, c.tree.axes[2], 0.0, 0.35), 0.8);
  EXPECT_LT(piece_recall(s, c.tree.axes[0], 0.4, 1.0), 0.95);
}

}  // namespace
}  // namespace treerecon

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
  // around the junction (z 0.4 .. 1.0) lie within 5 cm of the skeleton. On this seed 33 of 35
  // base samples (the rest within 5.2 cm); over seeds 1-10 the base recall spreads from 0.2 to
  // 1.0 (mean 0.61) and the trunk's from 0.68 to 1.0 (docs/skeleton.md, known limits).
  EXPECT_GE(piece_recall(s, branch, 0.0, 0.35), 0.9);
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

namespace treerecon {
namespace {

// Spur pruning by reach: a trunk (r 0.15 m, z 0 .. 2 m) with two chains leaving it at z = 1 m,
// both 0.45 m long. One runs up along the trunk's surface (0.13 m from the axis, as when a
// ring of points splits into arcs); the other sticks out horizontally. Only the second is a
// branch; by length alone both would be kept.
TEST(SkeletonSpurs, ChainsAlongTheParentSurfaceArePrunedBranchesKept) {
  const double r = 0.15, step = 0.05;
  PointCloud cloud;
  for (int i = 0; i <= 200; ++i)
    for (int k = 0; k < 36; ++k) {
      const double a = k * 2 * M_PI / 36, z = i * 0.01;
      cloud.add_world(Eigen::Vector3d(r * std::cos(a), r * std::sin(a), z));
    }
  for (int i = 0; i <= 60; ++i)  // the real branch's surface, r 0.04, along +x
    for (int k = 0; k < 12; ++k) {
      const double a = k * 2 * M_PI / 12, x = r + i * 0.01;
      cloud.add_world(Eigen::Vector3d(x, 0.04 * std::cos(a), 1.0 + 0.04 * std::sin(a)));
    }
  KdTree index;
  index.build(cloud.positions());
  SkeletonGraph g;
  auto add = [&](const Eigen::Vector3d& p, int parent) {
    g.nodes.push_back(p);
    const int id = static_cast<int>(g.nodes.size()) - 1;
    if (parent >= 0) g.edges.push_back({id, parent, (p - g.nodes[static_cast<std::size_t>(parent)]).norm()});
    return id;
  };
  int prev = -1, junction = -1;
  for (int i = 0; i <= 40; ++i) {
    prev = add(Eigen::Vector3d(0, 0, i * step), prev);
    if (i == 20) junction = prev;
  }
  // Along the surface: from the junction out to 0.13 m, then up and around the trunk.
  prev = junction;
  for (int i = 1; i <= 9; ++i) {
    const double a = 0.4 * i, rad = std::min(0.13, 0.05 * i);
    prev = add(Eigen::Vector3d(rad * std::cos(a + M_PI), rad * std::sin(a + M_PI), 1.0 + 0.035 * i), prev);
  }
  // Out: horizontally to x = 0.45 m.
  prev = junction;
  for (int i = 1; i <= 9; ++i) prev = add(Eigen::Vector3d(0.05 * i, 0, 1.0), prev);
  FinishOptions fo;
  fo.node_spacing = step;
  fo.straighten = false;
  fo.extend = false;
  const Skeleton s = finish_skeleton(g, cloud, index, fo, "spurs");
  EXPECT_EQ(s.tip_count(), 2);  // the trunk top and the real branch
  double reach_x = 0, reach_side = 0;
  for (const auto& n : s.nodes()) {
    const Eigen::Vector3d p = n.position - cloud.origin();
    reach_x = std::max(reach_x, p.x());
    reach_side = std::max(reach_side, std::hypot(std::min(p.x(), 0.0), p.y()));
  }
  EXPECT_GT(reach_x, 0.4);
  EXPECT_LT(reach_side, 0.03);
}

}  // namespace
}  // namespace treerecon

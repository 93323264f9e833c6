// `treerecon cloud`: the fitted skeleton follows the points (issue #15) when most of a crown's
// points are leaves, so that the wood alone is sparse and gappy (the leaf-on drone oak: 1,197
// of 43,623 points wood); the fitted skeleton's support is reported as
// fit/skeleton_off_points_share and fit/skeleton_point_coverage (skeleton/compare.h).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include <nlohmann/json.hpp>

#include "test_util.h"
#include "treerecon/core/random.h"
#include "treerecon/fit/fit.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/skeleton/compare.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

// Known answer: a stem line of points (x -0.5..0), then a shallow arc of points
// z = 0.4 x (1 - x) (x 0..1, 10 cm high at its middle), and a lone cluster at (0, 0.6, 0). The
// skeleton runs straight along the stem (one node with a kept circle), across the arc's chord
// (a bridge: 10 cm from the points at its middle) and to the lone cluster (a gap of 60 cm in
// the scan, no point to follow). The pull must lead the chord along the arc, leave the kept
// node and the gap alone, and keep one slice per node.
TEST(PullToPoints, ABridgeFollowsTheArcAGapStaysAKeptNodeStays) {
  PointCloud cloud;
  Rng rng(3);
  auto jitter = [&] { return Eigen::Vector3d(0, rng.uniform(-0.005, 0.005), rng.uniform(-0.005, 0.005)); };
  for (double x = -0.5; x < 0.0; x += 0.01) cloud.add_world(Eigen::Vector3d(x, 0, 0) + jitter());
  for (double x = 0.0; x <= 1.0; x += 0.01) cloud.add_world(Eigen::Vector3d(x, 0, 0.4 * x * (1 - x)) + jitter());
  for (int i = 0; i < 20; ++i) cloud.add_world(Eigen::Vector3d(0, 0.6, 0) + 2.0 * jitter());
  Skeleton sk;
  const int root = sk.add_node({-0.5, 0, 0}, 0.01, -1);
  const int kept = sk.add_node({-0.25, 0, 0.003}, 0.01, root);
  const int fork = sk.add_node({0, 0, 0}, 0.01, kept);
  const int tip = sk.add_node({1, 0, 0}, 0.01, fork);
  const int lone = sk.add_node({0, 0.6, 0}, 0.01, fork);
  FitResult fit;
  fit.skeleton = sk;
  fit.slices.resize(sk.size());
  fit.slices[static_cast<std::size_t>(kept)].verdict = SweepVerdict::Kept;
  const SkeletonSupport before = skeleton_support(fit.skeleton, cloud);
  // The chord's middle 70 % (0.4 x (1 - x) > 5 cm) and the gap's middle (60 cm - 2 x 5 cm).
  EXPECT_NEAR(before.off_points_share, (0.7 + 0.5) / 2.1, 0.05);

  const PullStats st = pull_to_points(fit, cloud);
  const Skeleton& out = fit.skeleton;
  ASSERT_EQ(fit.slices.size(), out.size());
  EXPECT_NO_THROW(out.validate("pulled"));
  EXPECT_GE(st.inserted, 1u);
  // The new nodes are on the arc's points, all between the fork and the tip.
  for (std::size_t i = sk.size(); i < out.size(); ++i) {
    const Eigen::Vector3d& p = out.node(static_cast<int>(i)).position;
    EXPECT_GT(p.x(), 0.0);
    EXPECT_LT(p.x(), 1.0);
    EXPECT_NEAR(p.z(), 0.4 * p.x() * (1 - p.x()), 0.01) << i;
    EXPECT_FALSE(fit.slices[i].sampled);
  }
  // The kept circle's centre (within 5 cm of the stem's points) did not move; the tip's chain
  // still reaches the root through the new nodes.
  EXPECT_TRUE(out.node(kept).position == sk.node(kept).position);
  int hops = 0;
  for (int id = tip; id != root && hops < 100; id = out.node(id).parent) ++hops;
  EXPECT_EQ(hops, 3 + static_cast<int>(st.inserted));
  EXPECT_EQ(out.node(lone).parent, fork);  // the gap is not split
  const SkeletonSupport after = skeleton_support(out, cloud);
  // Only the gap is left off the points: 50 cm of 0.6 + 0.5 + ~1.05 m.
  EXPECT_NEAR(after.off_points_share, 0.5 / after.length, 0.02);
}

constexpr int kStemPoints = 1500, kBranchPoints = 200, kLeaves = 80, kLeafPoints = 20;

// A stem (r 8 cm, 3 m) with four branches (r 2.5 cm, 1.8 m long), each sparsely scanned and
// wrapped in leaves: 5 x 5 cm planar patches scattered within ~12 cm of its outer two thirds.
// The classification reads the branches' few bark points among the leaves as leaf.
void write_leafy_crown(const fs::path& path) {
  Rng rng(5);
  std::ofstream out(path);
  auto put = [&](const Eigen::Vector3d& p) { out << p.x() << " " << p.y() << " " << p.z() << "\n"; };
  auto cylinder = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r, int n) {
    const Eigen::Vector3d d = (b - a).normalized(), u = d.unitOrthogonal(), v = d.cross(u);
    for (int i = 0; i < n; ++i) {
      const double t = rng.uniform(0.0, (b - a).norm()), phi = rng.uniform(0.0, 2 * std::numbers::pi);
      const Eigen::Vector3d noise(rng.normal(0, 0.002), rng.normal(0, 0.002), rng.normal(0, 0.002));
      put(a + t * d + r * (std::cos(phi) * u + std::sin(phi) * v) + noise);
    }
  };
  cylinder({0, 0, 0}, {0, 0, 3.0}, 0.08, kStemPoints);
  constexpr double kLeafSpread = 0.12, kLeafHalf = 0.025;
  const double start[4][2] = {{1.4, 0.0}, {1.8, 1.6}, {2.2, 3.2}, {2.6, 4.7}};  // height, azimuth
  for (const auto& [z, azimuth] : start) {
    const Eigen::Vector3d a(0, 0, z), b(1.6 * std::cos(azimuth), 1.6 * std::sin(azimuth), z + 0.8);
    cylinder(a, b, 0.025, kBranchPoints);
    const Eigen::Vector3d from = a + 0.3 * (b - a);
    for (int leaf = 0; leaf < kLeaves; ++leaf) {
      const Eigen::Vector3d c = from + rng.uniform() * (b - from) +
                                Eigen::Vector3d(rng.normal(0, kLeafSpread), rng.normal(0, kLeafSpread), rng.normal(0, kLeafSpread));
      const Eigen::Vector3d n = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
      const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u);
      for (int i = 0; i < kLeafPoints; ++i) put(c + rng.uniform(-kLeafHalf, kLeafHalf) * u + rng.uniform(-kLeafHalf, kLeafHalf) * v);
    }
  }
}

TEST(CloudSkeleton, FollowsThePointsWhenTheBranchesLookLikeLeaves) {
  constexpr double kCrownOffLimit = 0.03;
  const fs::path d = test::temp_dir();
  const fs::path cloud = d / "leafy_crown.xyz";
  write_leafy_crown(cloud);
  const auto r = test::run_cli("cloud " + cloud.string() + " -o " + (d / "t.obj").string() + " --skeleton-out " +
                               (d / "s.json").string() + " --report " + (d / "r.json").string() + " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto m = read_json(d / "r.json")["metrics"];
  // The failure mode is there: most of the branches' bark points are classed leaf (wood = the
  // stem's points and a few more).
  EXPECT_LT(m["classes"]["wood"].get<int>(), kStemPoints + 2 * kBranchPoints);
  // The fitted skeleton runs through the points (wood and leaves): 1.5 % of its length off them,
  // no node off them (release, 2026-12-17). Before the pull the wood-only skeleton bridged the
  // leaf-hidden branches: 7.9 % off, 16 of 163 nodes off (main's binary on this fixture).
  EXPECT_LE(m["fit"]["skeleton_off_points_share"].get<double>(), kCrownOffLimit);
  EXPECT_GT(m["fit"]["pulled_to_points"].get<int>() + m["fit"]["inserted_on_points"].get<int>(), 0);
  // Every node lies within max(5 cm, 2 r) of a point.
  const Skeleton s = read_skeleton((d / "s.json").string());
  const PointCloud points = read_point_cloud(cloud.string());
  for (const SkeletonNode& n : s.nodes()) {
    double best = INFINITY;
    for (std::size_t i = 0; i < points.size(); ++i) best = std::min(best, (points.world(i) - n.position).norm());
    EXPECT_LE(best, std::max(0.05, 2 * n.radius) + 1e-6) << n.position.transpose();
  }
}

// A shared leaf-on scan (AdTree's tree 13, 6,992 points, sparse wood among leaves), whole: a
// thinned drone oak fell back to fitting every point, so it tests nothing stable.
TEST(CloudSkeleton, LeafyAdTreeScanStaysCloserToThePoints) {
  const std::string path = test::shared_data("clouds/adtree_tree13.xyz");
  TREERECON_REQUIRE_SHARED(path);
  const fs::path d = test::temp_dir();
  const auto r = test::run_cli("cloud " + path + " -o " + (d / "t.obj").string() + " --report " +
                               (d / "r.json").string() + " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto m = read_json(d / "r.json")["metrics"];
  // Measured (release, 2026-12-17, docs/real-scans.md): 15.1 % of the fitted skeleton's length
  // off the points, 21.7 % of the points near it; without the pull 31.0 % and 18.9 %.
  EXPECT_LE(m["fit"]["skeleton_off_points_share"].get<double>(), 0.2);
  EXPECT_GE(m["fit"]["skeleton_point_coverage"].get<double>(), 0.2);
}

}  // namespace
}  // namespace treerecon

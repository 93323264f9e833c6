// pull_to_points (fit/fit.h, src/fit/pull.cpp): an edge off the points that the splits cannot
// mend (the gap is deeper than gap_factor x the tolerance) follows the points when they lead
// round the gap, and stays as it is when nothing does (issue #15).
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
#include "treerecon/skeleton/compare.h"

namespace treerecon {
namespace {

// Known answer: a limb bent into a half circle of radius 0.3 m (points every 1 cm, x 0..0.6,
// up to z = 0.3), and the skeleton's straight edge across its chord (a wood-only join across
// the bend: 30 cm = 6 tolerances from the points at its middle, so no split mends it), plus a
// lone cluster 0.6 m off with nothing between (a gap of the scan itself). The chord must be
// replaced by nodes on the half circle, every edge of it on the points; the gap's edge stays.
TEST(PullToPoints, AJoinAcrossABendFollowsThePointsAGapStays) {
  PointCloud cloud;
  Rng rng(5);
  auto jitter = [&] { return Eigen::Vector3d(0, rng.uniform(-0.004, 0.004), rng.uniform(-0.004, 0.004)); };
  constexpr double kBend = 0.3;  // m, the half circle's radius
  for (double x = -0.4; x < 0.0; x += 0.01) cloud.add_world(Eigen::Vector3d(x, 0, 0) + jitter());
  for (int k = 0; k <= 94; ++k) {
    const double a = std::numbers::pi * k / 94.0;
    cloud.add_world(Eigen::Vector3d(kBend - kBend * std::cos(a), 0, kBend * std::sin(a)) + jitter());
  }
  for (int i = 0; i < 20; ++i) cloud.add_world(Eigen::Vector3d(0, -0.6, 0) + 2.0 * jitter());
  Skeleton sk;
  const int root = sk.add_node({-0.4, 0, 0}, 0.01, -1);
  const int fork = sk.add_node({0, 0, 0}, 0.01, root);
  const int end = sk.add_node({2 * kBend, 0, 0}, 0.01, fork);
  const int lone = sk.add_node({0, -0.6, 0}, 0.01, fork);
  FitResult fit;
  fit.skeleton = sk;
  fit.slices.resize(sk.size());
  const SkeletonSupport before = skeleton_support(fit.skeleton, cloud);
  // Off: the chord where it is > 5 cm from the half circle (a chord point at x is min(x, 0.6 - x)
  // from it: 0.5 m) and the gap's middle (0.6 - 2 x 0.05).
  EXPECT_NEAR(before.off_points_length, 0.5 + 0.5, 0.03);

  const PullStats st = pull_to_points(fit, cloud);
  const Skeleton& out = fit.skeleton;
  ASSERT_EQ(fit.slices.size(), out.size());
  EXPECT_NO_THROW(out.validate("pulled"));
  EXPECT_EQ(st.inserted, 0u);  // no split: the chord's samples are all deeper than 3 tolerances
  EXPECT_EQ(st.rerouted, 1u);
  EXPECT_EQ(st.unrouted, 1u);  // the gap
  EXPECT_GE(st.rerouted_nodes, 2u);  // chords within 4 cm of a 0.3 m half circle: at least 3
  // The new nodes lie on the half circle (within the points' jitter and the pull).
  for (std::size_t i = sk.size(); i < out.size(); ++i) {
    const Eigen::Vector3d& p = out.node(static_cast<int>(i)).position;
    EXPECT_NEAR((p - Eigen::Vector3d(kBend, 0, 0)).norm(), kBend, 0.01) << i;
    EXPECT_GE(p.z(), 0.0);
    EXPECT_FALSE(fit.slices[i].sampled);
  }
  // The end still reaches the fork, now through the new nodes; the gap's edge is unchanged.
  int hops = 0;
  for (int id = end; id != fork && hops < 100; id = out.node(id).parent) ++hops;
  EXPECT_EQ(hops, 1 + static_cast<int>(st.rerouted_nodes));
  EXPECT_EQ(out.node(lone).parent, fork);
  const SkeletonSupport after = skeleton_support(out, cloud);
  // Only the gap is left off the points; the rerouted part is about the half circle's length.
  EXPECT_NEAR(after.off_points_length, 0.5, 0.02);
  EXPECT_NEAR(after.length, 0.4 + 0.6 + std::numbers::pi * kBend, 0.05);
}

// With rerouting off, the same chord stays straight (the option is what does it).
TEST(PullToPoints, WithoutRerouteTheChordStays) {
  PointCloud cloud;
  constexpr double kBend = 0.3;
  for (int k = 0; k <= 94; ++k) {
    const double a = std::numbers::pi * k / 94.0;
    cloud.add_world(Eigen::Vector3d(kBend - kBend * std::cos(a), 0, kBend * std::sin(a)));
  }
  Skeleton sk;
  const int a = sk.add_node({0, 0, 0}, 0.01, -1);
  (void)sk.add_node({2 * kBend, 0, 0}, 0.01, a);
  FitResult fit;
  fit.skeleton = sk;
  fit.slices.resize(sk.size());
  PullOptions o;
  o.reroute = false;
  const PullStats st = pull_to_points(fit, cloud, o);
  EXPECT_EQ(st.rerouted, 0u);
  EXPECT_EQ(fit.skeleton.size(), 2u);
}

// A path exists but only far round (a loop much longer than max_stretch x the edge): not taken,
// since such a detour is another limb, not the one the edge stands for.
TEST(PullToPoints, ADetourLongerThanTheStretchLimitIsNotTaken) {
  PointCloud cloud;
  // A tall, narrow loop: from (0,0,0) up to z = 1.5 and back down to (0.4,0,0). The straight
  // edge (0.4 m) is 20 cm (4 tolerances: no split) from the points at its middle; the loop is
  // 3.4 m, beyond 3 x 0.4 + 2 x 0.05.
  for (double z = 0; z <= 1.5; z += 0.01) {
    cloud.add_world(Eigen::Vector3d(0, 0, z));
    cloud.add_world(Eigen::Vector3d(0.4, 0, z));
  }
  for (double x = 0.01; x < 0.4; x += 0.01) cloud.add_world(Eigen::Vector3d(x, 0, 1.5));
  Skeleton sk;
  const int a = sk.add_node({0, 0, 0}, 0.01, -1);
  (void)sk.add_node({0.4, 0, 0}, 0.01, a);
  FitResult fit;
  fit.skeleton = sk;
  fit.slices.resize(sk.size());
  const PullStats st = pull_to_points(fit, cloud);
  EXPECT_EQ(st.rerouted, 0u);
  EXPECT_EQ(st.unrouted, 1u);
  EXPECT_EQ(fit.skeleton.size(), 2u);
}

}  // namespace
}  // namespace treerecon

namespace treerecon {
namespace {

// Regression on a shared leaf-on scan (AdTree's tree 30, every second point: ~5,250): the
// wood is fragments among leaves, so the fitted skeleton has edges off the points; some of
// them must be led through the points, and the share off them must not grow.
TEST(PullToPoints, SharedLeafyScanReroutesSomeEdges) {
  const std::string path = test::shared_data("clouds/adtree_tree30.xyz");
  TREERECON_REQUIRE_SHARED(path);
  const PointCloud full = read_point_cloud(path);
  PointCloud thin;
  thin.set_origin(full.origin());
  for (std::size_t i = 0; i < full.size(); i += 2) thin.add_world(full.world(i));
  const std::filesystem::path d = test::temp_dir();
  const std::string in = (d / "tree30_half.ply").string();
  write_point_cloud(in, thin);
  const auto r = test::run_cli("cloud " + in + " -o " + (d / "t.obj").string() + " --report " +
                               (d / "r.json").string() + " --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream rin(d / "r.json");
  const auto m = nlohmann::json::parse(rin)["metrics"]["fit"];
  EXPECT_GE(m["rerouted_edges"].get<int>(), 1);
  EXPECT_GE(m["rerouted_nodes"].get<int>(), m["rerouted_edges"].get<int>());
  // Measured (dev build, 2026-12-17 06:35 UTC): 2 edges rerouted (2 nodes), 144 left, 32.8 %
  // of the length off the points, coverage 24 %; 19.8 s in Debug at load 17 (shared machine).
  EXPECT_LE(m["skeleton_off_points_share"].get<double>(), 0.35);
}

}  // namespace
}  // namespace treerecon

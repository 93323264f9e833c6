#include "treerecon/skeleton/skeletonize.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/core/random.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/skeleton_io.h"
#include <fstream>
#include <nlohmann/json.hpp>
#include "treerecon/skeleton/compare.h"
#include "treerecon/skeleton/synthetic_tree.h"

namespace treerecon {
namespace {

// Measured floors (bench/results/skeleton.md, skeleton-accuracy.md); the target is 0.95
// for both. This sparse 12k tree (about 2 k points per m^2) measured graph 0.918 / 0.908 before
// the junction rebuild and 0.898 / 0.878 after it (spurious junctions at low density; the 80k
// trees gained 0.05 on both), hence the lower precision floor. L1 (#17, adaptive support) on
// the same 12k tree: 0.683 / 0.876 (at this density it loses thin branches; 80k: 0.963 / 0.954).
constexpr double GRAPH_RECALL = 0.88, GRAPH_PRECISION = 0.86, L1_RECALL = 0.63, L1_PRECISION = 0.82;

// A modest fixture so the Debug suite stays fast; bench/skeleton_bench.cpp measures 80k points.
const SyntheticAxisTree& small_tree() {
  static const SyntheticAxisTree t = [] {
    SyntheticAxisTreeOptions o;
    o.points = 12000;
    o.seed = 7;
    o.origin = {500000.0, 5000000.0, 300.0};  // georeferenced: positions stay relative
    return make_synthetic_axis_tree(o);
  }();
  return t;
}

SyntheticAxisTree synthetic_tree(std::size_t points, std::uint64_t seed) {
  SyntheticAxisTreeOptions o;
  o.points = points;
  o.seed = seed;
  return make_synthetic_axis_tree(o);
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
  EXPECT_GE(acc.recall, GRAPH_RECALL);
  EXPECT_GE(acc.precision, GRAPH_PRECISION);
  // The root is the trunk base, in world coordinates.
  const Eigen::Vector3d base = s.node(s.root()).position - t.cloud.origin();
  EXPECT_LT(Eigen::Vector2d(base.x(), base.y()).norm(), 0.08);
  EXPECT_LT(std::abs(base.z()), 0.05);
  // Trunk radius 0.15 m: the nodes near 1 m height.
  for (const auto& n : s.nodes()) {
    const Eigen::Vector3d p = n.position - t.cloud.origin();
    if (p.z() > 0.8 && p.z() < 1.2) {
      EXPECT_NEAR(n.radius, 0.15, 0.03);
    }
  }
}

// Known answer: points on a vertical cylinder (r 0.1 m, 0..2 m) at a georeferenced origin, a
// skeleton up its axis (1 m of it runs on above the top, across empty space), and 100 points
// far from any axis.
TEST(SkeletonSupport, MeasuresLengthAcrossEmptySpaceAndPointCoverage) {
  PointCloud cloud;
  const Eigen::Vector3d origin(400000.0, 6000000.0, 50.0);
  cloud.set_origin(origin);
  constexpr int kRings = 200, kPerRing = 40;
  for (int i = 0; i < kRings; ++i) {
    for (int j = 0; j < kPerRing; ++j) {
      const double a = 2 * M_PI * j / kPerRing, z = 2.0 * (i + 0.5) / kRings;
      cloud.add_world(origin + Eigen::Vector3d(0.1 * std::cos(a), 0.1 * std::sin(a), z));
    }
  }
  for (int i = 0; i < 100; ++i) cloud.add_world(origin + Eigen::Vector3d(2.0, 0.01 * i, 1.0));
  Skeleton s;
  int parent = -1;
  for (int i = 0; i <= 30; ++i) parent = s.add_node(origin + Eigen::Vector3d(0, 0, 0.1 * i), 0.1, parent);
  const SkeletonSupport sup = skeleton_support(s, cloud);
  // The axis is 0.1 m from the wall (within 2 r = 0.2 m) up to z = 2 + sqrt(0.2^2 - 0.1^2).
  const double supported = 2.0 + std::sqrt(0.2 * 0.2 - 0.1 * 0.1);
  EXPECT_NEAR(sup.length, 3.0, 1e-6);
  EXPECT_NEAR(sup.off_points_length, 3.0 - supported, 0.02);
  EXPECT_NEAR(sup.off_points_share, (3.0 - supported) / 3.0, 0.01);
  EXPECT_EQ(sup.points, static_cast<std::size_t>(kRings * kPerRing + 100));
  EXPECT_NEAR(sup.coverage, static_cast<double>(kRings * kPerRing) / (kRings * kPerRing + 100), 1e-9);
}

TEST(Skeletonize, RootStaysInTheTrunkWhenAJunctionIsLowOnTheStem) {
  // Seed 5 at 20k points: a junction zone reached the root, and the rebuild extrapolated the
  // root along the tangent three nodes past it, which pointed along the junction: the root went
  // to (-0.32, -0.21, -0.10), 0.38 m off a 0.15 m trunk's axis, below the cloud, with a 0.4 m
  // chain outside the trunk (+13 % volume after the fit).
  const SyntheticAxisTree t = synthetic_tree(20000, 5);
  Report report;
  const Skeleton s = skeletonize(t.cloud, "synthetic", SkeletonOptions{}, Progress::silent(), report);
  const Eigen::Vector3d base = s.node(s.root()).position - t.cloud.origin();
  EXPECT_LT(Eigen::Vector2d(base.x(), base.y()).norm(), 0.15);
  EXPECT_GT(base.z(), -0.03);
}

TEST(Skeletonize, L1MethodRecoversSyntheticAxes) {
  // The graph method's fixture (12k points, georeferenced): adaptive support (#17).
  const auto& t = small_tree();
  Report report;
  SkeletonOptions o;
  o.method = SkeletonMethod::L1;
  const Skeleton s = skeletonize(t.cloud, "synthetic", o, Progress::silent(), report);
  expect_one_tree(s);
  const SkeletonAccuracy acc = compare_to_axes(s, t.axes, 0.05, 0.01, 0.01);
  std::printf("l1: recall %.3f precision %.3f nodes %zu tips %d\n", acc.recall, acc.precision, s.size(), s.tip_count());
  EXPECT_GE(acc.recall, L1_RECALL);
  EXPECT_GE(acc.precision, L1_PRECISION);
  EXPECT_GT(report.metrics()["skeleton"]["l1"]["samples"].get<int>(), 0);
}

}  // namespace
}  // namespace treerecon

namespace treerecon {
namespace {

std::string error_of(const PointCloud& cloud, const SkeletonOptions& o = {}) {
  Report report;
  try {
    skeletonize(cloud, "cloud.xyz", o, Progress::silent(), report);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(Skeletonize, RefusesCloudsThatAreNoTree) {
  Rng rng(3);
  PointCloud few, same, line, plane;
  for (int i = 0; i < 20; ++i) few.add_world({rng.uniform(), rng.uniform(), rng.uniform()});
  for (int i = 0; i < 100; ++i) same.add_world({1, 2, 3});
  for (int i = 0; i < 500; ++i) line.add_world({0.3 * i / 500.0, 0.1 * i / 500.0 + rng.normal(0, 0.001), 4.0 * i / 500.0});
  for (int i = 0; i < 2000; ++i) plane.add_world({rng.uniform(), rng.uniform(), rng.normal(0, 0.001)});
  EXPECT_EQ(error_of(few), "cloud.xyz: too few points: 20 (a skeleton needs at least 50)");
  EXPECT_EQ(error_of(same), "cloud.xyz: all 100 points lie within 1 mm of each other (a single cluster), not a tree");
  EXPECT_EQ(error_of(line).rfind("cloud.xyz: cloud is a line (all points within ", 0), 0u) << error_of(line);
  EXPECT_EQ(error_of(plane).rfind("cloud.xyz: cloud is flat (a plane: thickness ", 0), 0u) << error_of(plane);
}

TEST(Skeletonize, IgnoresNonFinitePoints) {
  PointCloud cloud;
  Rng rng(4);
  for (int i = 0; i < 40; ++i) cloud.add_world({rng.uniform(), rng.uniform(), rng.uniform()});
  for (int i = 0; i < 30; ++i) cloud.add_world({NAN, 0, 0});
  // 40 finite points are too few, whatever the NaN rows add.
  EXPECT_EQ(error_of(cloud), "cloud.xyz: too few points: 40 (a skeleton needs at least 50)");
}

TEST(Skeletonize, RefusesARootFarFromTheCloud) {
  SkeletonOptions o;
  o.root = small_tree().cloud.origin() + Eigen::Vector3d(0, 0, 10);
  EXPECT_EQ(error_of(small_tree().cloud, o),
            "cloud.xyz: root (500000.000, 5000000.000, 310.000) is 5.69 m from the nearest point (at most 0.50 m allowed)");
}

TEST(Skeletonize, GivenRootBecomesTheRootNode) {
  SkeletonOptions o;
  o.root = small_tree().cloud.origin() + Eigen::Vector3d(0, 0, -0.1);
  Report report;
  const Skeleton s = skeletonize(small_tree().cloud, "synthetic", o, Progress::silent(), report);
  EXPECT_LT((s.node(s.root()).position - *o.root).norm(), 1e-6);
  expect_one_tree(s);
}

TEST(Skeletonize, SameInputSameSkeleton) {
  Report r1, r2;
  const Skeleton a = skeletonize(small_tree().cloud, "s", {}, Progress::silent(), r1);
  const Skeleton b = skeletonize(small_tree().cloud, "s", {}, Progress::silent(), r2);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.node(static_cast<int>(i)).position, b.node(static_cast<int>(i)).position);
    EXPECT_EQ(a.node(static_cast<int>(i)).parent, b.node(static_cast<int>(i)).parent);
  }
  EXPECT_EQ(r1.metrics()["skeleton"]["nodes"], a.size());
  EXPECT_EQ(r1.metrics()["skeleton"]["tips"], a.tip_count());
}

// The shared real clouds: one connected skeleton with the default options. Debug speed: the
// clouds are thinned to at most 15k points here (bench/skeleton_bench.cpp runs them whole).
class SharedClouds : public ::testing::TestWithParam<const char*> {};

TEST_P(SharedClouds, GiveOneConnectedSkeleton) {
  const std::string path = test::shared_data(std::string("clouds/") + GetParam());
  TREERECON_REQUIRE_SHARED(path);
  PointCloud cloud = read_point_cloud(path);
  if (cloud.size() > 15000) {
    std::vector<bool> keep(cloud.size(), false);
    const std::size_t stride = (cloud.size() + 14999) / 15000;
    for (std::size_t i = 0; i < cloud.size(); i += stride) keep[i] = true;
    cloud.filter(keep);
  }
  Report report;
  const Skeleton s = skeletonize(cloud, path, {}, Progress::silent(), report);
  expect_one_tree(s);
  EXPECT_GE(s.size(), 5u);
  // It spans most of the cloud's height.
  const double cloud_h = cloud.bounds().sizes().z();
  EXPECT_GT(s.bounds().sizes().z(), 0.5 * cloud_h);
}

INSTANTIATE_TEST_SUITE_P(Skeleton, SharedClouds,
                         ::testing::Values("adtree_tree1.xyz", "adtree_tree13.xyz", "adtree_tiny.xyz", "archi_tree2.las",
                                           "pytlidar_tree2.las"));

TEST(SkeletonCli, WritesASkeletonAndAReport) {
  const auto dir = test::temp_dir();
  const std::string cloud = (dir / "tree.xyz").string(), out = (dir / "tree.json").string(),
                    rep = (dir / "r.json").string();
  write_point_cloud(cloud, small_tree().cloud);
  const auto r = test::run_cli("skeleton " + cloud + " -o " + out + " --report " + rep + " -q");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Skeleton s = read_skeleton(out);
  expect_one_tree(s);
  std::ifstream in(rep);
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["metrics"]["skeleton"]["nodes"], s.size());
  EXPECT_EQ(j["metrics"]["skeleton"]["tips"], s.tip_count());
  EXPECT_GT(j["metrics"]["skeleton"]["length_m"].get<double>(), 10.0);
  bool timed = false;
  for (const auto& st : j["stages"]) timed |= st["name"] == "skeleton/graph";
  EXPECT_TRUE(timed);
}

TEST(SkeletonCli, BadInputWritesNothing) {
  const auto dir = test::temp_dir();
  const std::string line = (dir / "line.xyz").string(), out = (dir / "out.json").string();
  {
    std::ofstream f(line);
    for (int i = 0; i < 200; ++i) f << 0.0 << " " << 0.0 << " " << i * 0.01 << "\n";
  }
  auto r = test::run_cli("skeleton " + line + " -o " + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("error: " + line + ": cloud is a line"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  const std::string cloud = (dir / "tree.xyz").string();
  write_point_cloud(cloud, small_tree().cloud);
  r = test::run_cli("skeleton " + cloud + " -o " + out + " --root 0,0,1000");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("m from the nearest point"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  r = test::run_cli("skeleton " + cloud + " -o " + out + " --root 1,2");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--root: '1,2' is not X,Y,Z"), std::string::npos) << r.err;
  r = test::run_cli("skeleton " + (dir / "missing.xyz").string() + " -o " + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace treerecon

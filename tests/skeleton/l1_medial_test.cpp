// L1-medial skeleton (#17): adaptive support finds a twig beside a trunk; determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include <tbb/global_control.h>

#include "treerecon/core/random.h"
#include "treerecon/skeleton/compare.h"
#include "treerecon/skeleton/skeletonize.h"
#include "treerecon/skeleton/synthetic_tree.h"

namespace treerecon {
namespace {

// Uniform samples on the lateral surface of the cylinder (a, b, r) with Gaussian noise,
// skipping those inside `skip` (the parent cylinder, which a scanner would not see into).
void add_cylinder(PointCloud& cloud, const AxisSegment& c, std::size_t n, double noise, Rng& rng,
                  const AxisSegment* skip = nullptr) {
  const Eigen::Vector3d d = (c.b - c.a).normalized();
  const Eigen::Vector3d helper = std::abs(d.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d u = d.cross(helper).normalized(), v = d.cross(u);
  const double len = (c.b - c.a).norm();
  for (std::size_t i = 0; i < n; ++i) {
    const double t = rng.uniform() * len, a = rng.uniform() * 2 * std::numbers::pi;
    const Eigen::Vector3d p = c.a + t * d + c.radius * (std::cos(a) * u + std::sin(a) * v) +
                              noise * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    if (skip) {
      const Eigen::Vector3d ab = skip->b - skip->a;
      const double s = (p - skip->a).dot(ab) / ab.squaredNorm();
      if (s >= 0 && s <= 1 && (p - (skip->a + s * ab)).norm() < skip->radius) continue;
    }
    cloud.add_world(p);
  }
}

double axis_recall(const Skeleton& s, const AxisSegment& axis) {
  return compare_to_axes(s, {axis}, 0.05, 0.0, 0.01).recall;
}

// Known answer: a 15 cm trunk (1 m) and a 1.5 cm twig (0.6 m, leaving at 0.5 m, 40 degrees
// up), sampled at the same density per m^2 (the twig gets 6 % of the points), 2 mm noise.
// At a third of this density (5 k per m^2) the twig is lost (recall 0.09, measured). One h
// for both either contracts the twig into the trunk or leaves the trunk uncontracted.
TEST(L1Medial, FindsATwigAndATrunk) {
  const AxisSegment trunk{{0, 0, 0}, {0, 0, 1.0}, 0.15};
  const Eigen::Vector3d dir(std::cos(0.7), 0, std::sin(0.7));
  const AxisSegment twig{{0, 0, 0.5}, Eigen::Vector3d(0, 0, 0.5) + 0.6 * dir, 0.015};
  PointCloud cloud;
  Rng rng(3);
  // 13 k points per m^2, the density of skeleton_bench's 80k trees.
  constexpr std::size_t kTrunkPoints = 12300;
  const double density = kTrunkPoints / (2 * std::numbers::pi * 0.15 * 1.0);
  add_cylinder(cloud, trunk, kTrunkPoints, 0.002, rng);
  add_cylinder(cloud, twig, static_cast<std::size_t>(density * 2 * std::numbers::pi * 0.015 * 0.8), 0.002, rng, &trunk);
  SkeletonOptions o;
  o.method = SkeletonMethod::L1;
  Report report;
  const Skeleton s = skeletonize(cloud, "twig", o, Progress::silent(), report);
  EXPECT_EQ(s.preorder().size(), s.size());
  const double r_trunk = axis_recall(s, trunk), r_twig = axis_recall(s, twig);
  std::printf("l1 twig+trunk: trunk recall %.3f, twig recall %.3f, tips %d\n", r_trunk, r_twig, s.tip_count());
  EXPECT_GE(r_trunk, 0.85);  // measured 0.89 (the 1 m trunk's ends)
  EXPECT_GE(r_twig, 0.85);  // measured 0.95
  // Little but the two axes (measured 0.92 on a 1.6 m trunk: one short spur).
  EXPECT_GE(compare_to_axes(s, {trunk, twig}, 0.05, 0.0, 0.01).precision, 0.88);
  // The trunk's radius at mid-height (nodes away from the junction and the ends).
  for (const auto& n : s.nodes()) {
    const Eigen::Vector3d p = n.position - cloud.origin();
    if (p.z() > 0.15 && p.z() < 0.35 && Eigen::Vector2d(p.x(), p.y()).norm() < 0.05) {
      EXPECT_NEAR(n.radius, 0.15, 0.03);
    }
  }
  // The supports adapt: the largest h (trunk) is several times the smallest (twig).
  const auto& l1 = report.metrics()["skeleton"]["l1"];
  EXPECT_GT(l1["h_final"].get<double>(), 4.0 * l1["h_min_start"].get<double>());
}

// Same input and seed -> the same skeleton, whatever the thread count.
TEST(L1Medial, DeterministicForAnyThreadCount) {
  SyntheticAxisTreeOptions to;
  to.points = 6000;
  to.seed = 4;
  const SyntheticAxisTree t = make_synthetic_axis_tree(to);
  SkeletonOptions o;
  o.method = SkeletonMethod::L1;
  auto run = [&](int threads) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
    Report report;
    return skeletonize(t.cloud, "synthetic", o, Progress::silent(), report);
  };
  const Skeleton a = run(1), b = run(2), c = run(2);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(b.size(), c.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    const int id = static_cast<int>(i);
    EXPECT_EQ(a.node(id).position, b.node(id).position);
    EXPECT_EQ(b.node(id).position, c.node(id).position);
    EXPECT_EQ(a.node(id).parent, b.node(id).parent);
    EXPECT_EQ(a.node(id).radius, b.node(id).radius);
  }
}

}  // namespace
}  // namespace treerecon

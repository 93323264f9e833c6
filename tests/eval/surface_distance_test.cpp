#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "treerecon/core/random.h"
#include "treerecon/eval/surface_distance.h"
#include "treerecon/cloud/kd_tree.h"

using namespace treerecon;

namespace {

// An open cylinder of radius r from z = 0 to z = h, `segments` around, rings every 5 cm.
Mesh cylinder_mesh(double r, double h, int segments) {
  Mesh m;
  const int rings = static_cast<int>(h / 0.05) + 1;
  for (int j = 0; j < rings; ++j)
    for (int i = 0; i < segments; ++i) {
      const double a = 2.0 * std::numbers::pi * i / segments;
      m.positions.emplace_back(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)),
                               static_cast<float>(h * j / (rings - 1)));
    }
  for (int j = 0; j + 1 < rings; ++j)
    for (int i = 0; i < segments; ++i) {
      const auto a = static_cast<std::uint32_t>(j * segments + i);
      const auto b = static_cast<std::uint32_t>(j * segments + (i + 1) % segments);
      const auto c = a + static_cast<std::uint32_t>(segments), d = b + static_cast<std::uint32_t>(segments);
      m.indices.insert(m.indices.end(), {a, b, d, a, d, c});
    }
  return m;
}

// Points at radius `pr` on the band z in [z0, z1].
PointCloud band_points(double pr, double z0, double z1, std::size_t n, std::uint64_t seed) {
  PointCloud c;
  Rng rng(seed);
  for (std::size_t i = 0; i < n; ++i) {
    const double a = rng.uniform(0.0, 2.0 * std::numbers::pi);
    c.positions().emplace_back(static_cast<float>(pr * std::cos(a)), static_cast<float>(pr * std::sin(a)),
                               static_cast<float>(rng.uniform(z0, z1)));
  }
  return c;
}

}  // namespace

TEST(SurfaceDistance, OffsetPointsGiveTheOffset) {
  const std::vector<Mesh> meshes{cylinder_mesh(0.2, 1.0, 128)};
  const SurfaceDistances d = surface_distances(meshes, band_points(0.21, 0.0, 1.0, 10000, 3));
  // 128 facets: the chord sits at most r(1 - cos(pi/128)) = 0.06 mm inside the circle.
  EXPECT_NEAR(d.points_mean, 0.01, 1e-4);
  // Facet midpoints sit 0.06 mm inside the circle; the nearest-sample search may pick a
  // neighbouring facet, bounded here by 0.3 mm.
  EXPECT_NEAR(d.points_max, 0.01, 3e-4);
  EXPECT_NEAR(d.surface_area, 2.0 * std::numbers::pi * 0.2, 1e-3);
  EXPECT_LT(d.surface_far_share, 0.01);
  EXPECT_GT(d.samples, 40000u);
}

TEST(SurfaceDistance, UnsupportedSurfaceIsCountedAsInvented) {
  const std::vector<Mesh> meshes{cylinder_mesh(0.2, 2.0, 64)};
  // Points only on the lower half: the surface above z = 1.05 is farther than 5 cm.
  const SurfaceDistances d = surface_distances(meshes, band_points(0.2, 0.0, 1.0, 10000, 5), {.sample_spacing = 0.01});
  EXPECT_NEAR(d.surface_far_share, 0.95 / 2.0, 0.01);
  EXPECT_LT(d.points_mean, 1e-3);
  EXPECT_NEAR(d.surface_max, 1.0, 0.01);
}

TEST(SurfaceDistance, OriginsAreReconciledAndEmptyInputsGiveZeros) {
  Mesh m = cylinder_mesh(0.2, 1.0, 128);
  m.origin = {500000.0, 6000000.0, 100.0};
  PointCloud near;
  near.set_origin({500000.0 - 1.0, 6000000.0, 100.0});
  const PointCloud band = band_points(0.25, 0.0, 1.0, 5000, 9);
  for (const auto& p : band.positions())
    near.positions().push_back(p + Eigen::Vector3f(1.0f, 0.0f, 0.0f));
  const SurfaceDistances d = surface_distances({m}, near, {.sample_spacing = 0.01});
  EXPECT_NEAR(d.points_mean, 0.05, 5e-4);
  EXPECT_EQ(surface_distances({}, near).samples, 0u);
  EXPECT_EQ(surface_distances({m}, PointCloud{}).points, 0u);
}

namespace {

// Points on the facets of cylinder_mesh(r, h, segments) (on its chords, so exactly on the
// surface), moved `shift` outward along each facet's normal.
PointCloud facet_points(double r, double h, int segments, double shift, std::size_t n, std::uint64_t seed) {
  PointCloud c;
  Rng rng(seed);
  for (std::size_t k = 0; k < n; ++k) {
    const auto i = static_cast<int>(rng.below(static_cast<std::uint64_t>(segments)));
    const double a0 = 2.0 * std::numbers::pi * i / segments, a1 = 2.0 * std::numbers::pi * (i + 1) / segments;
    const double t = rng.uniform();
    const Eigen::Vector2d p0(r * std::cos(a0), r * std::sin(a0)), p1(r * std::cos(a1), r * std::sin(a1));
    const Eigen::Vector2d n2 = (0.5 * (p0 + p1)).normalized();
    const Eigen::Vector2d q = p0 + t * (p1 - p0) + shift * n2;
    c.positions().emplace_back(static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(rng.uniform(0.0, h)));
  }
  return c;
}

}  // namespace

// Known answers: points on the mesh are at distance 0 and explain all of it; points moved
// 3 cm off it are 3 cm away (none within 2 cm) and still within the 5 cm invented threshold.
TEST(SurfaceDistance, PointsOnAndOffAKnownCylinder) {
  const std::vector<Mesh> meshes{cylinder_mesh(0.2, 1.0, 32)};
  const SurfaceDistanceOptions report{.sample_spacing = 0.01};
  const SurfaceDistances on = surface_distances(meshes, facet_points(0.2, 1.0, 32, 0.0, 20000, 11), report);
  EXPECT_LT(on.points_mean, 1e-5);
  EXPECT_LT(on.points_max, 1e-5);
  EXPECT_DOUBLE_EQ(on.points_near_share, 1.0);
  EXPECT_LT(on.surface_far_share, 1e-3);
  EXPECT_LT(on.surface_mean, 0.01);
  EXPECT_EQ(on.points_measured, 20000u);
  const SurfaceDistances off = surface_distances(meshes, facet_points(0.2, 1.0, 32, 0.03, 20000, 12), report);
  EXPECT_NEAR(off.points_mean, 0.03, 1e-5);
  EXPECT_NEAR(off.points_p95, 0.03, 1e-5);
  EXPECT_DOUBLE_EQ(off.points_near_share, 0.0);
  EXPECT_LT(off.surface_far_share, 1e-3);
  EXPECT_NEAR(off.surface_mean, 0.03, 0.003);
  // Area-proportional samples at 1 cm: about area / spacing^2 of them.
  const double want = 2.0 * std::numbers::pi * 0.2 * std::cos(std::numbers::pi / 32) / 1e-4;
  EXPECT_NEAR(static_cast<double>(on.samples), want, 0.02 * want);
}

// A seeded subset of the points gives the same statistics within their standard error, and
// the coarse (report) sampling gives the invented share of the fine one within 1 %.
TEST(SurfaceDistance, SubsetAndCoarseSamplingAgreeWithTheFullMeasure) {
  const std::vector<Mesh> meshes{cylinder_mesh(0.2, 2.0, 64)};
  // Half the points 1 cm off, half 4 cm off, on the lower half only.
  PointCloud c = facet_points(0.2, 1.0, 64, 0.01, 20000, 21);
  const PointCloud far = facet_points(0.2, 1.0, 64, 0.04, 20000, 22);
  c.positions().insert(c.positions().end(), far.positions().begin(), far.positions().end());
  const SurfaceDistances full = surface_distances(meshes, c, {.sample_spacing = 0.01});
  const SurfaceDistances part = surface_distances(meshes, c, {.sample_spacing = 0.01, .max_points = 4000});
  EXPECT_EQ(part.points_measured, 4000u);
  EXPECT_EQ(part.points, c.size());
  EXPECT_NEAR(full.points_mean, 0.025, 1e-4);
  EXPECT_NEAR(full.points_near_share, 0.5, 1e-3);
  // sd of the distances 1.5 cm: standard error 1.5 / sqrt(4000) = 0.024 cm; allow 4 of them.
  EXPECT_NEAR(part.points_mean, full.points_mean, 4 * 0.015 / std::sqrt(4000.0));
  EXPECT_NEAR(part.points_near_share, 0.5, 4 * 0.5 / std::sqrt(4000.0));
  // The default 5 mm samples against the report's 1 cm ones.
  const SurfaceDistances fine = surface_distances(meshes, c, {.max_points = 1000});
  const SurfaceDistances& coarse = full;
  EXPECT_NEAR(coarse.surface_far_share, fine.surface_far_share, 0.01);
  EXPECT_NEAR(coarse.surface_mean, fine.surface_mean, 0.02 * fine.surface_mean);
}

// The `--report` estimate (a seeded 5 k of the points, at most 25 k surface samples at 2 cm)
// against the full measure (every point, 1.5 cm samples) on a cylinder with known answers: a
// third of the points 1 cm off, two thirds 4 cm off, on the lower half only (the upper half is
// invented). And a k-d tree of the points built by the caller gives the same numbers.
TEST(SurfaceDistance, ReportSamplingMatchesTheExactMeasureWithinItsError) {
  const std::vector<Mesh> meshes{cylinder_mesh(0.3, 2.0, 64)};
  PointCloud c = facet_points(0.3, 1.0, 64, 0.01, 5000, 31);
  const PointCloud far = facet_points(0.3, 1.0, 64, 0.04, 10000, 32);
  c.positions().insert(c.positions().end(), far.positions().begin(), far.positions().end());
  const SurfaceDistances exact = surface_distances(meshes, c, {.sample_spacing = 0.015});
  const SurfaceDistanceOptions report{.sample_spacing = 0.02, .max_samples = 25000, .max_points = 5000, .seed = 3};
  const SurfaceDistances est = surface_distances(meshes, c, report);
  EXPECT_EQ(est.points_measured, 5000u);
  EXPECT_NEAR(exact.points_mean, 0.03, 1e-4);             // (1 + 2 x 4) / 3 cm
  EXPECT_NEAR(exact.points_near_share, 1.0 / 3.0, 0.005);
  EXPECT_GT(exact.surface_far_share, 0.4);  // about the upper half (minus a 5 cm rim)
  EXPECT_LT(exact.surface_far_share, 0.55);
  // sd of the distances 1.41 cm: standard error 0.02 cm; shares sqrt(p (1 - p) / 5000) = 0.67 %;
  // the surface's 0.32 % at 25 k samples. Four standard errors each.
  EXPECT_NEAR(est.points_mean, exact.points_mean, 4 * 0.0141 / std::sqrt(5000.0));
  EXPECT_NEAR(est.points_near_share, exact.points_near_share, 4 * 0.0067);
  EXPECT_NEAR(est.surface_far_share, exact.surface_far_share, 4 * 0.0032 + 0.005);
  EXPECT_NEAR(est.surface_mean, exact.surface_mean, 0.03 * exact.surface_mean);
  EXPECT_LE(est.samples, 25000u * 102 / 100);
  const KdTree tree(c.positions());
  const SurfaceDistances shared = surface_distances(meshes, c, &tree, report);
  EXPECT_EQ(shared.points_mean, est.points_mean);
  EXPECT_EQ(shared.surface_far_share, est.surface_far_share);
  EXPECT_EQ(shared.surface_mean, est.surface_mean);
  EXPECT_EQ(shared.samples, est.samples);
}

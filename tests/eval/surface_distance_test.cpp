#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "treerecon/core/random.h"
#include "treerecon/eval/surface_distance.h"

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

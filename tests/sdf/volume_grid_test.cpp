// The candidate grid behind Volume::distance: it must give the scan's values (to 1e-12 m), for
// every primitive kind, blend and disturbance, inside the grid (near and far from the surface,
// on primitive edges), outside it, for degenerate stacks and for very many candidates per cell.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "treerecon/core/random.h"
#include "treerecon/image/image.h"
#include "treerecon/sdf/volume.h"

namespace treerecon {
namespace {

std::vector<VolumePrimitive> crown_stack(int n, double h, std::uint64_t seed) {
  std::vector<VolumePrimitive> p;
  Rng rng(seed);
  double y = 0;
  for (int i = 0; i < n; ++i) {
    const double u = static_cast<double>(i) / n;
    const double crown = u < 0.3 ? 0.0 : std::sin(M_PI * (u - 0.3) / 0.7);
    // Uneven steps and a one-sided row now and then (left or right radius 0).
    const double step = h * rng.uniform(0.3, 1.7);
    double l = 0.2 + 3.0 * crown * rng.uniform(0.6, 1.4), r = 0.2 + 2.0 * crown * rng.uniform(0.6, 1.4);
    if (i % 17 == 5) l = 0;
    if (i % 23 == 7 && l > 0) r = 0;
    p.push_back({y, y + step, l, r});
    y += step;
  }
  return p;
}

// Random points in the bounds plus `margin`, and points on the primitives' faces and edges
// (where the nearest primitive changes), as x, y, z triples.
std::vector<Eigen::Vector3d> probes(const Volume& v, double margin, int count, std::uint64_t seed) {
  std::vector<Eigen::Vector3d> pts;
  Rng rng(seed);
  const Aabb3d b = v.bounds();
  const Eigen::Vector3d lo = b.min() - Eigen::Vector3d::Constant(margin), hi = b.max() + Eigen::Vector3d::Constant(margin);
  for (int i = 0; i < count; ++i)
    pts.emplace_back(rng.uniform(lo.x(), hi.x()), rng.uniform(lo.y(), hi.y()), rng.uniform(lo.z(), hi.z()));
  for (const auto& q : v.primitives())
    for (double y : {q.y0, q.y1, 0.5 * (q.y0 + q.y1)})
      for (double x : {-q.left, q.right, 0.0, 0.5 * (q.right - q.left)})
        for (double z : {0.0, 0.5 * (q.left + q.right), -0.3})
          for (double d : {0.0, 1e-7, -1e-7, 0.01}) pts.emplace_back(x + d, y + d, z - d);
  return pts;
}

void expect_grid_equals_scan(const Volume& v, const std::vector<Eigen::Vector3d>& pts, const std::string& what) {
  std::size_t checked = 0;
  for (const auto& p : pts) {
    const double a = v.distance(p), r = v.distance_reference(p);
    // Random points agree bit for bit; points exactly on a primitive's edge may differ by an
    // ulp where the scan's bounding-cylinder pruning rounds.
    ASSERT_NEAR(a, r, 1e-12) << what << " at " << p.transpose() << " (difference " << a - r << ")";
    ++checked;
  }
  EXPECT_EQ(checked, pts.size());
}

TEST(VolumeGrid, EqualsTheScanForEveryKindBlendAndDisturbance) {
  for (auto kind : {PrimitiveKind::Cylinder, PrimitiveKind::Sphere, PrimitiveKind::Box})  // loft: volume_loft_test.cpp
    for (double blend : {0.0, 0.04, 0.6})
      for (double amp : {0.0, 0.2}) {
        const Volume v(crown_stack(120, 0.08, 3), kind, blend, {9, amp});
        ASSERT_GT(v.grid_cells(), 1000u);
        const std::string what = to_string(kind) + " blend " + std::to_string(blend) + " amp " + std::to_string(amp);
        expect_grid_equals_scan(v, probes(v, 2.0, 4000, 11), what);
      }
}

TEST(VolumeGrid, PrunesToAFewCandidatesPerCell) {
  const Volume v(crown_stack(100, 0.1, 5), PrimitiveKind::Cylinder, 0.05, {1, 0.0});
  EXPECT_GT(v.grid_cells(), 30000u);
  EXPECT_LT(v.grid_mean_candidates(), 25.0);  // of 100
  EXPECT_GE(v.grid_mean_candidates(), 1.0);
}

TEST(VolumeGrid, SinglePrimitiveAndHugeBlend) {
  const Volume one({{0, 2, 1, 3}}, PrimitiveKind::Cylinder, 0.5, {1, 0.0});
  EXPECT_NEAR(one.distance({3, 1, 0}), 0.0, 1e-12);
  EXPECT_NEAR(one.distance({0, 5, 0}), 3.0, 1e-12);
  expect_grid_equals_scan(one, probes(one, 1.0, 2000, 2), "one cylinder");
  // A blend wider than the whole volume keeps every primitive in every cell near it: the
  // candidate lists are long (no fixed-size storage may overflow).
  const Volume wide(crown_stack(300, 0.03, 8), PrimitiveKind::Cylinder, 20.0, {1, 0.0});
  EXPECT_GT(wide.grid_mean_candidates(), 50.0);
  expect_grid_equals_scan(wide, probes(wide, 1.0, 1500, 4), "blend 20 m");
}

TEST(VolumeGrid, ThinTallAndFlatWideStacks) {
  std::vector<VolumePrimitive> thin, flat;
  for (int i = 0; i < 200; ++i) thin.push_back({0.5 * i, 0.5 * (i + 1), 0.01 + 0.001 * (i % 7), 0.02});
  for (int i = 0; i < 3; ++i) flat.push_back({0.01 * i, 0.01 * (i + 1), 40.0 + i, 35.0});
  const Volume a(thin, PrimitiveKind::Cylinder, 0.005, {1, 0.0}), b(flat, PrimitiveKind::Box, 0.002, {1, 0.0});
  expect_grid_equals_scan(a, probes(a, 0.5, 3000, 6), "thin");
  expect_grid_equals_scan(b, probes(b, 0.5, 3000, 7), "flat");
}

TEST(VolumeGrid, OutsideTheGridAndNonFinitePoints) {
  const Volume v(crown_stack(80, 0.1, 2), PrimitiveKind::Cylinder, 0.05, {1, 0.1});
  expect_grid_equals_scan(v, probes(v, 50.0, 3000, 9), "far");
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(nan, 1, 0), Eigen::Vector3d(0, nan, 0), Eigen::Vector3d(0, 1, nan),
                                  Eigen::Vector3d(inf, 1, 0), Eigen::Vector3d(0, -inf, 0), Eigen::Vector3d(1e300, 1e300, 1e300)}) {
    const double a = v.distance(p), r = v.distance_reference(p);
    EXPECT_TRUE((std::isnan(a) && std::isnan(r)) || a == r || std::abs(a - r) < 1e-12) << p.transpose() << ": " << a << " vs " << r;
  }
}

TEST(VolumeGrid, TooManyPrimitivesFallsBackToTheScan) {
  std::vector<VolumePrimitive> p;
  for (int i = 0; i < 70000; ++i) p.push_back({1e-3 * i, 1e-3 * (i + 1), 0.5, 0.5});
  const Volume v(std::move(p), PrimitiveKind::Cylinder, 0.001, {1, 0.0});
  EXPECT_EQ(v.grid_cells(), 0u);
  // Inside a 1 mm slab the stack's bound is its half height; 1.5 m beside it, the side.
  EXPECT_NEAR(v.distance({0, 35.0005, 0}), -0.0005, 1e-6);
  EXPECT_NEAR(v.distance({2, 35.0005, 0}), 1.5, 1e-3);
  EXPECT_GT(v.distance({2, 35.0005, 0}), 1.49);
}

TEST(VolumeGrid, CopiesAndBuiltVolumesEvaluateTheSame) {
  Mask m(120, 160);
  for (int y = 10; y < 150; ++y)
    for (int x = 0; x < 120; ++x) {
      const double dx = (x - 60.0) / 50.0, dy = (y - 60.0) / 50.0;
      if (dx * dx + dy * dy < 1.0 || (y >= 100 && std::abs(x - 60) < 6)) m.set(x, y, true);
    }
  const Volume v = build_volume(m, VolumeOptions{}, "drawn");
  const Volume copy = v;  // the grid travels with the copy
  for (const auto& p : probes(v, 1.0, 3000, 12)) {
    ASSERT_NEAR(v.distance(p), v.distance_reference(p), 1e-12);
    ASSERT_EQ(copy.distance(p), v.distance(p));
  }
  std::vector<Eigen::Vector3d> pts = probes(v, 1.0, 500, 13);
  std::vector<double> serial(pts.size());
  v.distance(pts.data(), serial.data(), pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) ASSERT_EQ(serial[i], v.distance(pts[i]));
}

}  // namespace
}  // namespace treerecon

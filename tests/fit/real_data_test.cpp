// Known answers for what real scans do to cross-sections (issue #15): a one-sided arc, a doubled
// wall from two misregistered passes, leaves inside the slab, centimetre noise; and the leaf
// cards. Each fit fixture is a cylinder of known radius; the fitted skeleton must keep (or
// recover) that radius.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "treerecon/core/random.h"
#include "treerecon/fit/circle_fit.h"
#include "treerecon/fit/fit.h"
#include "treerecon/fit/scan_foliage.h"

namespace treerecon {
namespace {

constexpr double kPi = std::numbers::pi;

struct Surface {
  double radius = 0.1;
  double length = 2.0;
  double density = 3000;       // points per m^2 of the full surface
  double noise = 0.003;        // Gaussian, per coordinate
  double arc = 2 * kPi;        // angular extent seen by the scanner, centred on +x
  double wall_offset = 0.0;    // > 0: a second copy of the surface, this much farther out
  double tilt = 0.0;           // axis tilt from z (radians, about y)
};

Eigen::Vector3d axis_dir(const Surface& s) { return Eigen::Vector3d(std::sin(s.tilt), 0, std::cos(s.tilt)); }

void add_surface(PointCloud& c, Rng& rng, const Surface& s) {
  const Eigen::Vector3d d = axis_dir(s);
  const Eigen::Vector3d u = Eigen::Vector3d::UnitY().cross(d).normalized(), v = d.cross(u);
  const int n = static_cast<int>(s.arc * s.radius * s.length * s.density);
  for (int wall = 0; wall < (s.wall_offset > 0 ? 2 : 1); ++wall) {
    const double r = s.radius + wall * s.wall_offset;
    for (int i = 0; i < n; ++i) {
      const double t = rng.uniform(0.0, s.length), phi = rng.uniform(-0.5 * s.arc, 0.5 * s.arc);
      const Eigen::Vector3d p = t * d + r * (std::cos(phi) * u + std::sin(phi) * v);
      c.add_world(p + Eigen::Vector3d(rng.normal(0, s.noise), rng.normal(0, s.noise), rng.normal(0, s.noise)));
    }
  }
}

Skeleton straight_skeleton(const Surface& s, double step = 0.05, const Eigen::Vector3d& offset = Eigen::Vector3d::Zero()) {
  Skeleton sk;
  int prev = -1;
  const int n = static_cast<int>(std::lround(s.length / step));
  for (int i = 0; i <= n; ++i) prev = sk.add_node(offset + (i * step) * axis_dir(s), 0, prev);
  return sk;
}

// Median swept radius over the middle 80 % of the nodes (the ends taper).
double middle_radius(const FitResult& fit) {
  std::vector<double> r;
  const std::size_t n = fit.skeleton.size();
  for (std::size_t i = n / 10; i < n - n / 10; ++i) r.push_back(fit.skeleton.node(static_cast<int>(i)).radius);
  std::nth_element(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(r.size() / 2), r.end());
  return r[r.size() / 2];
}

FitResult fit(const PointCloud& cloud, const Skeleton& sk) {
  Report report;
  return fit_skeleton(cloud, sk, FitOptions{}, Progress::silent(), report);
}

// The thesis' residual table and issue #15's share: the median swept residual at most 1.5 x the
// direct one, and at least 70 % of the reliable circles keep their measured radius (within 10 %).
void expect_keeps_what_the_scan_supports(const FitResult& f) {
  EXPECT_LE(f.stats.slice_swept.median, 1.5 * f.stats.slice_direct.median);
  EXPECT_GE(static_cast<double>(f.stats.reliable_kept), 0.7 * static_cast<double>(f.stats.reliable));
}

TEST(RealData, OneSidedArcKeepsItsRadius) {
  // A scanner on one side sees 140 degrees of a 12 cm trunk: the circles cover too little of the
  // ring to be "reliable", but they and the points say 12 cm; the pipe model must not replace it.
  Rng rng(11);
  Surface s;
  s.radius = 0.12;
  s.arc = 140.0 * kPi / 180.0;
  PointCloud cloud;
  add_surface(cloud, rng, s);
  const FitResult f = fit(cloud, straight_skeleton(s));
  EXPECT_NEAR(middle_radius(f), 0.12, 0.012);
  expect_keeps_what_the_scan_supports(f);
}

TEST(RealData, OneSidedArcWithTheSkeletonOnTheScannedSide) {
  // Graph skeletons of one-sided scans run near the scanned surface (the centroid of an arc):
  // 6 cm off the axis of a 12 cm trunk. The circles recentre the nodes; the radius stays right.
  Rng rng(12);
  Surface s;
  s.radius = 0.12;
  s.arc = 140.0 * kPi / 180.0;
  PointCloud cloud;
  add_surface(cloud, rng, s);
  const Eigen::Vector3d towards_scan = Eigen::Vector3d::UnitY().cross(axis_dir(s)).normalized();
  const FitResult f = fit(cloud, straight_skeleton(s, 0.05, 0.06 * towards_scan));
  EXPECT_NEAR(middle_radius(f), 0.12, 0.018);
  expect_keeps_what_the_scan_supports(f);
}

TEST(RealData, DoubledWallReadsBetweenTheTwoPasses) {
  // Two passes misregistered by 2 cm: two concentric walls, 10 and 12 cm. The radius lies between
  // them (not the pipe model, not 4 mm).
  Rng rng(13);
  Surface s;
  s.radius = 0.10;
  s.wall_offset = 0.02;
  PointCloud cloud;
  add_surface(cloud, rng, s);
  const FitResult f = fit(cloud, straight_skeleton(s));
  const double r = middle_radius(f);
  EXPECT_GE(r, 0.095);
  EXPECT_LE(r, 0.125);
  expect_keeps_what_the_scan_supports(f);
}

TEST(RealData, LeavesInTheSlabDoNotInflateTheRadius) {
  // An 8 cm branch inside a cloud of leaves: 40 % extra points scattered uniformly in a shell up
  // to 35 cm from the axis.
  Rng rng(14);
  Surface s;
  s.radius = 0.08;
  PointCloud cloud;
  add_surface(cloud, rng, s);
  const std::size_t bark = cloud.size();
  for (std::size_t i = 0; i < bark * 2 / 5; ++i) {
    const double rr = rng.uniform(s.radius + 0.03, 0.35), phi = rng.uniform(0.0, 2 * kPi), z = rng.uniform(0.0, s.length);
    cloud.add_world({rr * std::cos(phi), rr * std::sin(phi), z});
  }
  const FitResult f = fit(cloud, straight_skeleton(s));
  EXPECT_NEAR(middle_radius(f), 0.08, 0.008);
  expect_keeps_what_the_scan_supports(f);
}

TEST(RealData, CentimetreNoiseOnATrunk) {
  // Drone and airborne laser: 2.5 cm of noise on a 20 cm trunk, sparse.
  Rng rng(15);
  Surface s;
  s.radius = 0.20;
  s.noise = 0.025;
  s.density = 400;
  s.length = 4.0;
  PointCloud cloud;
  add_surface(cloud, rng, s);
  const FitResult f = fit(cloud, straight_skeleton(s, 0.1));
  EXPECT_NEAR(middle_radius(f), 0.20, 0.03);
  expect_keeps_what_the_scan_supports(f);
}

TEST(CircleFit, CentreOfAKnownRadiusFromAShortArc) {
  // 100 degrees of a 12 cm circle centred at (0.3, -0.2), 3 mm noise, 10 % stray points. The free
  // fit of so short an arc is unreliable; with the radius known the arc fixes the centre, from
  // a start 6 cm off towards the arc and from a free fit twice too large.
  Rng rng(21);
  const Eigen::Vector2d truth(0.3, -0.2);
  constexpr double r = 0.12;
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i < 200; ++i) {
    const double phi = rng.uniform(-50.0, 50.0) * kPi / 180.0, rho = r + rng.normal(0, 0.003);
    pts.push_back(truth + rho * Eigen::Vector2d(std::cos(phi), std::sin(phi)));
  }
  for (int i = 0; i < 20; ++i) pts.push_back(truth + Eigen::Vector2d(rng.uniform(0.1, 0.25), rng.uniform(-0.1, 0.1)));
  const Eigen::Vector2d start = truth + Eigen::Vector2d(0.06, 0.0);
  const Eigen::Vector2d doubled = truth + Eigen::Vector2d(-r, 0.0);  // a 24 cm circle through the arc's middle
  const std::optional<CentreFit> f = fit_circle_centre(pts, r, start, doubled, 0.005);
  ASSERT_TRUE(f.has_value());
  EXPECT_LT((f->center - truth).norm(), 0.006);
  EXPECT_LT(f->residual, 0.012);
  // From the free fit's start alone (the node's start far inside on the wrong side).
  const std::optional<CentreFit> g = fit_circle_centre(pts, r, truth - Eigen::Vector2d(0.1, 0.0), doubled, 0.005);
  ASSERT_TRUE(g.has_value());
  EXPECT_LT((g->center - truth).norm(), 0.006);
  EXPECT_FALSE(fit_circle_centre({{0, 0}, {1, 0}}, r, start, doubled, 0.005).has_value());
}

// Mean distance of the fitted skeleton's middle 80 % from the true axis (the z axis).
double middle_axis_offset(const FitResult& fit) {
  const std::size_t n = fit.skeleton.size();
  double sum = 0;
  std::size_t count = 0;
  for (std::size_t i = n / 10; i < n - n / 10; ++i, ++count) sum += fit.skeleton.node(static_cast<int>(i)).position.head<2>().norm();
  return sum / static_cast<double>(count);
}

TEST(RealData, ShortArcOffCentreSkeletonMovesOntoTheTrueAxis) {
  // A scanner on one side sees 100 degrees of a 12 cm trunk (4-5 of the 16 sectors: no circle is
  // reliable); the graph skeleton runs 6 cm off the axis, near the scanned side. The model must
  // end on the true axis with the true radius. (Not the residual table: on so short an arc each
  // slice's free circle fits its own noise, 2.2 mm against 3.4 mm for the one swept cylinder.)
  Rng rng(22);
  Surface s;
  s.radius = 0.12;
  s.arc = 100.0 * kPi / 180.0;
  PointCloud cloud;
  add_surface(cloud, rng, s);
  const Eigen::Vector3d towards_scan = Eigen::Vector3d::UnitY().cross(axis_dir(s)).normalized();
  const FitResult f = fit(cloud, straight_skeleton(s, 0.05, 0.06 * towards_scan));
  EXPECT_NEAR(middle_radius(f), 0.12, 0.018);
  EXPECT_LT(middle_axis_offset(f), 0.015);
}

// A trunk whose circles the sweep may not keep (a negative coherence tolerance: every sample is
// incoherent), as on real crowns where most are rejected, with the skeleton 5 cm off its axis.
std::pair<FitResult, FitResult> fit_unkept(const Surface& s, std::uint64_t seed) {
  Rng rng(seed);
  PointCloud cloud;
  add_surface(cloud, rng, s);
  const Eigen::Vector3d towards_scan = Eigen::Vector3d::UnitY().cross(axis_dir(s)).normalized();
  const Skeleton sk = straight_skeleton(s, 0.05, 0.05 * towards_scan);
  FitOptions o;
  o.consistency = -1.0;
  Report report;
  FitResult on = fit_skeleton(cloud, sk, o, Progress::silent(), report);
  o.recentre_arcs = false;
  FitResult off = fit_skeleton(cloud, sk, o, Progress::silent(), report);
  return {std::move(on), std::move(off)};
}

TEST(RealData, UnkeptCirclesStillMoveTheAxisOntoTheSurface) {
  // All round: the points' distances to the off-centre skeleton still give the radius (their
  // median: about 13 cm for 12, the skeleton being 5 cm off), and the arcs fitted with it put the axis
  // back on the trunk's: within 1 cm (was 5 cm); the swept residual drops by a third.
  Surface s;
  s.radius = 0.12;
  const auto [on, off] = fit_unkept(s, 23);
  EXPECT_EQ(on.stats.consistent, 0u);
  EXPECT_GT(on.stats.arc_recentred, 0u);
  EXPECT_EQ(off.stats.arc_recentred, 0u);
  EXPECT_GT(middle_axis_offset(off), 0.045);
  EXPECT_LT(middle_axis_offset(on), 0.01);
  EXPECT_NEAR(middle_radius(on), 0.12, 0.012);
  EXPECT_LT(on.stats.slice_swept.median, 0.67 * off.stats.slice_swept.median);
}

TEST(RealData, UnkeptOneSidedArcsMoveTheAxisTowardsTheTrueOne) {
  // 140 degrees seen: the distances to the off-centre skeleton read the radius short (8.5 cm
  // for 12), so the arcs fitted with it stop short of the true axis (4.2 cm off, was 5), but the
  // model moves towards it and explains every arc better (median residual 10.5 mm, was 12.3).
  // Radius and centre together are what the free circle gives, which the sweep rejected here.
  Surface s;
  s.radius = 0.12;
  s.arc = 140.0 * kPi / 180.0;
  const auto [on, off] = fit_unkept(s, 24);
  EXPECT_EQ(on.stats.consistent, 0u);
  EXPECT_LT(middle_axis_offset(on), middle_axis_offset(off) - 0.005);
  EXPECT_LT(on.stats.slice_swept.median, 0.9 * off.stats.slice_swept.median);
}

// Median over the table's slices (sampled, not inside another branch) of the mean |rho_i - R|
// of each slice's circle inliers about the TRUE cylinder (the z axis, radius R), over the
// median direct residual: the floor of the residual table's ratio.
double truth_ratio(const FitResult& f, double radius) {
  std::vector<double> t, d;
  for (const FitSlice& sl : f.slices) {
    if (!sl.sampled || sl.verdict == SweepVerdict::InsideBranch || sl.inlier_points.empty()) continue;
    double sum = 0;
    for (const Eigen::Vector3d& q : sl.inlier_points) sum += std::abs(q.head<2>().norm() - radius);
    t.push_back(sum / static_cast<double>(sl.inlier_points.size()));
    d.push_back(sl.direct_residual);
  }
  auto med = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  return t.empty() ? NAN : med(t) / med(d);
}

TEST(RealData, OnAQuarterArcTheModelScoresAsTheTrueCylinder) {
  // 90 degrees of a 12 cm trunk, 3 mm noise, the skeleton 6 cm off towards the scan. On the
  // table's own points the TRUE cylinder gets 1.06 x the direct residual (a free circle fits
  // its own noise a little better): far below 1.5. The model must get there too: with the
  // swept radius (the axis' smoothed one) around the circle's own centre it got 1.44 x here
  // (1.98 x in fit_bench; a short arc's centre and radius trade off); with its centre refitted
  // for that radius, below 1.2 x.
  Rng rng(25);
  Surface s;
  s.radius = 0.12;
  s.arc = 90.0 * kPi / 180.0;
  PointCloud cloud;
  add_surface(cloud, rng, s);
  const Eigen::Vector3d towards_scan = Eigen::Vector3d::UnitY().cross(axis_dir(s)).normalized();
  const Skeleton sk = straight_skeleton(s, 0.05, 0.06 * towards_scan);
  FitOptions o;
  o.keep_inliers = true;
  Report report;
  const FitResult f = fit_skeleton(cloud, sk, o, Progress::silent(), report);
  EXPECT_LT(truth_ratio(f, s.radius), 1.2);
  EXPECT_LT(f.stats.slice_swept.median, 1.2 * f.stats.slice_direct.median);
  EXPECT_NEAR(middle_radius(f), 0.12, 0.012);
  o.refit_kept_centres = false;
  const FitResult g = fit_skeleton(cloud, sk, o, Progress::silent(), report);
  EXPECT_GT(g.stats.slice_swept.median, 1.3 * g.stats.slice_direct.median);
}

TEST(RealData, TheTrueCylinderIsTheTablesFloorOnNoisyOneSidedScans) {
  // 140 degrees of a 20 cm trunk, 2.5 cm of noise (drone, airborne), leaves in the slab and the
  // skeleton 10 cm off towards the scan: the true cylinder gets 1.32 x the direct fit (each free
  // circle fits its own noise), the model at most 1.3 x.
  Rng rng(26);
  Surface s;
  s.radius = 0.20;
  s.noise = 0.025;
  s.density = 400;
  s.length = 4.0;
  s.arc = 140.0 * kPi / 180.0;
  PointCloud cloud;
  add_surface(cloud, rng, s);
  const std::size_t bark = cloud.size();
  for (std::size_t i = 0; i < bark * 2 / 5; ++i) {
    const double rr = rng.uniform(s.radius + 0.03, 0.7), phi = rng.uniform(0.0, 2 * kPi), z = rng.uniform(0.0, s.length);
    cloud.add_world({rr * std::cos(phi), rr * std::sin(phi), z});
  }
  const Eigen::Vector3d towards_scan = Eigen::Vector3d::UnitY().cross(axis_dir(s)).normalized();
  FitOptions o;
  o.keep_inliers = true;
  Report report;
  const FitResult f = fit_skeleton(cloud, straight_skeleton(s, 0.1, 0.1 * towards_scan), o, Progress::silent(), report);
  EXPECT_LT(truth_ratio(f, s.radius), 1.4);
  EXPECT_LT(f.stats.slice_swept.median, 1.3 * f.stats.slice_direct.median);
  EXPECT_NEAR(middle_radius(f), 0.20, 0.04);
}

TEST(ScanFoliage, CardsLieInTheLeafPointsPlanes) {
  // Leaves: 200 flat patches (5 cm, random orientation) of 20 points each. Every card's centre
  // lies near a leaf's points.
  Rng rng(17);
  PointCloud cloud;
  for (int leaf = 0; leaf < 200; ++leaf) {
    const Eigen::Vector3d c(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(2, 5));
    const Eigen::Vector3d n = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    const Eigen::Vector3d a = n.unitOrthogonal(), b = n.cross(a);
    for (int i = 0; i < 20; ++i) cloud.add_world(c + rng.uniform(-0.025, 0.025) * a + rng.uniform(-0.025, 0.025) * b);
  }
  const std::vector<bool> leaf(cloud.size(), true);
  ScanFoliageOptions o;
  o.leaf_size = 0.05;
  const ScanFoliage f = scan_foliage(cloud, leaf, o);
  ASSERT_GT(f.cards, 150u);
  ASSERT_EQ(f.mesh.materials.size(), 1u);
  EXPECT_EQ(f.mesh.materials[0].name, "leaves");
  EXPECT_EQ(f.mesh.triangle_count(), 2 * f.cards);
  // Winter: bare.
  o.season = Season::Winter;
  EXPECT_EQ(scan_foliage(cloud, leaf, o).cards, 0u);
  // Same seed, same cards; half the cards for LOD.
  o.season = Season::Summer;
  const ScanFoliage g = scan_foliage(cloud, leaf, o);
  EXPECT_EQ(g.mesh.positions, f.mesh.positions);
  EXPECT_EQ(thin_cards(g.mesh, 0.5).triangle_count(), 2 * ((g.cards + 1) / 2));
  // Every card vertex is within a card length of some leaf point.
  for (std::size_t v = 0; v < f.mesh.positions.size(); v += 4) {
    const Eigen::Vector3d centre =
        0.25 * (f.mesh.positions[v] + f.mesh.positions[v + 1] + f.mesh.positions[v + 2] + f.mesh.positions[v + 3]).cast<double>() +
        f.mesh.origin;
    double best = INFINITY;
    for (std::size_t i = 0; i < cloud.size(); ++i) best = std::min(best, (cloud.world(i) - centre).norm());
    EXPECT_LT(best, 0.03) << "card " << v / 4;
  }
}

}  // namespace
}  // namespace treerecon

// Known answers for the fit module: circle fitting, sweeping rules, the cylinder model, closed
// and subdivided meshes, units and skeleton checks, and radii recovered on a synthetic tree.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "treerecon/core/error.h"
#include "treerecon/core/random.h"
#include "treerecon/fit/circle_fit.h"
#include "treerecon/fit/fit.h"
#include "treerecon/fit/tree_mesh.h"
#include "treerecon/skeleton/compare.h"
#include "treerecon/skeleton/skeletonize.h"
#include "treerecon/skeleton/synthetic_tree.h"

namespace treerecon {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(CircleFit, ThroughThreePoints) {
  const auto c = circle_through({1, 0}, {0, 1}, {-1, 0});
  ASSERT_TRUE(c.has_value());
  EXPECT_NEAR(c->first.norm(), 0.0, 1e-12);
  EXPECT_NEAR(c->second, 1.0, 1e-12);
  EXPECT_FALSE(circle_through({0, 0}, {1, 1}, {2, 2}).has_value());
}

TEST(CircleFit, RecoversRadiusOfNoisyPartialSectionWithOutliers) {
  // r = 5 cm centred at (1 cm, -2 cm), 270 degrees of arc, 3 mm noise, 25 % outliers.
  Rng rng(7);
  std::vector<Eigen::Vector2d> pts;
  const Eigen::Vector2d c(0.01, -0.02);
  for (int i = 0; i < 300; ++i) {
    const double a = rng.uniform(0.0, 1.5 * kPi);
    const double r = 0.05 + rng.normal(0.0, 0.003);
    pts.push_back(c + r * Eigen::Vector2d(std::cos(a), std::sin(a)));
  }
  for (int i = 0; i < 100; ++i) pts.emplace_back(rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15));
  CircleFitOptions o;
  o.inlier_distance = 0.006;
  const auto fit = fit_circle(pts, o);
  ASSERT_TRUE(fit.has_value());
  EXPECT_NEAR(fit->radius, 0.05, 0.001);
  EXPECT_NEAR((fit->center - c).norm(), 0.0, 0.001);
  EXPECT_NEAR(fit->residual, 0.003 * std::sqrt(2.0 / kPi), 0.0008);  // E|N(0, s)| = s sqrt(2/pi)
  EXPECT_GE(fit->inliers, 260u);
  EXPECT_GE(fit->coverage, 0.75);  // the arc, plus outliers that fall in the band elsewhere
}

TEST(CircleFit, RejectsShortArcsAndTooFewPoints) {
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i < 50; ++i) {
    const double a = 0.3 * i / 50.0;  // 17 degrees
    pts.emplace_back(0.1 * std::cos(a), 0.1 * std::sin(a));
  }
  EXPECT_FALSE(fit_circle(pts).has_value());
  pts.resize(5);
  EXPECT_FALSE(fit_circle(pts).has_value());
}

// Stem n0..n6 along z (1 m apart); lateral A from n3 (11 cm samples, a little thicker than the
// parent); lateral B from n4 without samples.
struct HandSkeleton {
  Skeleton s;
  std::vector<FitSlice> slices;
  int a1 = 0, a3 = 0, b1 = 0, b2 = 0;
};

HandSkeleton hand_skeleton() {
  HandSkeleton h;
  int prev = -1;
  std::vector<int> stem;
  for (int i = 0; i < 7; ++i) stem.push_back(prev = h.s.add_node({0, 0, double(i)}, 0, prev));
  h.a1 = h.s.add_node({1, 0, 3}, 0, stem[3]);
  const int a2 = h.s.add_node({2, 0, 3}, 0, h.a1);
  h.a3 = h.s.add_node({3, 0, 3}, 0, a2);
  h.b1 = h.s.add_node({0, 1, 4}, 0, stem[4]);
  h.b2 = h.s.add_node({0, 1.5, 4}, 0, h.b1);
  h.slices.resize(h.s.size());
  const double direct[7] = {0.10, 0.10, 0.30, -1, 0.09, 0.08, -1};
  // Well-fitted circles (2 mm mean residual over the whole circle), so the axes are measured.
  auto set = [&](int id, double r) {
    FitSlice& sl = h.slices[static_cast<std::size_t>(id)];
    sl.sampled = true;
    sl.direct_radius = r;
    sl.direct_residual = 0.002;
    sl.coverage = 1.0;
  };
  for (int i = 0; i < 7; ++i) {
    if (direct[i] > 0) set(stem[i], direct[i]);
  }
  for (int id : {h.a1, a2, h.a3}) set(id, 0.11);
  return h;
}

TEST(Sweep, RulesOnHandMadeSkeleton) {
  HandSkeleton h = hand_skeleton();
  const Skeleton out = sweep_radii(h.s, h.slices, FitOptions{});
  auto r = [&](int id) { return out.node(id).radius; };
  // Coherent, reliable samples keep their measured radius (the fit through their window
  // medians, 8.5 cm at n5, only judges them: 8 cm is within 25 % of it).
  EXPECT_DOUBLE_EQ(r(0), 0.10);
  EXPECT_DOUBLE_EQ(r(1), 0.10);
  EXPECT_DOUBLE_EQ(r(4), 0.09);
  EXPECT_DOUBLE_EQ(r(5), 0.08);
  // The spike at n2 is incoherent: replaced by interpolation between n1 and n4 (as is n3).
  EXPECT_FALSE(h.slices[2].consistent);
  EXPECT_EQ(h.slices[2].verdict, SweepVerdict::Incoherent);
  EXPECT_EQ(h.slices[3].verdict, SweepVerdict::Unsampled);
  EXPECT_NEAR(r(2), 0.10 - 0.01 / 3, 1e-12);
  EXPECT_NEAR(r(3), 0.10 - 0.02 / 3, 1e-12);
  // Free end: tapers to the tip radius.
  EXPECT_DOUBLE_EQ(r(6), 0.004);
  // Lateral A has three coherent samples of its own (judged on them, no pipe test) but they
  // are (within 25 %) thicker than its parent: capped at the parent's radius just before the
  // junction (n2).
  EXPECT_EQ(h.slices[static_cast<std::size_t>(h.a1)].verdict, SweepVerdict::Kept);
  EXPECT_FALSE(h.slices[static_cast<std::size_t>(h.a1)].added);
  EXPECT_NEAR(r(h.a1), r(2), 1e-12);
  EXPECT_NEAR(r(h.a3), r(2), 1e-12);
  // Lateral B had no samples: the pipe model, r = r_parent sqrt(1.5 m / 3.5 m), then the taper.
  EXPECT_TRUE(h.slices[static_cast<std::size_t>(h.b1)].added);
  EXPECT_NEAR(r(h.b1), 0.09 * std::sqrt(1.5 / 3.5), 1e-12);
  EXPECT_DOUBLE_EQ(r(h.b2), 0.004);
  // Nothing grows towards the tips (a lateral at most its parent's radius before the junction).
  for (std::size_t i = 0; i < out.size(); ++i) {
    const SkeletonNode& n = out.node(static_cast<int>(i));
    if (n.parent < 0) continue;
    const SkeletonNode& p = out.node(n.parent);
    const double limit = p.parent >= 0 ? std::max(p.radius, out.node(p.parent).radius) : p.radius;
    EXPECT_LE(n.radius, limit + 1e-12) << "node " << i;
  }
}

TEST(Sweep, LateralFarThickerThanItsParentIsRejected) {
  HandSkeleton h = hand_skeleton();
  for (int id : {h.a1, h.a3}) h.slices[static_cast<std::size_t>(id)].direct_radius = 0.2;
  h.slices[static_cast<std::size_t>(h.a1 + 1)].direct_radius = 0.2;
  const Skeleton out = sweep_radii(h.s, h.slices, FitOptions{});
  // 20 cm > 1.25 x the parent's 9.7 cm: not this branch's circles; A is modelled from its parent.
  EXPECT_EQ(h.slices[static_cast<std::size_t>(h.a1)].verdict, SweepVerdict::TooThick);
  EXPECT_TRUE(h.slices[static_cast<std::size_t>(h.a1)].added);
  EXPECT_NEAR(out.node(h.a1).radius, out.node(3).radius * std::sqrt(3.0 / 7.5), 1e-12);
}

TEST(Sweep, PipeModelRejectsThickLateralsWithFewPoorSamples) {
  HandSkeleton h = hand_skeleton();
  h.slices[static_cast<std::size_t>(h.a3)].sampled = false;  // A keeps two samples only
  // ... and they are poor circles (40 % of the ring, 7.5 x the stem's 2 mm noise): the pipe
  // model judges them.
  for (int id : {h.a1, h.a1 + 1}) {
    h.slices[static_cast<std::size_t>(id)].coverage = 0.4;
    h.slices[static_cast<std::size_t>(id)].direct_residual = 0.015;
  }
  const Skeleton out = sweep_radii(h.s, h.slices, FitOptions{});
  // With fewer than 3 coherent samples A must also agree with its parent: A carries 3 m of the
  // 7.5 m beyond n3, so the pipe model gives r(n3) sqrt(3 / 7.5) = 5.9 cm; 11 cm is more than
  // 1.5 x that.
  EXPECT_EQ(h.slices[static_cast<std::size_t>(h.a1)].verdict, SweepVerdict::AbovePipe);
  EXPECT_TRUE(h.slices[static_cast<std::size_t>(h.a1)].added);
  EXPECT_NEAR(out.node(h.a1).radius, out.node(3).radius * std::sqrt(3.0 / 7.5), 1e-12);
  EXPECT_DOUBLE_EQ(out.node(h.a3).radius, 0.004);
}

TEST(Sweep, TightArcsOnALateralAreHeldToTheParentOnly) {
  // The same two samples as one-sided arcs (40 % of the ring) that fit within the stem's noise
  // (2 mm): the scan's word on the radius, held to the parent's radius (at most 1.25 x it), not
  // to the pipe model's 5.9 cm (FitOptions::trust_arcs).
  HandSkeleton h = hand_skeleton();
  h.slices[static_cast<std::size_t>(h.a3)].sampled = false;
  for (int id : {h.a1, h.a1 + 1}) h.slices[static_cast<std::size_t>(id)].coverage = 0.4;
  const Skeleton out = sweep_radii(h.s, h.slices, FitOptions{});
  EXPECT_EQ(h.slices[static_cast<std::size_t>(h.a1)].verdict, SweepVerdict::Kept);
  EXPECT_FALSE(h.slices[static_cast<std::size_t>(h.a1)].added);
  // 11 cm, thicker than the parent at the junction: 0.85 x its 9.3 cm (an axis not measured).
  EXPECT_NEAR(out.node(h.a1).radius, FitOptions{}.child_ratio * out.node(3).radius, 1e-12);
  FitOptions off;
  off.trust_arcs = false;
  HandSkeleton g = hand_skeleton();
  g.slices[static_cast<std::size_t>(g.a3)].sampled = false;
  for (int id : {g.a1, g.a1 + 1}) g.slices[static_cast<std::size_t>(id)].coverage = 0.4;
  sweep_radii(g.s, g.slices, off);
  EXPECT_EQ(g.slices[static_cast<std::size_t>(g.a1)].verdict, SweepVerdict::AbovePipe);
}

// A straight axis along z of n nodes 5 cm apart, every node sampled with radius r[k].
std::pair<Skeleton, std::vector<FitSlice>> sampled_axis(const std::vector<double>& radii) {
  Skeleton s;
  std::vector<FitSlice> sl(radii.size());
  int prev = -1;
  for (std::size_t k = 0; k < radii.size(); ++k) {
    prev = s.add_node({0, 0, 0.05 * static_cast<double>(k)}, 0, prev);
    sl[k].sampled = true;
    sl[k].direct_radius = radii[k];
    sl[k].direct_residual = 0.002;
    sl[k].coverage = 1.0;
    sl[k].center = s.node(prev).position;
  }
  return {s, sl};
}

TEST(Sweep, ACorruptedStretchDoesNotDragTheAxisDown) {
  // 10 cm, with 4 consecutive samples at 4 cm (coherent among themselves, so the window median
  // keeps them) after the 5th node. The old running clamp went 10 -> 4 cm and then, each later
  // 10 cm sample being "much thicker", 0.85 x per node down to nothing.
  std::vector<double> r(20, 0.10);
  for (std::size_t k = 5; k < 9; ++k) r[k] = 0.04;
  auto [s, sl] = sampled_axis(r);
  const Skeleton out = sweep_radii(s, sl, FitOptions{});
  for (std::size_t k = 0; k < 20; ++k) EXPECT_NEAR(out.node(static_cast<int>(k)).radius, 0.10, 1e-12) << "node " << k;
}

TEST(Sweep, UnreliableSamplesAreNotDraggedDownEither) {
  // The same corrupted stretch, but every circle is poor (30 % of the ring covered, as on sparse
  // scans): the axis is not measured. The method's running clamp set a thick sample after a
  // thin one to 0.85 x it, node after node (treels_spruce's stem went from 7 cm to 10 um); the
  // same L1 antitone fit as on measured axes lets the long 10 cm run outvote the 4 cm stretch.
  std::vector<double> r(20, 0.10);
  for (std::size_t k = 5; k < 9; ++k) r[k] = 0.04;
  auto [s, sl] = sampled_axis(r);
  for (FitSlice& f : sl) f.coverage = 0.3;
  const Skeleton out = sweep_radii(s, sl, FitOptions{});
  for (int k = 0; k < 19; ++k) EXPECT_NEAR(out.node(k).radius, 0.10, 1e-12) << k;
  for (int k = 1; k < 20; ++k) EXPECT_LE(out.node(k).radius, out.node(k - 1).radius + 1e-12) << k;
}

TEST(Sweep, OneThinPoorSliceLowOnAStemDoesNotThinTheRest) {
  // Poor circles (30 % of the ring) up a 10 cm stem with every other node unsampled, two
  // coherent 6 cm slices at the base (cut by the ground): the stem keeps 10 cm (the clamp
  // ratcheted it down by 0.85 per node from there).
  std::vector<double> r(30, 0.10);
  r[0] = r[2] = 0.06;
  auto [s, sl] = sampled_axis(r);
  for (std::size_t k = 0; k < sl.size(); ++k) {
    sl[k].coverage = 0.3;
    if (k % 2 == 1) sl[k].sampled = false;
  }
  const Skeleton out = sweep_radii(s, sl, FitOptions{});
  for (int k = 2; k < 28; ++k) EXPECT_NEAR(out.node(k).radius, 0.10, 1e-12) << k;
}

TEST(Sweep, PastTheMeasurementTheStemTapersByThePipeModel) {
  // A stem of 40 nodes 5 cm apart, a 0.5 m lateral (10 unsampled nodes) at node 20. Nodes 0-14
  // are clean 10 cm circles (residual 2 mm: the bark's noise); from node 15 on, a crown: circles
  // that also read 10 cm and fit within 15 % of it (15 mm), but at 7.5x the bark's noise. The
  // old sweep kept them and held 10 cm to the top; now the measurement ends where reliable
  // samples thin out (node 17: the last node with half of its 2 window of 7 nodes reliable),
  // and from there the pipe model bounds the radius (r^2 proportional to the length carried).
  std::vector<double> r(40, 0.10);
  auto [s, sl] = sampled_axis(r);
  for (std::size_t k = 15; k < 40; ++k) sl[k].direct_residual = 0.015;
  int prev = 20;
  for (int k = 1; k <= 10; ++k) {
    prev = s.add_node({0.05 * k, 0, 1.0}, 0, prev);
    sl.push_back(FitSlice{});
  }
  const FitOptions o;
  EXPECT_NEAR(scan_noise(s, sl, o), 0.002, 1e-12);
  const Skeleton out = sweep_radii(s, sl, o);
  for (int k = 0; k <= 17; ++k) EXPECT_NEAR(out.node(k).radius, 0.10, 1e-12) << k;
  // Length carried by node k and the edge into it: 5 cm per stem edge above, plus the lateral.
  auto carried = [](int k) { return 0.05 * (39 - k) + (k <= 20 ? 0.5 : 0.0) + 0.05; };
  // The free end's linear taper to the tip radius, from node 17 on, where the pipe model is not lower.
  auto taper = [&](int k) { return 0.10 + (k - 17) / 22.0 * (o.tip_radius - 0.10); };
  for (int k : {21, 25, 30}) {
    EXPECT_NEAR(out.node(k).radius, std::min(taper(k), 0.10 * std::sqrt(carried(k) / carried(17))), 1e-9) << k;
  }
  EXPECT_LT(out.node(21).radius, taper(21) - 0.005);  // the pipe model binds past the lateral
  for (int k = 1; k < 40; ++k) EXPECT_LE(out.node(k).radius, out.node(k - 1).radius + 1e-12) << k;
  EXPECT_EQ(sl[30].verdict, SweepVerdict::Incoherent);
}

TEST(Sweep, TwoReliableLateralSamplesAreHeldToTheParentOnly) {
  // The same two 11 cm samples as well-fitted circles: the pipe model (5.9 cm from the
  // skeleton's lengths) does not overrule them; they are kept, at most the parent's radius.
  HandSkeleton h = hand_skeleton();
  h.slices[static_cast<std::size_t>(h.a3)].sampled = false;
  const Skeleton out = sweep_radii(h.s, h.slices, FitOptions{});
  EXPECT_EQ(h.slices[static_cast<std::size_t>(h.a1)].verdict, SweepVerdict::Kept);
  EXPECT_FALSE(h.slices[static_cast<std::size_t>(h.a1)].added);
  EXPECT_NEAR(out.node(h.a1).radius, FitOptions{}.child_ratio * out.node(3).radius, 1e-12);  // > 5.9 cm
}

TEST(Sweep, ReliableSamplesPastTheMeasurementKeepTheirRadius) {
  // A 5 cm branch of even radius, 30 nodes; nodes 0-9 are clean circles, then only every third
  // one is (the others cover 40 % of the ring: a sparse scan). The measurement ends at node 13
  // (the last with half of its window of 7 reliable); past it, every reliable sample no thicker
  // than the measured radius is kept: 15, 18, 21, 24, 27 (the pipe model from node 13 read
  // 4.7 cm at node 15 and 3.6 cm at node 21; the pipe test from the last kept one dropped 24 and
  // 27). After the last kept one, the taper bounded by the pipe model from it.
  auto [s, sl] = sampled_axis(std::vector<double>(30, 0.05));
  for (std::size_t k = 10; k < 30; ++k) sl[k].coverage = k % 3 == 0 ? 0.7 : 0.4;
  const FitOptions o;
  const Skeleton out = sweep_radii(s, sl, o);
  for (int k = 0; k <= 27; ++k) EXPECT_NEAR(out.node(k).radius, 0.05, 1e-12) << k;
  EXPECT_EQ(sl[27].verdict, SweepVerdict::Kept);
  auto taper = [&](int k) { return 0.05 + (k - 27) / 2.0 * (o.tip_radius - 0.05); };
  for (int k : {28, 29}) {
    EXPECT_NEAR(out.node(k).radius, std::min(taper(k), 0.05 * std::sqrt((30.0 - k) / 3.0)), 1e-9) << k;
  }
}

TEST(Sweep, TwoOrThreeThinSlicesAtTheBaseDoNotCapTheStem) {
  // The lowest slices of a scan are often cut by the ground or the crop: three coherent, well
  // fitted 11 cm circles below a 15 cm stem. The stem's bound was the median of its first three
  // kept samples (11 cm), so every 15 cm sample was "too thick" and the stem read 11 cm; it is
  // now the median of the first 7 reliable ones.
  std::vector<double> r(20, 0.15);
  for (std::size_t k = 0; k < 3; ++k) r[k] = 0.11;
  auto [s, sl] = sampled_axis(r);
  const Skeleton out = sweep_radii(s, sl, FitOptions{});
  for (int k = 0; k < 20; ++k) EXPECT_NEAR(out.node(k).radius, 0.15, 1e-12) << k;
}

TEST(Sweep, ThickThenThinFollowsTheStep) {
  // A real step (a stem that continues as a thinner branch): 12 cm then 3 cm; noise on both.
  std::vector<double> r;
  for (int k = 0; k < 12; ++k) r.push_back(0.12 + (k % 2 ? 0.003 : -0.003));
  for (int k = 0; k < 12; ++k) r.push_back(0.03 + (k % 2 ? 0.001 : -0.001));
  auto [s, sl] = sampled_axis(r);
  const Skeleton out = sweep_radii(s, sl, FitOptions{});
  for (int k = 0; k < 10; ++k) EXPECT_NEAR(out.node(k).radius, 0.12, 0.004) << k;
  for (int k = 14; k < 24; ++k) EXPECT_NEAR(out.node(k).radius, 0.03, 0.0015) << k;
  // The reliable circles keep their measured radii: no growth beyond the noise (2 x 3 mm).
  for (int k = 1; k < 24; ++k) EXPECT_LE(out.node(k).radius, out.node(k - 1).radius + 0.006 + 1e-12) << k;
  for (int k = 0; k < 10; ++k) EXPECT_DOUBLE_EQ(out.node(k).radius, r[static_cast<std::size_t>(k)]) << k;
}

TEST(Sweep, LateralSamplesInsideTheParentAreDropped) {
  // Stem r = 15 cm along z; a lateral along +x from z = 1 m whose first two nodes lie inside the
  // stem (their slices cut the stem: 15 cm circles), the rest on a 5 cm branch.
  Skeleton s;
  std::vector<int> stem;
  int prev = -1;
  for (int i = 0; i < 11; ++i) stem.push_back(prev = s.add_node({0, 0, 0.2 * i}, 0, prev));
  std::vector<int> lat;
  prev = stem[5];
  for (double x : {0.05, 0.10, 0.20, 0.30, 0.40, 0.50}) lat.push_back(prev = s.add_node({x, 0, 1.0}, 0, prev));
  std::vector<FitSlice> sl(s.size());
  auto set = [&](int id, double r) {
    FitSlice& f = sl[static_cast<std::size_t>(id)];
    f.sampled = true;
    f.direct_radius = r;
    f.direct_residual = 0.002;
    f.coverage = 1.0;
  };
  for (int id : stem) set(id, 0.15);
  for (std::size_t k = 0; k < lat.size(); ++k) set(lat[k], k < 2 ? 0.15 : 0.05);
  const Skeleton out = sweep_radii(s, sl, FitOptions{});
  EXPECT_EQ(sl[static_cast<std::size_t>(lat[0])].verdict, SweepVerdict::InsideBranch);
  EXPECT_EQ(sl[static_cast<std::size_t>(lat[1])].verdict, SweepVerdict::InsideBranch);
  for (std::size_t k = 2; k < lat.size(); ++k) EXPECT_EQ(sl[static_cast<std::size_t>(lat[k])].verdict, SweepVerdict::Kept);
  // Four coherent samples of its own: 5 cm, held back to the junction (not 15 cm).
  for (int id : lat) EXPECT_NEAR(out.node(id).radius, 0.05, 1e-12);
}

// Points on the lateral surface of a cylinder (axis a -> b, radius r), ~density per m^2,
// Gaussian noise; points inside `skip` (another cylinder) are left out, as a scanner would.
void add_cylinder(PointCloud& c, Rng& rng, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r,
                  double density, double noise, const AxisSegment* skip = nullptr) {
  const Eigen::Vector3d d = (b - a).normalized();
  const Eigen::Vector3d u = d.unitOrthogonal(), v = d.cross(u);
  const double len = (b - a).norm();
  const int n = static_cast<int>(2 * kPi * r * len * density);
  for (int i = 0; i < n; ++i) {
    const double t = rng.uniform(0.0, len), phi = rng.uniform(0.0, 2 * kPi);
    const Eigen::Vector3d p = a + t * d + r * (std::cos(phi) * u + std::sin(phi) * v);
    if (skip && point_segment_distance(p, skip->a, skip->b) < skip->radius) continue;
    c.add_world(p + Eigen::Vector3d(rng.normal(0, noise), rng.normal(0, noise), rng.normal(0, noise)));
  }
}

TEST(FitSkeleton, StemContinuationLabelledALateralKeepsItsRadius) {
  // Stem r = 12 cm from z = 0 to 3 m; at 1.5 m a 3 m long 3 cm branch. The branch carries more
  // length than the stem above the junction, so the skeleton's Gravelius axis turns into it and
  // the stem's upper half is a lateral (the failure of issue #7: swept to the tip radius).
  Rng rng(3);
  PointCloud cloud;
  const AxisSegment stem{{0, 0, 0}, {0, 0, 3}, 0.12};
  const Eigen::Vector3d j(0, 0, 1.5), tip(3, 0, 1.9);
  add_cylinder(cloud, rng, stem.a, stem.b, stem.radius, 2500, 0.003);
  add_cylinder(cloud, rng, j, tip, 0.03, 2500, 0.003, &stem);
  Skeleton sk;
  int prev = -1, junction = -1;
  for (int i = 0; i <= 30; ++i) {
    prev = sk.add_node({0, 0, 0.05 * i}, 0, prev);
    if (i == 30) junction = prev;
  }
  std::vector<int> top;
  for (int i = 31; i <= 60; ++i) top.push_back(prev = sk.add_node({0, 0, 0.05 * i}, 0, prev));
  prev = junction;
  for (int i = 1; i <= 60; ++i) prev = sk.add_node(j + (tip - j) * (i / 60.0), 0, prev);
  const std::vector<Branch> axes = sk.axes();
  ASSERT_EQ(axes.size(), 2u);
  ASSERT_EQ(axes[1].nodes[1], top.front());  // the stem's top is the lateral
  Report report;
  const FitResult fit = fit_skeleton(cloud, sk, FitOptions{}, Progress::silent(), report);
  // Within 10 % over the top's middle 80 % (the last nodes taper to the tip).
  for (std::size_t k = 3; k + 3 < top.size(); ++k) {
    EXPECT_NEAR(fit.skeleton.node(top[k]).radius, 0.12, 0.012) << "stem node " << k << " above the junction";
  }
  // And the branch keeps its own 3 cm beyond the stem's surface.
  const std::vector<int>& branch = axes[0].nodes;
  for (std::size_t k = 36; k + 5 < branch.size(); ++k) EXPECT_NEAR(fit.skeleton.node(branch[k]).radius, 0.03, 0.003) << k;
}

TEST(FitSkeleton, ZigzagSkeletonInsideAStemGetsNormalCrossSections) {
  // A 15 cm stem along z; the skeleton zigzags 8 cm sideways over 0.3 m (as skeletons do at
  // junctions). Slices normal to the zigzag edges cut ellipses; the second pass cuts normal to
  // the stem, and the centre line goes through the circle centres: radius and length right.
  Rng rng(5);
  PointCloud cloud;
  add_cylinder(cloud, rng, {0, 0, 0}, {0, 0, 2}, 0.15, 3000, 0.003);
  Skeleton sk;
  int prev = -1;
  for (int i = 0; i <= 40; ++i) {
    const double z = 0.05 * i;
    const double x = (i >= 18 && i <= 24) ? 0.08 * (1.0 - std::abs(i - 21) / 3.0) * (i % 2 ? 1 : -1) : 0.0;
    prev = sk.add_node({x, 0, z}, 0, prev);
  }
  Report report;
  const FitResult fit = fit_skeleton(cloud, sk, FitOptions{}, Progress::silent(), report);
  EXPECT_GT(fit.resampled, 0u);
  for (int i = 2; i <= 36; ++i) EXPECT_NEAR(fit.skeleton.node(i).radius, 0.15, 0.0075) << "node " << i;
  double len = 0;
  for (int i = 1; i <= 40; ++i) len += (fit.skeleton.node(i).position - fit.skeleton.node(i - 1).position).norm();
  EXPECT_NEAR(len, 2.0, 0.06);
}

TEST(FitCylinderModel, VolumeOfKnownCylinderTree) {
  FitResult fit;
  Skeleton& s = fit.skeleton;
  const int n0 = s.add_node({0, 0, 0}, 0.1, -1);
  const int n1 = s.add_node({0, 0, 1}, 0.1, n0);
  s.add_node({0, 0, 2}, 0.1, n1);
  s.add_node({1, 0, 1}, 0.05, n1);
  fit.slices.resize(4);
  for (std::size_t i = 0; i < 4; ++i) {
    fit.slices[i].sampled = i != 3;
    fit.slices[i].swept_radius = s.node(static_cast<int>(i)).radius;
    fit.slices[i].direct_radius = i == 2 ? 0.12 : s.node(static_cast<int>(i)).radius;
    fit.slices[i].swept_residual = 0.002;
    fit.slices[i].coverage = 0.5;
    fit.slices[i].added = i == 3;
  }
  const CylinderModel m = fit_cylinder_model(fit);
  ASSERT_EQ(m.size(), 3u);
  const TreeSummary t = m.summary();
  // Trunk 2 m at r = 10 cm; the lateral 1 m at its own 5 cm (not the junction's 10 cm).
  EXPECT_NEAR(t.trunk_volume, kPi * 0.01 * 2, 1e-12);
  EXPECT_NEAR(t.branch_volume, kPi * 0.0025, 1e-12);
  EXPECT_NEAR(t.total_volume, kPi * 0.0225, 1e-12);
  const QsmCylinder& top = m.cylinders()[1];
  EXPECT_NEAR(top.unmodified_radius, 0.11, 1e-12);  // mean of the direct 0.10 and 0.12
  EXPECT_NEAR(top.mad, 0.002, 1e-12);
  EXPECT_FALSE(top.added);
  const QsmCylinder& lat = m.cylinders()[2];
  EXPECT_TRUE(lat.added);
  EXPECT_TRUE(std::isnan(lat.mad));
  EXPECT_EQ(lat.surface_coverage, 0.0);
}

double signed_volume(const Mesh& m) {
  double v = 0;
  for (std::size_t t = 0; t + 2 < m.indices.size(); t += 3) {
    const Eigen::Vector3d a = m.positions[m.indices[t]].cast<double>();
    const Eigen::Vector3d b = m.positions[m.indices[t + 1]].cast<double>();
    const Eigen::Vector3d c = m.positions[m.indices[t + 2]].cast<double>();
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

// A trunk with a junction of three children (a trifurcation) plus a continuing stem.
Skeleton trifurcation() {
  Skeleton s;
  const int n0 = s.add_node({0, 0, 0}, 0.1, -1);
  const int n1 = s.add_node({0, 0, 1}, 0.09, n0);
  const int n2 = s.add_node({0, 0, 1.6}, 0.08, n1);
  s.add_node({0, 0, 2.2}, 0.06, n2);
  for (int k = 0; k < 3; ++k) {
    const double a = 2 * kPi * k / 3;
    const int c = s.add_node({0.5 * std::cos(a), 0.5 * std::sin(a), 1.3}, 0.04, n1);
    s.add_node({1.0 * std::cos(a), 1.0 * std::sin(a), 1.6}, 0.03, c);
  }
  return s;
}

TEST(TreeMesh, JunctionsClosedIncludingTrifurcation) {
  const Skeleton s = trifurcation();
  Mesh open = mesh_skeleton(s);
  const MeshTopology before = mesh_topology(open);
  EXPECT_GT(before.boundary_edges, 0u);  // the laterals' bases inside the parent
  const std::size_t loops = close_boundaries(open);
  EXPECT_EQ(loops, 3u);
  const MeshTopology after = mesh_topology(open);
  EXPECT_TRUE(after.closed()) << after.boundary_edges << " boundary, " << after.non_manifold_edges << " non-manifold";
  EXPECT_EQ(after.components, 4u);  // stem + three laterals, each closed
  EXPECT_GT(signed_volume(open), 0.0);  // wound outward
}

TEST(TreeMesh, SubdivisionKeepsTheMeshClosedAndTheVolume) {
  const Skeleton s = trifurcation();
  TreeMeshOptions o;
  const Mesh coarse = tree_mesh(s, o);
  o.subdivide = 2;
  const Mesh fine = tree_mesh(s, o);
  const MeshTopology t = mesh_topology(fine);
  EXPECT_TRUE(t.closed()) << t.boundary_edges << " boundary, " << t.non_manifold_edges << " non-manifold, "
                          << t.inconsistent_edges << " flipped";
  EXPECT_EQ(t.components, 4u);
  EXPECT_GT(fine.triangle_count(), 8 * coarse.triangle_count());
  // Ring radii are pre-scaled for the B-spline shrinkage: the volume stays within 7 % (measured
  // +5.7 %; without the pre-scaling it shrinks by more).
  const double vc = signed_volume(coarse), vf = signed_volume(fine);
  EXPECT_NEAR(vf / vc, 1.0, 0.07) << vc << " vs " << vf;
  EXPECT_EQ(fine.uvs.size(), fine.positions.size());
  EXPECT_THROW(tree_mesh(s, TreeMeshOptions{.subdivide = 5}), InputError);
}

TEST(Units, WarningsAndScaling) {
  PointCloud c;
  c.set_origin({500000.0, 5000000.0, 0.0});
  c.add_world({500000.0, 5000000.0, 0.0});
  c.add_world({500000.5, 5000000.0, 12000.0});
  EXPECT_NE(units_warning(c, "a.xyz").find("--units mm"), std::string::npos) << units_warning(c, "a.xyz");
  scale_cloud(c, metres_per_unit(parse_length_unit("mm")));
  EXPECT_EQ(units_warning(c, "a.xyz"), "");
  EXPECT_NEAR(c.world(1).x(), 500.0005, 1e-6);
  EXPECT_NEAR(c.world(1).z(), 12.0, 1e-5);
  PointCloud ft;
  ft.add_world({0, 0, 0});
  ft.add_world({0, 0, 150});
  EXPECT_NE(units_warning(ft, "b.xyz").find("--units ft"), std::string::npos);
  // Centred on the origin on every axis (a normalised export): the scale is unknown.
  PointCloud centred;
  for (const double z : {-1.5, 1.5}) centred.add_world({z * 0.5, -z * 0.5, z});
  EXPECT_NE(units_warning(centred, "n.xyz").find("scale is unknown"), std::string::npos) << units_warning(centred, "n.xyz");
  // A scan standing on z = 0 is not centred.
  PointCloud standing;
  for (const double z : {0.0, 3.0}) standing.add_world({-0.5, 0.5, z});
  EXPECT_EQ(units_warning(standing, "s.xyz"), "");
  EXPECT_THROW(parse_length_unit("yards"), InputError);
  EXPECT_DOUBLE_EQ(metres_per_unit(LengthUnit::Foot), 0.3048);
}

TEST(SkeletonCheck, FarAwayOrOtherUnitsIsAnError) {
  const SyntheticAxisTree t = make_synthetic_axis_tree({.points = 3000});
  Skeleton s;
  const int r = s.add_node({0, 0, 0}, 0, -1);
  s.add_node({0, 0, 4}, 0, r);
  EXPECT_NO_THROW(check_skeleton_matches(t.cloud, s, "sk.json"));
  Skeleton far = s;
  for (std::size_t i = 0; i < far.size(); ++i) far.node(static_cast<int>(i)).position.x() += 50.0;
  try {
    check_skeleton_matches(t.cloud, far, "sk.json");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sk.json: the skeleton does not match the cloud"), std::string::npos) << e.what();
  }
  Skeleton mm = s;
  scale_skeleton(mm, 1000.0);
  try {
    check_skeleton_matches(t.cloud, mm, "sk.json");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("other units"), std::string::npos) << e.what();
  }
}

TEST(FitSkeleton, RecoversRadiiOnSyntheticTreeWith3mmNoise) {
  SyntheticAxisTreeOptions so;
  so.points = 8000;
  so.noise = 0.003;
  so.first_order = 3;
  so.second_order = 0;
  const SyntheticAxisTree t = make_synthetic_axis_tree(so);
  Report report;
  const Skeleton sk = skeletonize(t.cloud, "synthetic", SkeletonOptions{}, Progress::silent(), report);
  const FitResult fit = fit_skeleton(t.cloud, sk, FitOptions{}, Progress::silent(), report);
  EXPECT_TRUE(fit.trunk_found);
  EXPECT_GT(fit.stats.sampled, fit.stats.nodes / 2);
  // Per true cylinder: the median swept radius of the nodes along its middle 80 %. The trunk
  // within 10 %; branches of r >= 3 cm within 25 % (bench/results/fit.md has the full
  // measurement: most branches are within a few %, a few are not).
  int checked = 0;
  for (const AxisSegment& c : t.axes) {
    std::vector<double> r;
    const Eigen::Vector3d d = c.b - c.a;
    for (const SkeletonNode& n : fit.skeleton.nodes()) {
      const double u = (n.position - c.a).dot(d) / d.squaredNorm();
      if (u < 0.1 || u > 0.9) continue;
      if (point_segment_distance(n.position, c.a, c.b) > 0.5 * c.radius) continue;
      r.push_back(n.radius);
    }
    if (c.radius < 0.03 || r.size() < 2) continue;
    std::nth_element(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(r.size() / 2), r.end());
    const bool trunk = std::abs(d.normalized().z()) > 0.99 && c.a.head<2>().norm() < 1e-9;
    EXPECT_NEAR(r[r.size() / 2] / c.radius, 1.0, trunk ? 0.10 : 0.25) << "cylinder of radius " << c.radius;
    ++checked;
  }
  EXPECT_GE(checked, 4);
  const std::string table = residual_table(fit.stats);
  EXPECT_NE(table.find("per slice"), std::string::npos);
  EXPECT_NE(table.find("sweeping"), std::string::npos);
}

TEST(FitSkeleton, NothingNearTheSkeletonIsAnError) {
  const SyntheticAxisTree t = make_synthetic_axis_tree({.points = 3000});
  Skeleton s;
  const int r = s.add_node({20, 0, 0}, 0, -1);
  s.add_node({20, 0, 4}, 0, r);
  Report report;
  try {
    fit_skeleton(t.cloud, s, FitOptions{}, Progress::silent(), report, "c.xyz", "s.json");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("c.xyz: no cross-section could be fitted"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace treerecon

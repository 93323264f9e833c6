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
  EXPECT_NEAR(fit->coverage, 0.75, 0.07);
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

// Stem n0..n6 along z (1 m apart); lateral A from n3 (samples thicker than the parent); lateral
// B from n4 without samples.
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
  for (int i = 0; i < 7; ++i) {
    if (direct[i] > 0) {
      h.slices[static_cast<std::size_t>(stem[i])].sampled = true;
      h.slices[static_cast<std::size_t>(stem[i])].direct_radius = direct[i];
    }
  }
  for (int id : {h.a1, a2, h.a3}) {
    h.slices[static_cast<std::size_t>(id)].sampled = true;
    h.slices[static_cast<std::size_t>(id)].direct_radius = 0.2;
  }
  return h;
}

TEST(Sweep, RulesOnHandMadeSkeleton) {
  HandSkeleton h = hand_skeleton();
  FitOptions o;
  o.tip_radius = 0.004;
  o.pipe_tolerance = 1e9;  // this test is about the 0.85 rule (see PipeModelRejectsThickLaterals)
  const Skeleton out = sweep_radii(h.s, h.slices, o);
  auto r = [&](int id) { return out.node(id).radius; };
  // Consistent samples kept (smoothed by the median of their consistent neighbours: n5 sees
  // n4 and itself).
  EXPECT_DOUBLE_EQ(r(0), 0.10);
  EXPECT_DOUBLE_EQ(r(1), 0.10);
  EXPECT_DOUBLE_EQ(r(4), 0.09);
  EXPECT_DOUBLE_EQ(r(5), 0.085);
  // The spike at n2 is inconsistent: replaced by interpolation between n1 and n4 (as is n3).
  EXPECT_FALSE(h.slices[2].consistent);
  EXPECT_NEAR(r(2), 0.10 - 0.01 / 3, 1e-12);
  EXPECT_NEAR(r(3), 0.10 - 0.02 / 3, 1e-12);
  // Free end: tapers to the tip radius.
  EXPECT_DOUBLE_EQ(r(6), 0.004);
  // Lateral A is thicker than its parent: 0.85 x the parent's radius at the junction.
  EXPECT_NEAR(r(h.a1), 0.85 * r(3), 1e-12);
  EXPECT_NEAR(r(h.a3), 0.85 * r(3), 1e-12);
  // Lateral B had no samples: the pipe model, r = r_parent sqrt(1.5 m / 3.5 m), then the taper.
  EXPECT_TRUE(h.slices[static_cast<std::size_t>(h.b1)].added);
  EXPECT_NEAR(r(h.b1), 0.09 * std::sqrt(1.5 / 3.5), 1e-12);
  EXPECT_DOUBLE_EQ(r(h.b2), 0.004);
  // Nothing grows towards the tips.
  for (std::size_t i = 0; i < out.size(); ++i) {
    const SkeletonNode& n = out.node(static_cast<int>(i));
    if (n.parent >= 0) EXPECT_LE(n.radius, out.node(n.parent).radius + 1e-12) << "node " << i;
  }
}

TEST(Sweep, PipeModelRejectsThickLaterals) {
  HandSkeleton h = hand_skeleton();
  const Skeleton out = sweep_radii(h.s, h.slices, FitOptions{});
  // A carries 3 m of the 7.5 m beyond n3: the pipe model gives r(n3) sqrt(3 / 7.5); its 0.2 m
  // samples are more than 1.5 x that, so none is consistent and A takes the pipe radius.
  EXPECT_FALSE(h.slices[static_cast<std::size_t>(h.a1)].consistent);
  EXPECT_TRUE(h.slices[static_cast<std::size_t>(h.a1)].added);
  EXPECT_NEAR(out.node(h.a1).radius, out.node(3).radius * std::sqrt(3.0 / 7.5), 1e-12);
  EXPECT_DOUBLE_EQ(out.node(h.a3).radius, 0.004);
}

TEST(Sweep, SmoothedAndNonIncreasingAlongAnAxis) {
  Skeleton s;
  int prev = -1;
  for (int i = 0; i < 8; ++i) prev = s.add_node({0, 0, double(i)}, 0, prev);
  std::vector<FitSlice> sl(8);
  // Noise on 10 cm, then a jump to 20 cm (thicker than the parent by more than the tolerance).
  const double d[8] = {0.10, 0.11, 0.10, 0.11, 0.20, 0.20, 0.20, 0.20};
  for (int i = 0; i < 8; ++i) sl[static_cast<std::size_t>(i)].sampled = true, sl[static_cast<std::size_t>(i)].direct_radius = d[i];
  const Skeleton out = sweep_radii(s, sl, FitOptions{});
  // Window medians: {.10,.11,.10,.11} -> .105 (n0), .11 (n1 sees .20 too), then the monotone pass.
  EXPECT_NEAR(out.node(0).radius, 0.105, 1e-12);
  EXPECT_NEAR(out.node(1).radius, 0.105, 1e-12);  // .11 > .105 within 25 %: clamped
  EXPECT_NEAR(out.node(2).radius, 0.105, 1e-12);
  // n4's median is .20 > 1.25 x its predecessor: 0.85 x the predecessor; so on (each .20 jumps).
  const double r3 = out.node(3).radius;
  EXPECT_LE(r3, 0.105 + 1e-12);
  EXPECT_NEAR(out.node(4).radius, 0.85 * r3, 1e-12);
  for (int i = 1; i < 8; ++i) EXPECT_LE(out.node(i).radius, out.node(i - 1).radius + 1e-12);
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
  // Ring radii are pre-scaled for the B-spline shrinkage: the volume stays within 5 %.
  const double vc = signed_volume(coarse), vf = signed_volume(fine);
  EXPECT_NEAR(vf / vc, 1.0, 0.05) << vc << " vs " << vf;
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
  so.points = 15000;
  so.noise = 0.003;
  so.first_order = 3;
  so.second_order = 0;
  const SyntheticAxisTree t = make_synthetic_axis_tree(so);
  Report report;
  const Skeleton sk = skeletonize(t.cloud, "synthetic", SkeletonOptions{}, Progress::silent(), report);
  const FitResult fit = fit_skeleton(t.cloud, sk, FitOptions{}, Progress::silent(), report);
  EXPECT_TRUE(fit.trunk_found);
  EXPECT_GT(fit.stats.sampled, fit.stats.nodes / 2);
  // Per true cylinder: the median swept radius of the nodes along its middle 80 %.
  for (const AxisSegment& c : t.axes) {
    std::vector<double> r;
    const Eigen::Vector3d d = c.b - c.a;
    for (const SkeletonNode& n : fit.skeleton.nodes()) {
      const double u = (n.position - c.a).dot(d) / d.squaredNorm();
      if (u < 0.1 || u > 0.9) continue;
      if (point_segment_distance(n.position, c.a, c.b) > 0.5 * c.radius) continue;
      r.push_back(n.radius);
    }
    ASSERT_GE(r.size(), 2u) << "cylinder of radius " << c.radius;
    std::nth_element(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(r.size() / 2), r.end());
    EXPECT_NEAR(r[r.size() / 2] / c.radius, 1.0, 0.10) << "cylinder of radius " << c.radius;
  }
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

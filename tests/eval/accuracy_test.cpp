// Accuracy against ground truth: the truth against itself gives zero error, known
// perturbations give themselves back.
#include <gtest/gtest.h>

#include <cmath>

#include "treerecon/core/error.h"
#include "treerecon/eval/accuracy.h"
#include "treerecon/mesh/tube_mesher.h"
#include "treerecon/synth/dataset.h"

namespace treerecon {
namespace {

Skeleton truth_skeleton() {
  Skeleton s;
  const int n0 = s.add_node({0, 0, 0}, 0.10, -1);
  const int n1 = s.add_node({0, 0, 1}, 0.09, n0);
  const int n2 = s.add_node({0, 0, 2}, 0.08, n1);
  s.add_node({0, 0, 3}, 0.05, n2);
  const int b1 = s.add_node({0.5, 0, 2.5}, 0.03, n2);
  const int b2 = s.add_node({1.0, 0.1, 2.8}, 0.02, b1);
  s.add_node({1.3, 0.1, 3.1}, 0.008, b2);
  return s;
}

GroundTruth make_truth() {
  GroundTruth t;
  t.dir = "memory";
  t.skeleton = truth_skeleton();
  t.cylinders = CylinderModel::from_skeleton(t.skeleton);
  t.summary = t.cylinders.summary();
  TubeOptions to;
  to.bark_texture = false;
  t.meshes = {mesh_skeleton(t.skeleton, to)};
  Aabb3d box;
  for (const auto& p : t.meshes[0].positions) box.extend(p.cast<double>());
  t.camera = synth::front_camera(box, 200, 200);
  t.mask = rasterize_silhouette(t.meshes, *t.camera);
  return t;
}

AccuracyOptions fast_options() {
  AccuracyOptions o;
  o.surface.sample_spacing = 0.01;
  return o;
}

TEST(Accuracy, TruthAgainstItselfHasNoError) {
  const GroundTruth t = make_truth();
  ASSERT_TRUE(std::isfinite(t.summary.dbh));
  for (const Reconstruction& rec : {reconstruction_from_skeleton(t.skeleton), reconstruction_from_cylinders(t.cylinders)}) {
    const AccuracyResult r = evaluate(rec, t, fast_options());
    ASSERT_EQ(r.radius.size(), 5u);
    std::size_t matched = 0;
    for (const auto& c : r.radius) {
      EXPECT_EQ(c.matched, c.samples);
      EXPECT_NEAR(c.mean_abs, 0.0, 1e-12);
      EXPECT_NEAR(c.mean_rel, 0.0, 1e-12);
      matched += c.matched;
    }
    EXPECT_GT(matched, 300u);
    EXPECT_DOUBLE_EQ(*r.precision, 1.0);
    EXPECT_DOUBLE_EQ(*r.recall, 1.0);
    EXPECT_NEAR(r.volume_rel_error(), 0.0, 1e-12);
    ASSERT_TRUE(r.dbh && r.truth_dbh);
    EXPECT_NEAR(*r.dbh - *r.truth_dbh, 0.0, 1e-12);
    ASSERT_TRUE(r.iou);
    if (rec.kind == ReconstructionKind::Skeleton) {
      // The same tubes: the surfaces coincide and so do the silhouettes.
      EXPECT_DOUBLE_EQ(*r.iou, 1.0);
      // surface_distance.h measures to the triangles of the nearest samples: exact up to a
      // fraction of a millimetre where a point's own triangle is not among them.
      EXPECT_LT(r.surface.points_median, 1e-5);
      EXPECT_LT(r.surface.surface_median, 1e-5);
      EXPECT_LT(r.surface.points_p95, 1e-3);
      EXPECT_EQ(r.invented_share, 0.0);
      EXPECT_EQ(r.missed_share, 0.0);
    } else {
      EXPECT_GT(*r.iou, 0.8);  // 12-sided cylinders without junction overlap against smooth tubes
    }
  }
  // A mesh reconstruction: the truth mesh itself.
  const AccuracyResult m = evaluate(reconstruction_from_meshes(t.meshes), t, fast_options());
  EXPECT_TRUE(m.radius.empty());
  EXPECT_FALSE(m.precision);
  EXPECT_EQ(m.volume_method, "mesh");
  EXPECT_NEAR(m.volume_rel_error(), 0.0, 1e-12);
  EXPECT_GT(m.truth_volume, 0.05);
  EXPECT_DOUBLE_EQ(*m.iou, 1.0);
  EXPECT_LT(m.surface.points_median, 1e-5);
  ASSERT_TRUE(m.dbh);
  EXPECT_NEAR(*m.dbh, *m.truth_dbh, 0.02 * *m.truth_dbh);  // a polygon section against the circle
}

TEST(Accuracy, RadiiTimesOnePointOneGiveTenPercent) {
  const GroundTruth t = make_truth();
  Skeleton s = t.skeleton;
  for (std::size_t i = 0; i < s.size(); ++i) s.node(static_cast<int>(i)).radius *= 1.1;
  CylinderModel c = t.cylinders;
  for (auto& cy : c.cylinders()) cy.radius *= 1.1;
  for (const Reconstruction& rec : {reconstruction_from_skeleton(s), reconstruction_from_cylinders(c)}) {
    const AccuracyResult r = evaluate(rec, t, fast_options());
    for (const auto& cl : r.radius) {
      if (cl.samples == 0) continue;
      EXPECT_NEAR(cl.mean_rel, 0.1, 1e-9) << cl.r_min;
      EXPECT_NEAR(cl.mean_signed_rel, 0.1, 1e-9);
      EXPECT_NEAR(cl.median_rel, 0.1, 1e-9);
      EXPECT_GT(cl.mean_signed, 0.0);
    }
    EXPECT_NEAR(r.volume_rel_error(), 0.21, 1e-9);  // volume scales with r^2
    for (std::size_t k = 0; k < r.volume_by_order.size(); ++k) {
      EXPECT_NEAR(r.volume_by_order[k], 1.21 * r.truth_volume_by_order[k], 1e-12);
    }
    EXPECT_NEAR(*r.dbh / *r.truth_dbh, 1.1, 1e-9);
    EXPECT_DOUBLE_EQ(*r.precision, 1.0);
    EXPECT_DOUBLE_EQ(*r.recall, 1.0);
  }
  // The tube surface moved out by 10 % of the radius: 5 to 10 mm on the stem.
  const AccuracyResult r = evaluate(reconstruction_from_skeleton(s), t, fast_options());
  EXPECT_GT(r.surface.points_median, 0.002);
  EXPECT_LT(r.surface.points_max, 0.0125);
}

TEST(Accuracy, AShiftedSkeletonIsNotFound) {
  const GroundTruth t = make_truth();
  Skeleton s = t.skeleton;
  for (std::size_t i = 0; i < s.size(); ++i) s.node(static_cast<int>(i)).position.y() += 0.2;
  const AccuracyResult r = evaluate(reconstruction_from_skeleton(s), t, fast_options());
  EXPECT_DOUBLE_EQ(*r.recall, 0.0);
  EXPECT_DOUBLE_EQ(*r.precision, 0.0);
  EXPECT_EQ(r.radius[3].matched, 0u);
  EXPECT_NEAR(r.surface.points_median, 0.2 - 0.1, 0.1);
  // A skeleton with only half the stem: recall about half of the truth length >= 1 cm.
  Skeleton half;
  const int a = half.add_node({0, 0, 0}, 0.1, -1);
  half.add_node({0, 0, 1.5}, 0.085, a);
  const AccuracyResult h = evaluate(reconstruction_from_skeleton(half), t, fast_options());
  const double truth_len = 3.0 + (Eigen::Vector3d(0.5, 0, 0.5).norm() + Eigen::Vector3d(0.5, 0.1, 0.3).norm());
  EXPECT_NEAR(*h.recall, 1.55 / truth_len, 0.05);  // the tolerance reaches 5 cm past the end
  EXPECT_DOUBLE_EQ(*h.precision, 1.0);
}

TEST(Accuracy, MeshVolumeAndSection) {
  QsmCylinder c;
  c.radius = 0.2;
  c.length = 2.0;
  const Mesh m = mesh_cylinders(CylinderModel({c}));
  // A regular 12-gon prism: area 3 r^2 per unit length.
  EXPECT_NEAR(mesh_enclosed_volume({m}), 3 * 0.04 * 2.0, 1e-6);
  const auto d = mesh_section_diameter({m}, {0, 0, 1.3}, Eigen::Vector3d::UnitZ(), 0.5);
  ASSERT_TRUE(d);
  EXPECT_NEAR(*d, 0.4, 0.4 * 0.02);  // the 12-gon's vertices and edge midpoints straddle the circle
  EXPECT_FALSE(mesh_section_diameter({m}, {0, 0, 3.0}, Eigen::Vector3d::UnitZ(), 0.5));
  // Cut across a tilted cylinder: the same circle.
  QsmCylinder t = c;
  t.axis = Eigen::Vector3d(0.5, 0, 1).normalized();
  const Mesh tm = mesh_cylinders(CylinderModel({t}));
  const auto dt = mesh_section_diameter({tm}, t.axis * 1.0, t.axis, 0.5);
  ASSERT_TRUE(dt);
  EXPECT_NEAR(*dt, *d, 0.01 * *d);
}

TEST(Accuracy, BadReconstructionsAreRejected) {
  EXPECT_THROW(reconstruction_from_meshes({}, "x.glb"), InputError);
  EXPECT_THROW(reconstruction_from_skeleton(Skeleton{}, "x.json"), InputError);
  EXPECT_THROW(reconstruction_from_cylinders(CylinderModel{}, "x.csv"), InputError);
}

}  // namespace
}  // namespace treerecon

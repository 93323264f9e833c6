#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "treerecon/cloud/filters.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/cloud/registration.h"
#include "treerecon/cloud/synthetic.h"

namespace treerecon {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// Front (y > -0.3) and back (y < 0.3) of one tree, sampled independently, with leaves.
struct Halves {
  PointCloud front, back;
};
Halves halves(std::size_t points) {
  SyntheticTreeOptions o;
  o.points = points;
  o.noise = 0.0005;
  o.leaf_fraction = 0.1;
  o.sample_seed = 11;
  PointCloud a = synthetic_tree(o);
  o.sample_seed = 12;
  PointCloud b = synthetic_tree(o);
  Halves h;
  for (const auto& p : a.positions()) {
    if (p.y() > -0.3f) h.front.positions().push_back(p);
  }
  for (const auto& p : b.positions()) {
    if (p.y() < 0.3f) h.back.positions().push_back(p);
  }
  return h;
}

Eigen::Isometry3d known_motion() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(5 * kDeg, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(1 * kDeg, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.10, -0.04, 0.02);
  return T;
}

double spacing_of(const PointCloud& c) {
  KdTree t(c.positions());
  return estimate_spacing(t);
}

TEST(Registration, RecoversKnownRigidMotion) {
  Halves h = halves(20000);
  const Eigen::Isometry3d motion = known_motion();
  for (auto& p : h.back.positions()) p = (motion * p.cast<double>()).cast<float>();
  IcpOptions o;
  o.spacing = spacing_of(h.front);
  const IcpResult r = register_icp(h.front, h.back, o);
  EXPECT_TRUE(r.converged);
  EXPECT_GT(r.overlap, 0.2);
  EXPECT_LT(r.rms, 0.002);
  // transform * motion should be the identity: within 1 mm and 0.1 degrees.
  const Eigen::Isometry3d err = r.transform * motion;
  EXPECT_LT(err.translation().norm(), 0.001) << err.translation().transpose();
  EXPECT_LT(Eigen::AngleAxisd(err.linear()).angle(), 0.1 * kDeg);
}

TEST(Registration, CoarseSearchFindsLargeYaw) {
  Halves h = halves(20000);
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
  motion.linear() = Eigen::AngleAxisd(100 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  motion.translation() = Eigen::Vector3d(1.5, 2.0, 0.0);
  for (auto& p : h.back.positions()) p = (motion * p.cast<double>()).cast<float>();
  IcpOptions o;
  o.spacing = spacing_of(h.front);
  const IcpResult r = register_icp(h.front, h.back, o);
  EXPECT_TRUE(r.converged);
  const Eigen::Isometry3d err = r.transform * motion;
  EXPECT_LT(err.translation().norm(), 0.002) << err.translation().transpose();
  EXPECT_LT(Eigen::AngleAxisd(err.linear()).angle(), 0.1 * kDeg);
}

TEST(Registration, DisjointScansHaveNoOverlap) {
  Halves h = halves(8000);
  // A different object: a flat sheet 30 m away.
  PointCloud sheet;
  for (int i = 0; i < 40; ++i) {
    for (int j = 0; j < 40; ++j) sheet.positions().emplace_back(30.0f + 0.04f * i, 0.04f * j, 0.0f);
  }
  IcpOptions o;
  o.spacing = spacing_of(h.front);
  o.max_iterations = 20;
  const IcpResult r = register_icp(h.front, sheet, o);
  EXPECT_LT(r.overlap, 0.10);
}

TEST(Registration, TransformIntoKeepsWorldCoordinates) {
  PointCloud a, b;
  a.set_origin(Eigen::Vector3d(500000, 5000000, 100));
  b.set_origin(Eigen::Vector3d(500010, 5000000, 100));
  b.positions().emplace_back(1.0f, 2.0f, 3.0f);
  const PointCloud moved = transform_into(b, a, Eigen::Isometry3d::Identity());
  EXPECT_EQ(moved.origin(), a.origin());
  EXPECT_NEAR((moved.world(0) - Eigen::Vector3d(500011, 5000002, 103)).norm(), 0.0, 1e-4);
}

}  // namespace
}  // namespace treerecon

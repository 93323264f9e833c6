// The Embree ray caster and the simulated scanners: known hits, noise spreads, determinism.
#include <gtest/gtest.h>

#include <tbb/global_control.h>

#include <cmath>

#include "treerecon/core/error.h"
#include "treerecon/eval/accuracy.h"
#include "treerecon/synth/ray_caster.h"
#include "treerecon/synth/scanner.h"

namespace treerecon {
namespace {

using synth::CastRay;
using synth::RayCaster;

Mesh cylinder_mesh(double radius, double length) {
  QsmCylinder c;
  c.radius = radius;
  c.length = length;
  c.start = Eigen::Vector3d::Zero();
  c.axis = Eigen::Vector3d::UnitZ();
  return mesh_cylinders(CylinderModel({c}));
}

// A square wall facing -Y at y = distance, 20 m wide.
Mesh wall(double distance) {
  Mesh m;
  m.positions = {{-10, static_cast<float>(distance), -10}, {10, static_cast<float>(distance), -10},
                 {10, static_cast<float>(distance), 10}, {-10, static_cast<float>(distance), 10}};
  m.indices = {0, 1, 2, 0, 2, 3};
  return m;
}

TEST(RayCaster, HitsAKnownCylinderWhereItShould) {
  RayCaster rc;
  rc.add_meshes({cylinder_mesh(0.1, 1.0)});
  rc.commit();
  EXPECT_EQ(rc.triangle_count(), 12u * 4u);
  // Aimed at the centre of the 12-gon's face between 0 and 30 degrees: the face is at the
  // apothem r cos(15 deg) from the axis, its normal points along 15 degrees.
  const double a = 15.0 * M_PI / 180.0;
  CastRay ray;
  ray.origin = Eigen::Vector3d(2 * std::cos(a), 2 * std::sin(a), 0.5);
  ray.direction = -Eigen::Vector3d(std::cos(a), std::sin(a), 0);
  const auto h = rc.intersect(ray);
  ASSERT_TRUE(h.hit());
  EXPECT_EQ(h.surface, synth::Surface::Bark);
  EXPECT_NEAR(h.t, 2.0 - 0.1 * std::cos(a), 1e-5);
  EXPECT_NEAR(h.normal.dot(Eigen::Vector3d(std::cos(a), std::sin(a), 0)), 1.0, 1e-5);
  // Above the top cap: a miss; straight down onto the cap: a hit at z = 1.
  ray.origin.z() = 1.5;
  EXPECT_FALSE(rc.intersect(ray).hit());
  CastRay down;
  down.origin = Eigen::Vector3d(0.02, 0.01, 3.0);
  down.direction = -Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(rc.intersect(down).t, 2.0, 1e-5);
  // t_max shorter than the distance: no hit; occlusion agrees.
  down.t_max = 1.5;
  EXPECT_FALSE(rc.intersect(down).hit());
  EXPECT_FALSE(rc.occluded(down));
  down.t_max = 2.5;
  EXPECT_TRUE(rc.occluded(down));
}

TEST(RayCaster, NearerSurfacesOccludeAndLeavesCanBeLeftOut) {
  Mesh front = cylinder_mesh(0.1, 1.0);
  Mesh behind = cylinder_mesh(0.1, 1.0);
  for (auto& p : behind.positions) p.y() += 1.0f;
  behind.materials[0].name = "leaves";
  CastRay ray;
  ray.origin = Eigen::Vector3d(0, -3, 0.5);
  ray.direction = Eigen::Vector3d::UnitY();
  {
    RayCaster rc;
    rc.add_meshes({front, behind});
    rc.commit();
    const auto h = rc.intersect(ray);
    EXPECT_EQ(h.surface, synth::Surface::Bark);
    EXPECT_NEAR(h.t, 2.9, 1e-5);  // the 12-gon has a vertex at -90 degrees
  }
  {
    RayCaster rc;
    rc.add_meshes({behind}, true);
    rc.add_ground(0.0, 5.0);
    rc.commit();
    EXPECT_EQ(rc.intersect(ray).surface, synth::Surface::Leaves);
    CastRay down;
    down.origin = Eigen::Vector3d(3, 3, 2);
    down.direction = -Eigen::Vector3d::UnitZ();
    const auto g = rc.intersect(down);
    EXPECT_EQ(g.surface, synth::Surface::Ground);
    EXPECT_NEAR(g.t, 2.0, 1e-6);
  }
  {
    RayCaster rc;
    rc.add_meshes({behind}, false);
    rc.commit();
    EXPECT_EQ(rc.triangle_count(), 0u);
    EXPECT_FALSE(rc.intersect(ray).hit());
  }
}

TEST(RayCaster, BatchAgreesWithSingleRays) {
  RayCaster rc;
  rc.add_meshes({cylinder_mesh(0.2, 2.0)});
  rc.commit();
  std::vector<CastRay> rays;
  for (int i = 0; i < 500; ++i) {
    CastRay r;
    r.origin = Eigen::Vector3d(-3, -0.3 + 0.6 * i / 500.0, 0.002 * i);
    r.direction = Eigen::Vector3d::UnitX();
    rays.push_back(r);
  }
  std::vector<synth::CastHit> hits;
  rc.intersect(rays, hits);
  ASSERT_EQ(hits.size(), rays.size());
  int n = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const auto h = rc.intersect(rays[i]);
    EXPECT_EQ(h.hit(), hits[i].hit());
    if (h.hit()) {
      EXPECT_EQ(h.t, hits[i].t);
      ++n;
    }
  }
  EXPECT_GT(n, 300);
}

TEST(RayCaster, CastingBeforeCommitIsAnInternalError) {
  RayCaster rc;
  rc.add_meshes({cylinder_mesh(0.1, 1.0)});
  EXPECT_THROW(rc.intersect(CastRay{}), InternalError);
}

// Depth residuals of a scan of a wall straight ahead at `distance`.
struct Spread {
  double mean = 0, sd = 0;
  std::size_t n = 0;
};

Spread scan_wall_spread(const synth::NoiseModel& noise, double distance, bool along_depth) {
  RayCaster rc;
  rc.add_meshes({wall(distance)});
  rc.commit();
  synth::ScanView v;
  v.position = Eigen::Vector3d::Zero();
  v.target = Eigen::Vector3d(0, distance, 0);
  // A narrow window (about +-3 degrees) so range and depth nearly agree.
  Aabb3d box(Eigen::Vector3d(-0.05 * distance, distance, -0.05 * distance), Eigen::Vector3d(0.05 * distance, distance, 0.05 * distance));
  const auto s = synth::simulate_scan(rc, v, box, noise, 200, 200, 7);
  Spread out;
  out.n = s.cloud.size();
  double sum = 0, sum2 = 0;
  for (std::size_t i = 0; i < s.cloud.size(); ++i) {
    const Eigen::Vector3d p = s.cloud.world(i);
    double r;
    if (along_depth) {
      r = p.y() - distance;
    } else {
      const Eigen::Vector3d d = p.normalized();
      r = p.norm() - distance / d.y();  // measured range minus the true range along the ray
    }
    sum += r;
    sum2 += r * r;
  }
  out.mean = sum / static_cast<double>(out.n);
  out.sd = std::sqrt(sum2 / static_cast<double>(out.n) - out.mean * out.mean);
  return out;
}

TEST(Scanner, NoiseHasTheStatedSpread) {
  synth::NoiseModel fixed = synth::fixed_noise(0.01);
  fixed.dropout = 0;
  const Spread f = scan_wall_spread(fixed, 5.0, false);
  EXPECT_EQ(f.n, 40000u);
  EXPECT_NEAR(f.sd, 0.01, 0.01 * 0.03);  // 40 000 draws: the sd's own error is ~0.35 %
  EXPECT_NEAR(f.mean, 0.0, 3e-4);

  synth::NoiseModel kinect = synth::kinect_noise();
  kinect.dropout = 0;
  const double expect = 0.0012 + 0.0019 * (2.0 - 0.4) * (2.0 - 0.4);  // Nguyen et al. 2012 at z = 2 m
  const Spread k = scan_wall_spread(kinect, 2.0, true);
  EXPECT_EQ(k.n, 40000u);
  EXPECT_NEAR(k.sd, expect, expect * 0.03);
  EXPECT_NEAR(kinect.sigma(0.4), 0.0012, 1e-12);

  synth::NoiseModel tls = synth::tls_noise();
  tls.dropout = 0;
  EXPECT_NEAR(scan_wall_spread(tls, 10.0, false).sd, 0.002, 0.002 * 0.03);
}

TEST(Scanner, DropoutsAndRangeLimits) {
  synth::NoiseModel n = synth::fixed_noise(0.0);
  n.dropout = 0.25;
  RayCaster rc;
  rc.add_meshes({wall(5.0)});
  rc.commit();
  synth::ScanView v;
  v.target = Eigen::Vector3d(0, 5, 0);
  Aabb3d box(Eigen::Vector3d(-0.2, 5, -0.2), Eigen::Vector3d(0.2, 5, 0.2));
  const auto s = synth::simulate_scan(rc, v, box, n, 100, 100, 3);
  EXPECT_NEAR(static_cast<double>(s.dropped) / 10000.0, 0.25, 0.02);
  EXPECT_EQ(s.cloud.size() + s.dropped, 10000u);
  // Noise-free returns lie on the wall.
  for (std::size_t i = 0; i < s.cloud.size(); ++i) EXPECT_NEAR(s.cloud.world(i).y(), 5.0, 1e-5);
  synth::NoiseModel k = synth::kinect_noise();  // 8 m at most
  RayCaster far;
  far.add_meshes({wall(9.0)});
  far.commit();
  v.target = Eigen::Vector3d(0, 9, 0);
  const auto sf = synth::simulate_scan(far, v, Aabb3d(Eigen::Vector3d(-0.2, 9, -0.2), Eigen::Vector3d(0.2, 9, 0.2)), k, 10, 10, 3);
  EXPECT_EQ(sf.cloud.size(), 0u);
  EXPECT_EQ(sf.out_of_range, 100u);
}

TEST(Scanner, SameSeedSameScanForAnyThreadCount) {
  RayCaster rc;
  rc.add_meshes({cylinder_mesh(0.3, 2.0)});
  rc.add_ground(0, 4);
  rc.commit();
  const Aabb3d box(Eigen::Vector3d(-0.3, -0.3, 0), Eigen::Vector3d(0.3, 0.3, 2));
  const auto views = synth::ring_views(box, 2, synth::kinect_noise());
  ASSERT_EQ(views.size(), 2u);
  EXPECT_NEAR(views[0].position.x(), 0.0, 1e-9);
  EXPECT_LT(views[0].position.y(), -1.0);  // view 0 in front, at -Y
  synth::SimulatedScan one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = synth::simulate_scan(rc, views[1], box, synth::kinect_noise(), 150, 150, 42, 1);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 4);
    two = synth::simulate_scan(rc, views[1], box, synth::kinect_noise(), 150, 150, 42, 1);
  }
  ASSERT_GT(one.cloud.size(), 1000u);
  ASSERT_EQ(one.cloud.size(), two.cloud.size());
  EXPECT_TRUE(one.cloud.positions() == two.cloud.positions());
  const auto other = synth::simulate_scan(rc, views[1], box, synth::kinect_noise(), 150, 150, 43, 1);
  EXPECT_FALSE(other.cloud.positions() == one.cloud.positions());
}

TEST(Scanner, ParsesNoiseNames) {
  EXPECT_EQ(synth::parse_noise("kinect").kind, synth::NoiseKind::Kinect);
  EXPECT_EQ(synth::parse_noise("tls").kind, synth::NoiseKind::Tls);
  EXPECT_DOUBLE_EQ(synth::parse_noise("0.005").sigma_m, 0.005);
  EXPECT_EQ(synth::parse_noise("0.005").name(), "0.005");
  try {
    synth::parse_noise("loud");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "--noise: 'loud' is not kinect, tls or a sigma in metres (0..1)");
  }
  EXPECT_THROW(synth::parse_noise("-1"), InputError);
  EXPECT_THROW(synth::parse_noise("nan"), InputError);
}

}  // namespace
}  // namespace treerecon

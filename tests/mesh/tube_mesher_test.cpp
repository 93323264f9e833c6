#include "treerecon/mesh/tube_mesher.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <thread>

#include "treerecon/core/error.h"
#include "treerecon/core/png.h"
#include "treerecon/core/random.h"

namespace treerecon {
namespace {

constexpr double kPi = 3.14159265358979323846;

double angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// A straight vertical tube: n nodes from z = 0 to z = length.
Skeleton straight(double length, double radius, int n) {
  Skeleton s;
  int parent = -1;
  for (int i = 0; i < n; ++i) parent = s.add_node({0, 0, length * i / (n - 1)}, radius, parent);
  return s;
}

// A trunk along z (radius 0.2 at the base tapering to 0.1) with `children` children at the node
// at z = 1: the trunk continuation and children - 1 laterals of radius lateral_r.
Skeleton junction(int children, double lateral_r, double lateral_len = 1.0) {
  Skeleton s;
  int p = -1;
  int j = -1;
  for (int i = 0; i <= 8; ++i) {
    const double z = 0.25 * i;
    p = s.add_node({0, 0, z}, 0.2 - 0.05 * z, p);
    if (i == 4) j = p;
  }
  for (int c = 1; c < children; ++c) {
    const double az = 2 * kPi * c / (children - 1) + 0.3;
    const double tilt = (35.0 + 15.0 * c) * kPi / 180.0;  // 50, 65, 80 degrees from the trunk
    const Eigen::Vector3d dir(std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az), std::cos(tilt));
    int q = j;
    for (int k = 1; k <= 4; ++k) {
      q = s.add_node(s.node(j).position + dir * (lateral_len * k / 4), lateral_r * (1.0 - 0.15 * k), q);
    }
  }
  return s;
}

// A believable branching tree, deterministic: trunk plus recursive laterals, pipe-model radii.
void grow(Skeleton& s, Rng& rng, int from, Eigen::Vector3d dir, double length, double radius, int depth) {
  const int n = std::max(3, static_cast<int>(length / 0.25));
  int p = from;
  Eigen::Vector3d pos = s.node(from).position;
  for (int i = 1; i <= n; ++i) {
    dir = (dir + Eigen::Vector3d(rng.normal(0, 0.08), rng.normal(0, 0.08), 0.03)).normalized();
    pos += dir * (length / n);
    const double r = radius * (1.0 - 0.7 * i / n);
    p = s.add_node(pos, r, p);
    if (depth > 0 && i < n && i % 2 == 0) {
      const Eigen::Vector3d side =
          dir.cross(Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal())).normalized();
      const Eigen::Vector3d child = (0.6 * dir + 0.8 * side).normalized();
      grow(s, rng, p, child, length * 0.45, r * 0.6, depth - 1);
    }
  }
}

Skeleton tree(std::uint64_t seed = 7) {
  Skeleton s;
  Rng rng(seed);
  const int root = s.add_node({0, 0, 0}, 0.25, -1);
  grow(s, rng, root, {0, 0, 1}, 6.0, 0.25, 3);
  return s;
}

using Key = std::array<float, 3>;
Key key(const Eigen::Vector3f& p) { return {p.x(), p.y(), p.z()}; }

// Welds vertices by exact position and checks every undirected edge has exactly two faces and
// every directed edge exactly one (closed, consistently oriented 2-manifold).
::testing::AssertionResult closed_manifold(const Mesh& m) {
  std::map<Key, int> ids;
  std::vector<int> weld(m.vertex_count());
  for (std::size_t i = 0; i < m.vertex_count(); ++i) {
    weld[i] = ids.emplace(key(m.positions[i]), static_cast<int>(ids.size())).first->second;
  }
  std::map<std::pair<int, int>, int> directed;
  for (std::size_t t = 0; t < m.indices.size(); t += 3) {
    for (int e = 0; e < 3; ++e) {
      const int a = weld[m.indices[t + e]], b = weld[m.indices[t + (e + 1) % 3]];
      if (a == b) return ::testing::AssertionFailure() << "degenerate triangle " << t / 3;
      ++directed[{a, b}];
    }
  }
  for (const auto& [e, n] : directed) {
    if (n != 1) return ::testing::AssertionFailure() << "directed edge used " << n << " times";
    const auto it = directed.find({e.second, e.first});
    if (it == directed.end()) return ::testing::AssertionFailure() << "boundary edge " << e.first << "-" << e.second;
  }
  return ::testing::AssertionSuccess();
}

// Divergence theorem: V = sum over triangles of a . (b x c) / 6.
double volume(const Mesh& m) {
  double v = 0;
  for (std::size_t t = 0; t < m.indices.size(); t += 3) {
    const Eigen::Vector3d a = m.positions[m.indices[t]].cast<double>();
    const Eigen::Vector3d b = m.positions[m.indices[t + 1]].cast<double>();
    const Eigen::Vector3d c = m.positions[m.indices[t + 2]].cast<double>();
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

void expect_finite_unit_normals(const Mesh& m) {
  ASSERT_EQ(m.normals.size(), m.vertex_count());
  for (std::size_t i = 0; i < m.vertex_count(); ++i) {
    ASSERT_TRUE(m.positions[i].allFinite()) << i;
    ASSERT_TRUE(m.normals[i].allFinite()) << i;
    ASSERT_NEAR(m.normals[i].norm(), 1.0, 1e-5) << i;
    ASSERT_TRUE(m.uvs[i].allFinite()) << i;
  }
}

// Distance from p to the z axis (the trunk of the junction fixtures).
double off_axis(const Eigen::Vector3f& p) { return std::hypot(p.x(), p.y()); }

TEST(TubeFrames, HelixNormalTurnsNoMoreThanTangent) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 200; ++i) {
    const double a = 0.1 * i;
    pts.emplace_back(std::cos(a), std::sin(a), 0.3 * a);
  }
  const auto f = parallel_transport_frames(pts, {0, 0, 1});
  ASSERT_EQ(f.size(), pts.size());
  double total = 0;
  for (std::size_t i = 0; i + 1 < f.size(); ++i) {
    EXPECT_NEAR(f[i].normal.norm(), 1.0, 1e-12);
    EXPECT_NEAR(f[i].normal.dot(f[i].tangent), 0.0, 1e-12);
    EXPECT_LE(angle(f[i].normal, f[i + 1].normal), angle(f[i].tangent, f[i + 1].tangent) + 1e-6) << i;
    total += angle(f[i].normal, f[i + 1].normal);
  }
  EXPECT_GT(total, 0.5);  // the normal does follow the helix
}

TEST(TubeFrames, PlanarCurveKeepsPlaneNormalAndDoesNotTwistWhenStraight) {
  // An S curve in the xy plane (inflection at the origin) followed by a straight part.
  std::vector<Eigen::Vector3d> pts;
  for (int i = -50; i <= 50; ++i) {
    const double x = 0.05 * i;
    pts.emplace_back(x, x * x * x, 0);
  }
  for (int i = 1; i <= 20; ++i) pts.emplace_back(2.5 + 0.1 * i, 15.625 + 0.3 * i, 0);
  const auto f = parallel_transport_frames(pts, {0, 0, 1});
  for (std::size_t i = 0; i + 1 < f.size(); ++i) {
    EXPECT_LE(angle(f[i].normal, f[i + 1].normal), angle(f[i].tangent, f[i + 1].tangent) + 1e-6) << i;
    // Transport keeps the plane's normal: the known rotation-minimizing frame of a planar curve.
    EXPECT_NEAR((f[i].normal - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-9) << i;
  }
  // Initial normal in the plane: it rotates with the tangent exactly, never more.
  const auto g = parallel_transport_frames(pts, {-1, 0, 0});
  for (std::size_t i = 0; i + 1 < g.size(); ++i) {
    EXPECT_NEAR(angle(g[i].normal, g[i + 1].normal), angle(g[i].tangent, g[i + 1].tangent), 1e-6) << i;
  }
}

TEST(TubeFrames, StraightLineHasZeroTwistAndCoincidentPointsStayFinite) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 30; ++i) pts.emplace_back(0.1 * i, 0.2 * i, -0.05 * i);
  pts.insert(pts.begin() + 10, pts[10]);  // a repeated point
  const auto f = parallel_transport_frames(pts, {0, 0, 1});
  for (const auto& fr : f) {
    ASSERT_TRUE(fr.normal.allFinite());
    EXPECT_LT((fr.normal - f[0].normal).norm(), 1e-12);
  }
}

TEST(TubeMesher, StraightTubeRingsDoNotTwist) {
  TubeOptions o;
  o.bark_texture = false;
  const Mesh m = mesh_skeleton(straight(3.0, 0.1, 7), o);
  // The u = 0 vertex of every ring points the same way.
  Eigen::Vector2f first(0, 0);
  int rings = 0;
  for (std::size_t i = 0; i < m.vertex_count(); ++i) {
    if (m.uvs[i].x() == 0.0f && std::abs(m.normals[i].z()) < 1e-6f) {
      const Eigen::Vector2f d = m.positions[i].head<2>().normalized();
      if (rings++ == 0) first = d;
      EXPECT_LT((d - first).norm(), 1e-6f);
    }
  }
  EXPECT_EQ(rings, 7);  // the dome rings at the tip tilt upwards
}

TEST(TubeMesher, UvsRunAroundAndAlongContinuously) {
  TubeOptions o;
  o.bark_texture = false;
  o.caps = false;
  const double r = 0.1, len = 2.0;
  const Mesh m = mesh_skeleton(straight(len, r, 9), o);
  const int s = radial_segments(r, o);
  ASSERT_EQ(s, 16);
  ASSERT_EQ(m.vertex_count(), 9u * 17u);
  for (int ring = 0; ring < 9; ++ring) {
    for (int j = 0; j <= s; ++j) {
      const Eigen::Vector2f uv = m.uvs[static_cast<std::size_t>(ring * 17 + j)];
      EXPECT_FLOAT_EQ(uv.x(), static_cast<float>(j) / s);
      // v by arc length over the circumference: once per 2 pi r.
      EXPECT_NEAR(uv.y(), len * ring / 8 / (2 * kPi * r), 1e-5);
    }
  }
  // The seam vertex (u = 1) sits exactly on the u = 0 vertex.
  EXPECT_EQ(m.positions[0], m.positions[16]);
}

TEST(TubeMesher, LateralVRunsByArcLengthFromItsJunction) {
  TubeOptions o;
  o.bark_texture = false;
  o.caps = false;
  const double lr = 0.05;
  const Skeleton s = junction(2, lr);  // one straight lateral of length 1 from (0, 0, 1)
  const Mesh m = mesh_skeleton(s, o);
  const Eigen::Vector3d dir = (s.node(9 + 3).position - s.node(4).position).normalized();
  const double r_ref = lr * 0.85;  // the lateral's thickest own node
  int checked = 0;
  for (std::size_t i = 0; i < m.vertex_count(); ++i) {
    const Eigen::Vector3d p = m.positions[i].cast<double>() - s.node(4).position;
    if (off_axis(m.positions[i]) < 0.25) continue;  // trunk and the lateral's base
    // Rings are perpendicular to the straight lateral: v = distance along it / (2 pi r_ref).
    EXPECT_NEAR(m.uvs[i].y(), p.dot(dir) / (2 * kPi * r_ref), 1e-4) << i;
    ++checked;
  }
  EXPECT_GE(checked, 3 * 8);  // three rings of 7 segments + seam
  // Normals follow the lateral's own taper (dr/ds = -0.03) on every ring, the hidden base ring
  // included: n . dir = 0.03 / sqrt(1 + 0.03^2).
  int base = 0;
  for (std::size_t i = 0; i < m.vertex_count(); ++i) {
    const bool is_base = m.uvs[i].y() == 0.0f && m.positions[i].z() > 0.5f;
    if (!is_base && off_axis(m.positions[i]) < 0.25) continue;
    base += is_base ? 1 : 0;
    EXPECT_NEAR(m.normals[i].cast<double>().dot(dir), 0.03 / std::sqrt(1 + 0.0009), 1e-5) << i;
  }
  EXPECT_EQ(base, 8);
}

TEST(TubeMesher, RadialSegmentsAdaptToRadius) {
  TubeOptions o;  // 4..16, reference 0.1
  EXPECT_EQ(radial_segments(0.2, o), 16);
  EXPECT_EQ(radial_segments(0.1, o), 16);
  EXPECT_EQ(radial_segments(0.05, o), 8);
  EXPECT_EQ(radial_segments(0.03, o), 5);
  EXPECT_EQ(radial_segments(0.001, o), 4);
  o.min_radial_segments = o.max_radial_segments = 7;
  EXPECT_EQ(radial_segments(0.5, o), 7);
  EXPECT_EQ(radial_segments(0.001, o), 7);
  // In a mesh: no caps, R rings of S + 1 vertices and 2 S (R - 1) triangles.
  TubeOptions m;
  m.caps = false;
  m.bark_texture = false;
  const Mesh a = mesh_skeleton(straight(1, 0.05, 5), m);
  EXPECT_EQ(a.vertex_count(), 5u * 9u);
  EXPECT_EQ(a.triangle_count(), 2u * 8u * 4u);
}

TEST(TubeMesher, SingleTubeIsClosedManifold) {
  for (auto cap : {TubeOptions::TipCap::Flat, TubeOptions::TipCap::Round}) {
    TubeOptions o;
    o.tip_cap = cap;
    o.bark_texture = false;
    const Mesh m = mesh_skeleton(straight(2.0, 0.08, 6), o);
    m.validate("tube");
    EXPECT_TRUE(closed_manifold(m));
    // A thin tip gets a cone point instead of dome rings; still closed.
    Skeleton thin;
    int p = thin.add_node({0, 0, 0}, 0.02, -1);
    p = thin.add_node({0.1, 0, 0.5}, 0.015, p);
    thin.add_node({0.3, 0.1, 1.0}, 0.0, p);
    EXPECT_TRUE(closed_manifold(mesh_skeleton(thin, o)));
  }
}

TEST(TubeMesher, ClosedTubeVolumeMatchesCylinder) {
  TubeOptions o;
  o.min_radial_segments = o.max_radial_segments = 32;
  o.tip_cap = TubeOptions::TipCap::Flat;
  o.bark_texture = false;
  const double r = 0.15, len = 2.0;
  const Mesh m = mesh_skeleton(straight(len, r, 5), o);
  const double v = volume(m);
  EXPECT_NEAR(v, kPi * r * r * len, 0.01 * kPi * r * r * len);
  // Exactly the inscribed 32-gon prism: (N / 2) r^2 sin(2 pi / N) L.
  EXPECT_NEAR(v, 16 * r * r * std::sin(2 * kPi / 32) * len, 1e-5);
  // Round tip: plus a half spheroid of height 0.5 r, (2/3) pi r^2 h.
  o.tip_cap = TubeOptions::TipCap::Round;
  o.tip_dome_rings = 8;
  const double vr = volume(mesh_skeleton(straight(len, r, 5), o));
  const double want = kPi * r * r * len + 2.0 / 3.0 * kPi * r * r * (0.5 * r);
  EXPECT_NEAR(vr, want, 0.015 * want);
}

TEST(TubeMesher, NormalsPointOutwardAndAgreeWithWinding) {
  TubeOptions o;
  o.bark_texture = false;
  // Tapering, curved tube: normals tilt up where the radius shrinks.
  Skeleton s;
  int p = -1;
  for (int i = 0; i < 10; ++i) p = s.add_node({0.3 * std::sin(0.3 * i), 0, 0.3 * i}, 0.2 - 0.015 * i, p);
  const Mesh m = mesh_skeleton(s, o);
  expect_finite_unit_normals(m);
  int checked = 0;
  for (std::size_t t = 0; t < m.indices.size(); t += 3) {
    const Eigen::Vector3f a = m.positions[m.indices[t]], b = m.positions[m.indices[t + 1]], c = m.positions[m.indices[t + 2]];
    const Eigen::Vector3f fn = (b - a).cross(c - a);
    if (fn.norm() < 1e-12f) continue;
    for (int k = 0; k < 3; ++k) {
      EXPECT_GT(m.normals[m.indices[t + k]].dot(fn.normalized()), 0.0f) << "triangle " << t / 3;
      ++checked;
    }
  }
  EXPECT_GT(checked, 300);
  EXPECT_GT(volume(m), 0.0);
  // On a straight cone the smooth normal is radial - (dr/ds) t, normalised.
  const Mesh cone = mesh_skeleton(
      Skeleton::from_parents({{0, 0, 0}, {0, 0, 1}, {0, 0, 2}}, {0.3, 0.2, 0.1}, {-1, 0, 1}, "cone"), o);
  const Eigen::Vector3f want = Eigen::Vector3f(1, 0, 0.1f).normalized();
  EXPECT_NEAR(cone.normals[17 + 0].dot(want), 1.0f, 1e-5f);  // middle ring, u = 0 (along +x)
  EXPECT_NEAR(cone.positions[17 + 0].x(), 0.2f, 1e-6f);
}

class JunctionTest : public ::testing::TestWithParam<int> {};

TEST_P(JunctionTest, LateralBasesLieInsideTheParentSurface) {
  const int children = GetParam();
  for (int segs : {4, 16}) {
    TubeOptions o;
    o.bark_texture = false;
    o.min_radial_segments = o.max_radial_segments = segs;
    // Laterals nearly as thick as the trunk: the hard case for gaps.
    const Skeleton s = junction(children, 0.19);
    const Mesh m = mesh_skeleton(s, o);
    m.validate("junction");
    expect_finite_unit_normals(m);
    const double r_parent = s.node(4).radius;  // 0.15 at z = 1
    const double inscribed_neighbours = (0.2 - 0.05 * 1.25) * std::cos(kPi / segs);
    int base_vertices = 0;
    for (std::size_t i = 0; i < m.vertex_count(); ++i) {
      // A lateral's base ring is its v = 0 ring; the root's is at z = 0.
      if (m.uvs[i].y() != 0.0f || m.positions[i].z() < 0.5f) continue;
      ++base_vertices;
      EXPECT_LT(off_axis(m.positions[i]), r_parent);
      // Inside the faceted trunk too (its flat faces are nearer the axis than its vertices).
      EXPECT_LT(off_axis(m.positions[i]), inscribed_neighbours);
      EXPECT_NEAR(m.positions[i].z(), 1.0f, r_parent);
    }
    EXPECT_EQ(base_vertices, (children - 1) * (segs + 1));
    // Every lateral emerges: its tip lies far outside the trunk.
    int outside = 0;
    for (const auto& p : m.positions) outside += off_axis(p) > 0.5 ? 1 : 0;
    EXPECT_GE(outside, (children - 1) * segs);
  }
}

INSTANTIATE_TEST_SUITE_P(Children, JunctionTest, ::testing::Values(2, 3, 4, 6));

TEST(TubeMesher, LateralSeamFollowsTheParentFrame) {
  // The lateral's u = 0 direction is the trunk's carried over by the minimal rotation, so it
  // turns from the trunk's by no more than the branching angle, whatever the azimuth.
  TubeOptions o;
  o.bark_texture = false;
  for (double tilt_deg : {20.0, 60.0, 85.0}) {
    for (double az : {0.0, 1.0, 2.5, 4.0}) {
      const double tilt = tilt_deg * kPi / 180;
      Skeleton s;
      int p = -1;
      for (int i = 0; i <= 4; ++i) p = s.add_node({0, 0, 0.5 * i}, 0.2, p);
      const Eigen::Vector3d dir(std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az), std::cos(tilt));
      int q = 2;  // junction at z = 1
      for (int k = 1; k <= 3; ++k) q = s.add_node(Eigen::Vector3d(0, 0, 1) + dir * 0.2 * k, 0.05, q);
      const Mesh m = mesh_skeleton(s, o);
      const Eigen::Vector3d trunk_seam = m.positions[0].cast<double>().normalized();  // ring 0, u = 0
      int found = 0;
      for (std::size_t i = 0; i < m.vertex_count(); ++i) {
        if (m.uvs[i] != Eigen::Vector2f(0, 0) || m.positions[i].z() < 0.5f) continue;
        const Eigen::Vector3d seam = (m.positions[i].cast<double>() - Eigen::Vector3d(0, 0, 1)).normalized();
        EXPECT_LE(angle(seam, trunk_seam), tilt + 1e-5) << tilt_deg << " " << az;
        EXPECT_NEAR(seam.dot(dir), 0.0, 1e-5);  // in the lateral's ring plane
        ++found;
      }
      EXPECT_EQ(found, 1);
    }
  }
}

TEST(TubeMesher, ShortLateralStillShows) {
  TubeOptions o;
  o.bark_texture = false;
  const Skeleton s = junction(2, 0.04, 0.5 * 0.15);  // lateral half as long as the trunk radius
  const Mesh m = mesh_skeleton(s, o);
  double farthest = 0;
  for (const auto& p : m.positions) {
    if (p.z() > 0.5f && p.z() < 1.5f) farthest = std::max(farthest, off_axis(p));
  }
  EXPECT_GT(farthest, 0.15 + 0.02);  // sticks out of the trunk surface (radius 0.15)
}

TEST(TubeMesher, MinRadiusSkipsThinTwigs) {
  TubeOptions o;
  o.bark_texture = false;
  const Skeleton s = junction(3, 0.03);
  const Mesh all = mesh_skeleton(s, o);
  o.min_radius = 0.05;
  const Mesh trunk = mesh_skeleton(s, o);
  EXPECT_LT(trunk.triangle_count(), all.triangle_count());
  for (const auto& p : trunk.positions) EXPECT_LE(off_axis(p), 0.2f + 1e-5f);
  o.min_radius = 1.0;  // thicker than the trunk: nothing left
  EXPECT_EQ(mesh_skeleton(s, o).triangle_count(), 0u);
}

TEST(TubeMesher, LodsHitTriangleRatiosAndKeepTheTrunk) {
  TubeOptions o;
  o.bark_texture = false;
  const Skeleton s = tree();
  ASSERT_GT(s.size(), 300u);
  const LodResult lods = mesh_skeleton_lods(s, o, "oak");
  ASSERT_EQ(lods.meshes.size(), 3u);
  const Mesh full = mesh_skeleton(s, o);
  EXPECT_EQ(lods.meshes[0].triangle_count(), full.triangle_count());
  EXPECT_EQ(lods.meshes[0].name, "oak_LOD0");
  EXPECT_EQ(lods.meshes[2].name, "oak_LOD2");
  EXPECT_NEAR(lods.ratios[1], 0.40, 0.05);
  EXPECT_NEAR(lods.ratios[2], 0.15, 0.05);
  EXPECT_EQ(lods.triangles[1], lods.meshes[1].triangle_count());
  // The trunk (first 6 m along z, radius 0.25 -> 0.075) is still there at every level.
  const Eigen::Vector3d top = s.node(static_cast<int>(s.axes()[0].nodes.back())).position;
  for (const Mesh& m : lods.meshes) {
    m.validate(m.name);
    expect_finite_unit_normals(m);
    const Aabb3f box = m.bounds();
    EXPECT_LE(box.min().z(), 0.0f);
    EXPECT_GE(box.max().z(), static_cast<float>(top.z()));
    // Near the base the surface still sits at the trunk radius.
    int near_base = 0;
    for (const auto& p : m.positions) {
      if (p.z() > 0.001f && p.z() < 0.3f && std::abs(off_axis(p) - 0.25f) < 0.03f) ++near_base;
    }
    EXPECT_GE(near_base, 3) << m.name;
  }
}

TEST(TubeMesher, DeterministicAcrossRunsAndThreads) {
  const Skeleton s = tree(11);
  TubeOptions o;
  const Mesh a = mesh_skeleton(s, o);
  const Mesh b = mesh_skeleton(s, o);
  o.parallel = false;
  const Mesh c = mesh_skeleton(s, o);
  for (const Mesh* m : {&b, &c}) {
    ASSERT_EQ(a.positions.size(), m->positions.size());
    ASSERT_EQ(a.indices, m->indices);
    EXPECT_EQ(0, std::memcmp(a.positions.data(), m->positions.data(), a.positions.size() * sizeof(Eigen::Vector3f)));
    EXPECT_EQ(0, std::memcmp(a.normals.data(), m->normals.data(), a.normals.size() * sizeof(Eigen::Vector3f)));
    EXPECT_EQ(0, std::memcmp(a.uvs.data(), m->uvs.data(), a.uvs.size() * sizeof(Eigen::Vector2f)));
  }
  EXPECT_EQ(a.materials.at(0).base_color_png, c.materials.at(0).base_color_png);
}

TEST(TubeMesher, DegenerateInputStaysFinite) {
  TubeOptions o;
  o.bark_texture = false;
  // Coincident consecutive nodes, a zero radius in the middle and at the tip, a fork whose
  // lateral starts on a duplicated node.
  Skeleton s;
  int p = s.add_node({0, 0, 0}, 0.1, -1);
  p = s.add_node({0, 0, 0}, 0.1, p);
  p = s.add_node({0, 0, 1}, 0.0, p);
  const int j = s.add_node({0, 0, 1}, 0.08, p);
  p = s.add_node({0, 0, 2}, 0.05, j);
  s.add_node({0, 0, 3}, 0.0, p);
  int q = s.add_node({0, 0, 1}, 0.03, j);  // lateral starting on its junction point
  s.add_node({0.5, 0, 1.5}, 0.0, q);
  const Mesh m = mesh_skeleton(s, o);
  m.validate("degenerate");
  expect_finite_unit_normals(m);
  EXPECT_GT(m.triangle_count(), 0u);
  const LodResult l = mesh_skeleton_lods(s, o);
  for (const auto& lm : l.meshes) expect_finite_unit_normals(lm);
}

TEST(TubeMesher, RandomMessySkeletonsNeverGiveNaN) {
  // Hairpins, repeated points, zero and huge radii, forks at the root and on repeated nodes.
  TubeOptions o;
  o.bark_texture = false;
  std::size_t total = 0;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    Rng rng(seed);
    Skeleton s;
    s.add_node({0, 0, 0}, rng.uniform(0, 0.3), -1);
    const int n = 2 + static_cast<int>(rng.below(40));
    for (int i = 1; i < n; ++i) {
      const int parent = static_cast<int>(rng.below(static_cast<std::uint64_t>(i)));
      Eigen::Vector3d pos = s.node(parent).position;
      const double kind = rng.uniform();
      if (kind > 0.2) pos += Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()) * (kind > 0.9 ? 1e-8 : 0.3);
      const double r = rng.uniform() < 0.2 ? 0.0 : rng.uniform(0, kind > 0.95 ? 2.0 : 0.1);
      s.add_node(pos, r, parent);
    }
    const Mesh m = mesh_skeleton(s, o);
    total += m.triangle_count();
    m.validate("random");
    expect_finite_unit_normals(m);
    const LodResult l = mesh_skeleton_lods(s, o);
    for (const auto& lm : l.meshes) {
      lm.validate("random lod");
      expect_finite_unit_normals(lm);
      EXPECT_LE(lm.triangle_count(), m.triangle_count());
    }
  }
  EXPECT_GT(total, 5000u);
}

TEST(TubeMesher, SingleNodeAndEmptySkeletonGiveEmptyMesh) {
  Skeleton one;
  one.add_node({1, 2, 3}, 0.5, -1);
  const Mesh m = mesh_skeleton(one);
  EXPECT_EQ(m.vertex_count(), 0u);
  EXPECT_EQ(m.triangle_count(), 0u);
  EXPECT_EQ(mesh_skeleton(Skeleton{}).triangle_count(), 0u);
  // All nodes at one point: no direction to mesh along.
  const Skeleton dot = Skeleton::from_parents({{1, 1, 1}, {1, 1, 1}}, {0.1, 0.1}, {-1, 0}, "dot");
  EXPECT_EQ(mesh_skeleton(dot).triangle_count(), 0u);
  const LodResult l = mesh_skeleton_lods(one);
  ASSERT_EQ(l.meshes.size(), 3u);
  EXPECT_EQ(l.triangles[2], 0u);
}

TEST(TubeMesher, RejectsBadOptionsAndSkeletons) {
  TubeOptions o;
  o.min_radial_segments = 2;
  try {
    mesh_skeleton(straight(1, 0.1, 2), o);
    FAIL() << "no throw";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "tube options: min_radial_segments must be at least 3, got 2");
  }
  Skeleton bad;
  bad.add_node({0, 0, std::nan("")}, 0.1, -1);
  EXPECT_THROW(mesh_skeleton(bad), InputError);
}

TEST(TubeMesher, BarkMaterialAndTexture) {
  const Mesh m = mesh_skeleton(straight(1, 0.1, 2));
  ASSERT_EQ(m.materials.size(), 1u);
  EXPECT_EQ(m.materials[0].name, "bark");
  EXPECT_NEAR(m.materials[0].roughness, 0.9f, 1e-6f);
  EXPECT_GT(m.materials[0].base_color[0], m.materials[0].base_color[2]);  // brown: more red than blue
  const auto& png = m.materials[0].base_color_png;
  ASSERT_GT(png.size(), 1000u);
  const std::uint8_t sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  EXPECT_EQ(0, std::memcmp(png.data(), sig, 8));
  // IHDR: 256 x 512.
  EXPECT_EQ(png[16 + 2], 1);  // width 0x00000100
  EXPECT_EQ(png[20 + 2], 2);  // height 0x00000200
  ASSERT_EQ(m.submeshes.size(), 1u);
  EXPECT_EQ(m.submeshes[0].index_count, m.indices.size());
}

TEST(TubeMesher, BarkTextureMadeOnceWhetherPrefetchedOrNot) {
  // Callers on several threads, before or after prefetch_bark_texture(), get the one texture
  // of the process (the same bytes every time).
  prefetch_bark_texture();
  std::array<const std::vector<std::uint8_t>*, 4> seen{};
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < seen.size(); ++i) threads.emplace_back([&seen, i] { seen[i] = &bark_texture_png(); });
  for (std::thread& t : threads) t.join();
  prefetch_bark_texture();  // a second call does nothing
  for (const auto* p : seen) EXPECT_EQ(p, &bark_texture_png());
  const std::uint8_t sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  ASSERT_GT(bark_texture_png().size(), 1000u);
  EXPECT_EQ(0, std::memcmp(bark_texture_png().data(), sig, 8));
  EXPECT_EQ(mesh_skeleton(straight(1, 0.1, 2)).materials.at(0).base_color_png, bark_texture_png());
}

TEST(TubeMesher, EmbeddedBarkTextureIsTheGeneratedOne) {
  // data/textures/bark.png (embedded at build time) must be what the generator makes: the same
  // pixels (the bytes too, with this build's encoder). Regenerate the file when this fails
  // after a change to the noise.
  const std::vector<std::uint8_t> made = make_bark_texture_png();
  const png::Rgba a = png::decode_rgba(made), b = png::decode_rgba(bark_texture_png());
  ASSERT_EQ(a.width, 256);
  ASSERT_EQ(a.height, 512);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_TRUE(a.pixels == b.pixels);
  EXPECT_TRUE(made == bark_texture_png());
}

}  // namespace
}  // namespace treerecon

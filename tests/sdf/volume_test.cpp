// The volume's SDF: sign, distance bound, smoothness, acceleration, file round trip, tracer,
// shader and mesh.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>

#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/core/random.h"
#include "treerecon/sdf/glsl.h"
#include "treerecon/sdf/meshing.h"
#include "treerecon/sdf/render.h"
#include "treerecon/sdf/volume.h"

namespace treerecon {
namespace {

// A tree-like stack: a trunk, then a crown whose left and right radii differ.
std::vector<VolumePrimitive> stack(int n) {
  std::vector<VolumePrimitive> p;
  double y = 0;
  Rng rng(7);
  for (int i = 0; i < n; ++i) {
    const double h = 0.1;
    const double u = static_cast<double>(i) / n;
    const double crown = u < 0.3 ? 0.0 : std::sin(M_PI * (u - 0.3) / 0.7);
    p.push_back({y, y + h, 0.2 + 3.0 * crown * rng.uniform(0.8, 1.2), 0.2 + 2.0 * crown * rng.uniform(0.8, 1.2)});
    y += h;
  }
  return p;
}

Eigen::Vector3d random_point(Rng& rng, const Aabb3d& b, double margin) {
  const Eigen::Vector3d lo = b.min() - Eigen::Vector3d::Constant(margin), hi = b.max() + Eigen::Vector3d::Constant(margin);
  return Eigen::Vector3d(rng.uniform(lo.x(), hi.x()), rng.uniform(lo.y(), hi.y()), rng.uniform(lo.z(), hi.z()));
}

TEST(Volume, SingleCylinderIsExact) {
  const Volume v({{0, 2, 1, 1}}, PrimitiveKind::Cylinder, 0.0, {1, 0.0});
  EXPECT_NEAR(v.distance({0, 1, 0}), -1.0, 1e-12);
  EXPECT_NEAR(v.distance({3, 1, 0}), 2.0, 1e-12);
  EXPECT_NEAR(v.distance({0, 5, 0}), 3.0, 1e-12);
  EXPECT_NEAR(v.distance({0, 1, -4}), 3.0, 1e-12);
  // Eccentric: left 1, right 3 -> circle centred at x = 1 with radius 2.
  const Volume e({{0, 2, 1, 3}}, PrimitiveKind::Cylinder, 0.0, {1, 0.0});
  EXPECT_NEAR(e.distance({3, 1, 0}), 0.0, 1e-12);
  EXPECT_NEAR(e.distance({-1, 1, 0}), 0.0, 1e-12);
  EXPECT_NEAR(e.distance({1, 1, 2}), 0.0, 1e-12);
}

TEST(Volume, DefaultConstructedIsEmptyNotUndefined) {
  const Volume v;
  EXPECT_TRUE(std::isinf(v.distance({0, 0, 0})));
  EXPECT_GT(v.distance({0, 0, 0}), 0);
}

TEST(Volume, SignInsideAndOutside) {
  for (auto kind : {PrimitiveKind::Cylinder, PrimitiveKind::Sphere, PrimitiveKind::Box, PrimitiveKind::Loft}) {
    const Volume v(stack(100), kind, 0.05, {3, 0.15});
    EXPECT_LT(v.distance({0, 0.05, 0}), 0) << to_string(kind);
    EXPECT_LT(v.distance({0, 6.0, 0}), 0) << to_string(kind);
    EXPECT_GT(v.distance({0, 30, 0}), 0);
    EXPECT_GT(v.distance({20, 5, 0}), 0);
    EXPECT_GT(v.distance({0, 5, 20}), 0);
  }
}

TEST(Volume, LipschitzBoundAndSmoothnessBySampling) {
  for (auto kind : {PrimitiveKind::Cylinder, PrimitiveKind::Sphere, PrimitiveKind::Box, PrimitiveKind::Loft}) {
    for (double amp : {0.0, 0.3}) {
      const Volume v(stack(100), kind, 0.08, {11, amp});
      Rng rng(5);
      const Aabb3d b = v.bounds();
      for (int i = 0; i < 6000; ++i) {
        const Eigen::Vector3d a = random_point(rng, b, 1.0);
        // Near pairs probe the gradient, far pairs the global bound.
        const double scale = i % 2 ? 1e-3 : 2.0;
        const Eigen::Vector3d c = a + scale * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
        const double fa = v.distance(a), fc = v.distance(c);
        ASSERT_TRUE(std::isfinite(fa));
        ASSERT_LE(std::abs(fa - fc), (a - c).norm() * (1 + 1e-4) + 1e-12) << to_string(kind) << " amp " << amp;
      }
      for (int i = 0; i < 600; ++i) {
        const Eigen::Vector3d p = random_point(rng, b, 0.5);
        const Eigen::Vector3d g = v.gradient(p, 1e-5);
        ASSERT_TRUE(g.allFinite());
        ASSERT_LE(g.norm(), 1.0 + 1e-3);
      }
    }
  }
}

TEST(Volume, AcceleratedSearchEqualsBruteForce) {
  const auto prims = stack(150);
  const double k = 0.07;
  const Volume v(prims, PrimitiveKind::Cylinder, k, {1, 0.0});
  Rng rng(9);
  for (int i = 0; i < 5000; ++i) {
    const Eigen::Vector3d p = random_point(rng, v.bounds(), 3.0);
    std::vector<double> d;
    for (const auto& q : prims) {
      const double c = 0.5 * (q.right - q.left), a = 0.5 * (q.right + q.left);
      const double qx = std::hypot(p.x() - c, p.z()) - a, qy = std::abs(p.y() - 0.5 * (q.y0 + q.y1)) - 0.5 * (q.y1 - q.y0);
      d.push_back(std::min(std::max(qx, qy), 0.0) + std::hypot(std::max(qx, 0.0), std::max(qy, 0.0)));
    }
    std::sort(d.begin(), d.end());
    const double h = std::max(k - std::abs(d[0] - d[1]), 0.0) / k;
    const double expect = d[0] - h * h * k * 0.25;
    ASSERT_NEAR(v.distance(p), expect, 1e-12) << p.transpose();
  }
}

TEST(Volume, BatchEqualsSingle) {
  const Volume v(stack(100), PrimitiveKind::Cylinder, 0.05, {2, 0.1});
  Rng rng(4);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 10000; ++i) pts.push_back(random_point(rng, v.bounds(), 1.0));
  std::vector<double> out;
  v.distance(pts, out);
  for (std::size_t i = 0; i < pts.size(); ++i) ASSERT_EQ(out[i], v.distance(pts[i]));
}

TEST(Volume, JsonRoundTripGivesTheSameSdf) {
  Volume v(stack(100), PrimitiveKind::Cylinder, 0.0612345678901234, {42, 0.2});
  v.marker_height = 3.1;
  v.scale_m_per_px = 0.0123456789;
  v.source.width = 320;
  v.source.height = 300;
  v.source.axis_px = 160.25;
  const auto dir = test::temp_dir();
  const std::string path = (dir / "v.json").string();
  save_volume(path, v);
  const Volume w = load_volume(path);
  EXPECT_EQ(w.primitives().size(), v.primitives().size());
  EXPECT_EQ(w.marker_height, 3.1);
  EXPECT_EQ(w.asymmetry().seed, 42u);
  Rng rng(1);
  for (int i = 0; i < 10000; ++i) {
    const Eigen::Vector3d p = random_point(rng, v.bounds(), 1.0);
    ASSERT_NEAR(v.distance(p), w.distance(p), 1e-9);
  }
}

TEST(Volume, BadJsonNamesThePath) {
  const auto dir = test::temp_dir();
  const auto expect = [&](const std::string& text, const std::string& what) {
    const std::string path = (dir / "bad.json").string();
    std::ofstream(path) << text;
    try {
      load_volume(path);
      ADD_FAILURE() << "no error for " << text;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  expect("{\"version\":1,\"blend\":0,\"primitives\":[{\"y0\":0,\"y1\":1,\"left\":1,\"right\":\"x\"}]}",
         "/primitives/0/right: not a number");
  expect("{\"version\":1,\"blend\":0,\"primitives\":[{\"y0\":0,\"y1\":1,\"left\":1,\"right\":1},{\"y0\":0.5,\"y1\":2,\"left\":1,\"right\":1}]}",
         "primitives/1: overlaps");
  expect("{\"version\":2}", "/version: must be 1");
  expect("{\"version\":1,\"blend\":-1,\"primitives\":[]}", "blend");
  expect("{\"version\":1,\"blend\":0,\"primitive\":\"cone\",\"primitives\":[]}", "/primitive: must be");
  expect("[1,2", "not valid JSON");
}

TEST(Volume, FrontProjectionIsTheSliceAtZeroDepth) {
  // Built in a 60 x 100 px frame; march rays along z and compare with the z = 0 slice.
  Volume v(stack(60), PrimitiveKind::Cylinder, 0.05, {5, 0.3});
  v.scale_m_per_px = 0.1;
  v.source.width = 80;
  v.source.height = 70;
  v.source.axis_px = 40;
  v.source.root_row_px = 65;
  const Mask m = front_projection(v);
  const Aabb3d b = v.bounds();
  int disagreements = 0, hits = 0;
  for (int y = 0; y < 70; ++y)
    for (int x = 0; x < 80; ++x) {
      const double px = (x + 0.5 - 40) * 0.1, py = (65 - (y + 0.5)) * 0.1;
      bool hit = false;
      // Sphere tracing along z: exact for a distance bound.
      for (double z = b.min().z() - 0.1; z < b.max().z() + 0.1 && !hit;) {
        const double f = v.distance({px, py, z});
        hit = f < 0;
        z += std::max(f, 1e-3);
      }
      hits += hit;
      disagreements += hit != m.at(x, y);
    }
  EXPECT_GT(hits, 500);
  EXPECT_EQ(disagreements, 0);
}

TEST(Volume, RenderHitsTheVolumeAndIsDeterministic) {
  const Volume v(stack(100), PrimitiveKind::Cylinder, 0.05, {1, 0.1});
  RenderOptions ro;
  ro.width = 96;
  ro.height = 80;
  RenderStats st;
  const RgbImage a = render_volume(v, ro, &st);
  const RgbImage b = render_volume(v, ro);
  EXPECT_EQ(a.pixels, b.pixels);
  EXPECT_EQ(st.rays, 96u * 80u);
  EXPECT_GT(st.hits, st.rays / 10);
  EXPECT_LT(st.hits, st.rays);
  // The centre pixel sees the crown (shaded, not the background's blue tint).
  const std::size_t c = (40u * 96u + 48u) * 3u;
  EXPECT_GT(static_cast<int>(a.pixels[c + 1]), static_cast<int>(a.pixels[c + 2]));
  ro.azimuth_deg = 90;
  ro.elevation_deg = 60;
  RenderStats st2;
  render_volume(v, ro, &st2);
  EXPECT_GT(st2.hits, st2.rays / 10);
}

TEST(Volume, GlslHasTheShadertoyEntryAndAllPrimitives) {
  const Volume v(stack(37), PrimitiveKind::Box, 0.05, {1, 0.1});
  const std::string code = volume_to_glsl(v);
  EXPECT_NE(code.find("void mainImage(out vec4 fragColor, in vec2 fragCoord)"), std::string::npos);
  EXPECT_NE(code.find("#define N 37"), std::string::npos);
  EXPECT_NE(code.find("#define KIND 2"), std::string::npos);
  std::size_t count = 0;
  for (std::size_t pos = code.find("  vec4("); pos != std::string::npos; pos = code.find("  vec4(", pos + 1)) ++count;
  EXPECT_EQ(count, 37u);
}

TEST(Volume, GlslCompilesAsShadertoyWouldWrapIt) {
  if (std::system("command -v glslangValidator >/dev/null 2>&1") != 0) GTEST_SKIP() << "glslangValidator absent";
  for (auto kind : {PrimitiveKind::Cylinder, PrimitiveKind::Loft}) {
    const Volume v(stack(50), kind, 0.05, {1, 0.2});
    const auto dir = test::temp_dir();
    const auto path = dir / "volume.frag";
    std::ofstream(path) << "#version 300 es\nprecision highp float;\nuniform vec3 iResolution;\nuniform float iTime;\n"
                           "uniform vec4 iMouse;\nout vec4 outColor;\n"
                        << volume_to_glsl(v) << "\nvoid main() { mainImage(outColor, gl_FragCoord.xy); }\n";
    const std::string cmd = "glslangValidator " + path.string() + " > " + (dir / "log.txt").string() + " 2>&1";
    EXPECT_EQ(std::system(cmd.c_str()), 0) << to_string(kind) << ": see " << (dir / "log.txt").string();
  }
}

TEST(Volume, MeshIsClosedAndHasTheRightVolume) {
  const Volume v({{0, 2, 1, 1}}, PrimitiveKind::Cylinder, 0.0, {1, 0.0});
  const Mesh m = mesh_volume(v, 48);
  ASSERT_GT(m.triangle_count(), 100u);
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> edges;
  double vol = 0;
  for (std::size_t t = 0; t < m.indices.size(); t += 3) {
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = m.indices[t + static_cast<std::size_t>(k)], b = m.indices[t + static_cast<std::size_t>((k + 1) % 3)];
      edges[{std::min(a, b), std::max(a, b)}]++;
    }
    const Eigen::Vector3d p0 = m.positions[m.indices[t]].cast<double>(), p1 = m.positions[m.indices[t + 1]].cast<double>(),
                          p2 = m.positions[m.indices[t + 2]].cast<double>();
    vol += p0.dot(p1.cross(p2)) / 6.0;
  }
  for (const auto& [e, n] : edges) ASSERT_EQ(n, 2) << "edge " << e.first << "-" << e.second;
  EXPECT_NEAR(vol, M_PI * 1.0 * 2.0, 0.03 * M_PI * 2.0);  // positive: wound outward
  for (const auto& p : m.positions) EXPECT_LT(std::abs(v.distance(p.cast<double>())), 0.02);
}

}  // namespace
}  // namespace treerecon

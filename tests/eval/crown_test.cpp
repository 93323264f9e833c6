// Crown figures (eval/crown.h): known answers on synthetic trees, and the shared oak against
// its tree-database record (pytreedb, Weiser et al. 2022).
#include "treerecon/eval/crown.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>

#include "test_util.h"
#include "treerecon/cloud/clean.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = std::numbers::pi;

// A stem of radius `r` from 0 to `top` (surface points), vertical at (x0, y0).
void add_stem(PointCloud& c, std::mt19937& rng, double r, double top, Eigen::Vector2d at = {0, 0}) {
  std::uniform_real_distribution<double> u(0, 1);
  const int n = static_cast<int>(4000 * top);
  for (int i = 0; i < n; ++i) {
    const double a = 2 * kPi * u(rng);
    c.add_world({at.x() + r * std::cos(a), at.y() + r * std::sin(a), top * u(rng)});
  }
}

// Points filling an ellipsoid (semi-axes ax, by, cz) centred at `c`.
void add_ellipsoid(PointCloud& cloud, std::mt19937& rng, Eigen::Vector3d c, double ax, double by,
                   double cz, int n) {
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < n;) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    if (p.squaredNorm() > 1) continue;
    cloud.add_world(c + Eigen::Vector3d(ax * p.x(), by * p.y(), cz * p.z()));
    ++k;
  }
}

// Points filling a vertical cylinder of radius r from z0 to z1 (a flat-bottomed crown).
void add_drum(PointCloud& cloud, std::mt19937& rng, double r, double z0, double z1, int n) {
  std::uniform_real_distribution<double> u(0, 1);
  for (int k = 0; k < n; ++k) {
    const double a = 2 * kPi * u(rng), s = r * std::sqrt(u(rng));
    cloud.add_world({s * std::cos(a), s * std::sin(a), z0 + (z1 - z0) * u(rng)});
  }
}

StemAxis vertical_stem(double r, double top) { return StemAxis{{{0, 0, 0}, {0, 0, top}}, r}; }

TEST(CrownHulls, SquareAndCube) {
  const Spread s = convex_spread({{0, 0}, {2, 0}, {2, 2}, {0, 2}, {1, 1}, {0.5, 1.5}});
  EXPECT_NEAR(s.area, 4.0, 1e-6);
  EXPECT_NEAR(s.longest, std::sqrt(8.0), 1e-6);
  EXPECT_NEAR(s.perpendicular, std::sqrt(8.0), 1e-6);
  std::vector<Eigen::Vector3d> cube;
  for (int i = 0; i < 8; ++i) cube.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  cube.emplace_back(0.5, 0.5, 0.5);
  EXPECT_NEAR(convex_hull_volume(cube), 1.0, 1e-9);
  // Flat and too small sets have no volume (and Qhull's complaint stays off the terminal).
  EXPECT_EQ(convex_hull_volume({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {2, 3, 0}}), 0.0);
  EXPECT_EQ(convex_hull_volume({{0, 0, 0}, {1, 0, 0}}), 0.0);
}

// Stem 0-4 m (r 0.2 m) through a drum crown of radius 3 m from 4 to 8 m: base height 4 m,
// projection pi 3^2, diameter 6 m, volume pi 3^2 4.
TEST(CrownMetrics, DrumCrownKnownAnswers) {
  std::mt19937 rng(3);
  PointCloud c;
  add_stem(c, rng, 0.2, 8.0);
  add_drum(c, rng, 3.0, 4.0, 8.0, 40000);
  const auto m = crown_metrics(c, vertical_stem(0.2, 8.0));
  ASSERT_TRUE(m);
  EXPECT_NEAR(m->base, 0.0, 0.01);
  EXPECT_NEAR(m->base_height, 4.0, 0.05);
  EXPECT_NEAR(m->projection_area_convex, kPi * 9, kPi * 9 * 0.02);
  EXPECT_NEAR(m->projection_area_concave, kPi * 9, kPi * 9 * 0.05);
  EXPECT_LE(m->projection_area_concave, m->projection_area_convex);
  EXPECT_NEAR(m->diameter_mean, 6.0, 0.1);
  EXPECT_NEAR(m->volume, kPi * 9 * 4, kPi * 9 * 4 * 0.03);
}

// Ellipsoid crown 8 x 4 m wide (semi-axes 4, 2, 3) centred 7 m up on a 0.25 m stem, lying at
// 30 degrees to x and the whole tree shifted to georeferenced coordinates: longest spread 8,
// perpendicular 4, mean 6; area pi 4 2; volume 4/3 pi 4 2 3. The crown's lowest point is at
// 4 m, but near its bottom pole it is still within the stem's reach: the base is found where
// it has spread 1 m from the axis, a little above 4 m.
TEST(CrownMetrics, EllipsoidCrownGeoreferenced) {
  std::mt19937 rng(5);
  PointCloud local;
  add_stem(local, rng, 0.25, 7.0);
  add_ellipsoid(local, rng, {0, 0, 7}, 4, 2, 3, 60000);
  const Eigen::Vector3d offset(478181.3, 5428834.2, 256.2);
  const double a = kPi / 6;
  PointCloud c;
  c.set_origin(offset);
  for (const auto& p : local.positions()) {
    const Eigen::Vector3d q = p.cast<double>();
    c.add_world(offset + Eigen::Vector3d(std::cos(a) * q.x() - std::sin(a) * q.y(),
                                         std::sin(a) * q.x() + std::cos(a) * q.y(), q.z()));
  }
  StemAxis stem{{offset, offset + Eigen::Vector3d(0, 0, 7)}, 0.25};
  const auto m = crown_metrics(c, stem);
  ASSERT_TRUE(m);
  EXPECT_NEAR(m->base_height, 4.0, 0.3);
  EXPECT_GT(m->base_height, 4.0);
  EXPECT_NEAR(m->diameter_max, 8.0, 0.1);
  EXPECT_NEAR(m->diameter_perpendicular, 4.0, 0.1);
  EXPECT_NEAR(m->diameter_mean, 6.0, 0.1);
  EXPECT_NEAR(m->projection_area_convex, kPi * 8, kPi * 8 * 0.03);
  EXPECT_NEAR(m->volume, 4.0 / 3.0 * kPi * 24, 4.0 / 3.0 * kPi * 24 * 0.05);
  // Without the stem from a model: the axis through the lowest metre's points gives the same.
  const auto free = crown_metrics(c, StemAxis{});
  ASSERT_TRUE(free);
  EXPECT_NEAR(free->base_height, m->base_height, 0.1);
  EXPECT_NEAR(free->projection_area_convex, m->projection_area_convex, 0.5);
}

// A C-shaped crown (a drum with a 90-degree wedge cut out): the concave hull follows the notch,
// the convex one spans it.
TEST(CrownMetrics, ConcaveHullFollowsANotch) {
  std::mt19937 rng(7);
  PointCloud c;
  add_stem(c, rng, 0.2, 8.0);
  PointCloud drum;
  add_drum(drum, rng, 4.0, 4.0, 8.0, 40000);
  for (const auto& p : drum.positions()) {
    if (!(p.x() > 0.5 && p.y() > 0.5)) c.add_world(p.cast<double>());
  }
  const auto m = crown_metrics(c, vertical_stem(0.2, 8.0));
  ASSERT_TRUE(m);
  // Notch quadrant (x, y > 0.5) removed: ~ 16 pi * 3/4 plus the two 0.5 m strips.
  const double truth = 16 * kPi * 0.75 + 2 * 0.5 * 3.5 + 0.25;
  EXPECT_NEAR(m->projection_area_concave, truth, truth * 0.06);
  EXPECT_GT(m->projection_area_convex, m->projection_area_concave * 1.1);
}

// A low side twig (a few points at 1.5 m) does not make a crown base; the crown at 5 m does.
TEST(CrownMetrics, LowTwigIsNotTheCrownBase) {
  std::mt19937 rng(9);
  PointCloud c;
  add_stem(c, rng, 0.2, 9.0);
  for (int i = 0; i < 30; ++i) c.add_world({0.3 + 0.05 * i, 0.0, 1.5 + 0.01 * i});
  add_drum(c, rng, 2.5, 5.0, 9.0, 30000);
  const auto m = crown_metrics(c, vertical_stem(0.2, 9.0));
  ASSERT_TRUE(m);
  EXPECT_NEAR(m->base_height, 5.0, 0.05);
}

// A bare pole (or a cloud clipped around the stem) has no crown.
TEST(CrownMetrics, PoleHasNoCrown) {
  std::mt19937 rng(11);
  PointCloud c;
  add_stem(c, rng, 0.2, 10.0);
  EXPECT_FALSE(crown_metrics(c, vertical_stem(0.2, 10.0)));
  EXPECT_FALSE(crown_metrics(PointCloud{}, StemAxis{}));
  TreeSummary s;
  set_crown(s, std::nullopt);
  EXPECT_TRUE(std::isnan(s.crown_base_height));
}

// Y-up clouds: heights along y, the ground plane x-z.
TEST(CrownMetrics, YUpCloud) {
  std::mt19937 rng(13);
  PointCloud z;
  add_stem(z, rng, 0.2, 8.0);
  add_drum(z, rng, 3.0, 4.0, 8.0, 30000);
  PointCloud y;
  for (const auto& p : z.positions()) y.add_world({p.x(), p.z(), -p.y()});
  y.set_up(UpAxis::Y);
  const auto m = crown_metrics(y, StemAxis{{{0, 0, 0}, {0, 8, 0}}, 0.2});
  ASSERT_TRUE(m);
  EXPECT_NEAR(m->base_height, 4.0, 0.05);
  EXPECT_NEAR(m->diameter_mean, 6.0, 0.1);
}

// The shared oak (pytreedb QuePet_BR02_02), drone laser leaf-off, against its record:
// crown base within 1 m, mean crown diameter within 10 %, convex projection within 15 %.
// From the cleaned points alone (no stem model), as the crown figures must not need the fit.
TEST(CrownShared, OakLeafOffAgainstTreeDatabase) {
  const std::string path = test::shared_data("clouds/pytreedb_oak_uls_leafoff.las");
  TREERECON_REQUIRE_SHARED(path);
  Progress progress(true);
  Report report;
  PointCloud cloud = clean_point_cloud(CleanInput{read_point_cloud(path), path, 0}, std::nullopt,
                                       CleanOptions{}, progress, report);
  const auto m = crown_metrics(cloud, StemAxis{});
  ASSERT_TRUE(m);
  EXPECT_NEAR(m->base_height, 4.85, 1.0);
  EXPECT_NEAR(m->diameter_mean, 9.635, 0.9635);
  EXPECT_NEAR(m->projection_area_convex, 63.314, 63.314 * 0.15);
}

// The whole `treerecon cloud` run on the leaf-off oak: the tree summary's rows and the report's
// keys, and the targets: height within 2 %, DBH within 10 % (both from the cylinder
// model), crown base within 1 m, mean crown diameter within 10 %, convex projection within 15 %.
TEST(CrownShared, OakLeafOffCloudCliTargets) {
  const std::string path = test::shared_data("clouds/pytreedb_oak_uls_leafoff.las");
  TREERECON_REQUIRE_SHARED(path);
  const fs::path d = test::temp_dir();
  const auto r = test::run_cli("cloud " + path + " -o " + (d / "t.obj").string() + " --qsm " +
                               (d / "q.csv").string() + " --report " + (d / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(d / "r.json");
  const auto q = nlohmann::json::parse(in)["metrics"]["qsm"];
  EXPECT_NEAR(q["height_m"].get<double>(), 30.641, 30.641 * 0.02);
  EXPECT_NEAR(q["dbh_m"].get<double>(), 0.42, 0.042);
  EXPECT_NEAR(q["crown_base_height_m"].get<double>(), 4.85, 1.0);
  EXPECT_NEAR(q["crown_diameter_mean_m"].get<double>(), 9.635, 0.9635);
  EXPECT_NEAR(q["crown_projection_area_convex_m2"].get<double>(), 63.314, 63.314 * 0.15);
  EXPECT_GT(q["crown_projection_area_concave_m2"].get<double>(), 0.6 * 63.314);
  EXPECT_GT(q["crown_volume_m3"].get<double>(), 100.0);
  // The summary keeps its rows and appends the crown's.
  std::ifstream csv(d / "q_tree.csv");
  std::string text((std::istreambuf_iterator<char>(csv)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.rfind("quantity,value\ntotal_volume_m3,", 0), 0u);
  const auto dbh = text.find("\ndbh_m,"), cbh = text.find("\ncrown_base_height_m,");
  ASSERT_NE(cbh, std::string::npos);
  EXPECT_LT(dbh, cbh);
  for (const char* row : {"crown_projection_area_convex_m2,", "crown_projection_area_concave_m2,",
                          "crown_diameter_mean_m,", "crown_volume_m3,"}) {
    EXPECT_NE(text.find(std::string("\n") + row), std::string::npos) << row;
  }
}

}  // namespace
}  // namespace treerecon

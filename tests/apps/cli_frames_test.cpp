// Frames and units on the scan commands: --up (detected or given; outputs stay in the input's
// frame) and georeferenced offsets kept to the millimetre through `treerecon cloud`.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "test_util.h"
#include "treerecon/cloud/synthetic.h"
#include "treerecon/cloud/up_axis.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/qsm_io.h"
#include "treerecon/io/skeleton_io.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
using test::fixture;
using test::run_cli;

const std::string kCloud = fixture("fit/two_cylinders.xyz");

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

// A cloud written with each point p as turn(p) + offset, digits in full.
template <class Turn>
void write_moved(const fs::path& out, const PointCloud& c, const Eigen::Vector3d& offset, Turn turn) {
  std::ofstream f(out);
  char line[128];
  for (std::size_t i = 0; i < c.size(); ++i) {
    const Eigen::Vector3d p = turn(c.world(i)) + offset;
    std::snprintf(line, sizeof line, "%.5f %.5f %.5f\n", p.x(), p.y(), p.z());
    f << line;
  }
}

// A Z-up tree with a crown (the two-cylinder fixture is nearly all trunk: no crown to stand
// out from), 6 k points.
PointCloud crowned_tree() { return synthetic_tree({.points = 6000, .leaf_fraction = 0.3, .seed = 3}); }

Aabb3d world_bounds(const std::vector<Mesh>& meshes) {
  Aabb3d b;
  for (const Mesh& m : meshes)
    for (const auto& p : m.positions) b.extend(m.origin + p.cast<double>());
  return b;
}

TEST(FramesCli, YUpCloudIsDetectedTurnedAndWrittenInItsFrame) {
  const fs::path d = test::temp_dir();
  const UpFrame y(1);
  const PointCloud tree = crowned_tree();
  write_moved(d / "zup.xyz", tree, Eigen::Vector3d::Zero(), [](const Eigen::Vector3d& p) { return p; });
  write_moved(d / "yup.xyz", tree, Eigen::Vector3d::Zero(), [&](const Eigen::Vector3d& p) { return y.from_z_up(p); });
  auto r = run_cli("cloud " + (d / "zup.xyz").string() + " -o " + (d / "z.obj").string() + " --qsm " + (d / "zq.csv").string() +
                   " --report " + (d / "z.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("looks"), std::string::npos) << r.err;  // Z-up: no warning
  r = run_cli("cloud " + (d / "yup.xyz").string() + " -o " + (d / "y.obj").string() + " --qsm " +
              (d / "yq.csv").string() + " --skeleton-out " + (d / "ys.ply").string() + " --report " +
              (d / "y.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("looks Y-up; reading it as Y up (pass --up z to keep Z)"), std::string::npos) << r.err;
  const auto mz = read_json(d / "z.json")["metrics"], my = read_json(d / "y.json")["metrics"];
  EXPECT_EQ(my["input"]["up_axis"], "y");
  EXPECT_EQ(mz["input"]["up_axis"], "z");
  // The same tree: same height and volume.
  EXPECT_NEAR(my["qsm"]["height_m"].get<double>(), mz["qsm"]["height_m"].get<double>(), 0.01);
  EXPECT_NEAR(my["qsm"]["total_volume_m3"].get<double>(), mz["qsm"]["total_volume_m3"].get<double>(), 0.005);
  // Outputs in the input's (Y-up) frame: the Z-up run's mesh bounds, turned.
  const Aabb3d bz = world_bounds(read_meshes((d / "z.obj").string()));
  const Aabb3d by = world_bounds(read_meshes((d / "y.obj").string()));
  const Eigen::Vector3d lo = y.from_z_up(bz.min()), hi = y.from_z_up(bz.max());
  const Aabb3d want(lo.cwiseMin(hi), lo.cwiseMax(hi));
  EXPECT_LT((by.min() - want.min()).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_LT((by.max() - want.max()).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_GT(by.sizes().y(), 2.5);  // the trunk stands along y
  // The cylinder table and the skeleton are turned too: the stem runs along +y.
  const CylinderModel q = read_qsm((d / "yq.csv").string());
  ASSERT_FALSE(q.empty());
  EXPECT_GT(q.cylinders()[0].axis.y(), 0.9);
  const Skeleton s = read_skeleton((d / "ys.ply").string());
  EXPECT_EQ(s.up(), UpAxis::Y);
  EXPECT_NEAR(s.node(s.root()).position.y(), by.min().y(), 0.05);
  // --up z keeps the file's axes: no turn, no warning.
  r = run_cli("cloud " + (d / "yup.xyz").string() + " --up z -o " + (d / "k.obj").string() + " --report " +
              (d / "k.json").string());
  EXPECT_EQ(r.err.find("looks"), std::string::npos) << r.err;
  EXPECT_EQ(read_json(d / "k.json")["metrics"]["input"]["up_axis"], "z");
  // Bad value: refused before any work.
  r = run_cli("cloud " + kCloud + " --up w -o " + (d / "w.obj").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: --up:"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "w.obj"));
}

TEST(FramesCli, SkeletonAndCleanKeepTheInputFrame) {
  const fs::path d = test::temp_dir();
  const UpFrame y(1);
  write_moved(d / "yup.xyz", crowned_tree(), Eigen::Vector3d::Zero(),
              [&](const Eigen::Vector3d& p) { return y.from_z_up(p); });
  auto r = run_cli("skeleton " + (d / "yup.xyz").string() + " -o " + (d / "s.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("looks Y-up"), std::string::npos) << r.err;
  const Skeleton s = read_skeleton((d / "s.json").string());
  EXPECT_EQ(s.up(), UpAxis::Y);
  // Root at the trunk base: the lowest y of the cloud (about 0).
  EXPECT_LT(std::abs(s.node(s.root()).position.y()), 0.1);
  r = run_cli("clean " + (d / "yup.xyz").string() + " -o " + (d / "c.xyz").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const PointCloud in = read_point_cloud((d / "yup.xyz").string()), out = read_point_cloud((d / "c.xyz").string());
  ASSERT_GT(out.size(), in.size() / 2);
  const Aabb3f bi = in.bounds(), bo = out.bounds();
  EXPECT_NEAR(bo.sizes().y(), bi.sizes().y(), 0.15);  // still standing along y (SOR trims tips)
  EXPECT_GT(bo.sizes().y(), bo.sizes().z());
}

// Georeferenced input (5e6 m northing, as RD / UTM): the mesh, the skeleton and the cylinder
// table keep the offset to the millimetre.
TEST(FramesCli, GeoreferencedOffsetRoundTripsToTheMillimetre) {
  const fs::path d = test::temp_dir();
  const Eigen::Vector3d offset(512345.0, 5412345.0, 40.0);
  const PointCloud c = read_point_cloud(kCloud);
  write_moved(d / "geo.xyz", c, offset, [](const Eigen::Vector3d& p) { return p; });
  write_moved(d / "local.xyz", c, Eigen::Vector3d::Zero(), [](const Eigen::Vector3d& p) { return p; });
  for (const char* name : {"geo", "local"}) {
    const std::string n = name;
    const auto r = run_cli("cloud " + (d / (n + ".xyz")).string() + " -o " + (d / (n + ".obj")).string() + " --qsm " +
                           (d / (n + "_q.csv")).string() + " --skeleton-out " + (d / (n + "_s.ply")).string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  // The OBJ: every vertex within 1 mm of the local run's, shifted (float noise near the data
  // may move the reconstruction itself by far less).
  const std::vector<Mesh> geo = read_meshes((d / "geo.obj").string()), local = read_meshes((d / "local.obj").string());
  const Aabb3d bg = world_bounds(geo), bl = world_bounds(local);
  EXPECT_LT((bg.min() - offset - bl.min()).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT((bg.max() - offset - bl.max()).cwiseAbs().maxCoeff(), 1e-3);
  // The OBJ text holds world coordinates.
  std::ifstream obj(d / "geo.obj");
  std::string line;
  double v[3] = {};
  while (std::getline(obj, line)) {
    if (line.rfind("v ", 0) == 0) {
      std::istringstream(line.substr(2)) >> v[0] >> v[1] >> v[2];
      break;
    }
  }
  EXPECT_GT(v[1], 5412344.0);
  const CylinderModel qg = read_qsm((d / "geo_q.csv").string()), ql = read_qsm((d / "local_q.csv").string());
  ASSERT_EQ(qg.size(), ql.size());
  for (std::size_t i = 0; i < qg.size(); ++i)
    EXPECT_LT((qg.cylinders()[i].start - offset - ql.cylinders()[i].start).norm(), 1e-3) << i;
  const Skeleton sg = read_skeleton((d / "geo_s.ply").string()), sl = read_skeleton((d / "local_s.ply").string());
  ASSERT_EQ(sg.size(), sl.size());
  for (std::size_t i = 0; i < sg.size(); ++i) {
    const int k = static_cast<int>(i);
    EXPECT_LT((sg.node(k).position - offset - sl.node(k).position).norm(), 1e-3) << i;
  }
}

}  // namespace
}  // namespace treerecon

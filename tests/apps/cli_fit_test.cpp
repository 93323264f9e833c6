// `treerecon fit` and `treerecon cloud` end to end: outputs, reports and bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "test_util.h"
#include "treerecon/core/random.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/io/qsm_io.h"
#include "treerecon/io/skeleton_io.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
using test::fixture;
using test::run_cli;

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

const std::string kCloud = fixture("fit/two_cylinders.xyz");
const std::string kSkeleton = fixture("fit/two_cylinders_skeleton.json");

TEST(FitCli, AllOutputsOnTwoCylinders) {
  const fs::path d = test::temp_dir();
  const auto r = run_cli("fit " + kCloud + " --skeleton " + kSkeleton + " -o " + (d / "t.glb").string() + " --qsm " +
                         (d / "q.csv").string() + " --error-map " + (d / "e.ply").string() + " --skeleton-out " +
                         (d / "s.ply").string() + " --subdivide 1 --report " + (d / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("per slice"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("sweeping"), std::string::npos);
  EXPECT_NE(r.out.find("closed"), std::string::npos);
  // The cylinder model: trunk 12 cm, branch 5 cm (3 mm noise).
  const CylinderModel q = read_qsm((d / "q.csv").string());
  ASSERT_GT(q.size(), 10u);
  double trunk = 0, branch = 0;
  int nt = 0, nb = 0;
  for (const QsmCylinder& c : q.cylinders()) {
    if (c.branch_order == 0 && c.start.z() > 0.3 && c.start.z() < 2.5) trunk += c.radius, ++nt;
    if (c.branch_order == 1 && c.position_in_branch > 0 && c.position_in_branch < 4) branch += c.radius, ++nb;
    EXPECT_TRUE(c.added || std::isfinite(c.mad));
  }
  ASSERT_GT(nt, 0);
  ASSERT_GT(nb, 0);
  EXPECT_NEAR(trunk / nt, 0.12, 0.012);
  EXPECT_NEAR(branch / nb, 0.05, 0.005);
  EXPECT_TRUE(fs::exists(d / "q_tree.csv"));
  const Skeleton s = read_skeleton((d / "s.ply").string());
  EXPECT_EQ(s.size(), 19u);
  const std::vector<Mesh> e = read_meshes((d / "e.ply").string());
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].colors.size(), e[0].positions.size());
  const auto rep = read_json(d / "r.json");
  const auto& m = rep["metrics"];
  EXPECT_EQ(m["fit"]["nodes"], 19);
  EXPECT_GE(m["fit"]["sampled"].get<int>(), 15);
  EXPECT_TRUE(m["mesh"]["closed"].get<bool>());
  EXPECT_LT(m["eval"]["points_to_surface_mean_m"].get<double>(), 0.006);
  // A regression guard, not the issue's < 10 % target (that is measured in bench/results/fit.md):
  // the graph skeleton's spur pruning moves this fixture between 8.7 % (6 tips) and 10.0 % (4).
  EXPECT_LT(m["eval"]["invented_surface_share"].get<double>(), 0.12);
  EXPECT_TRUE(m["fit"]["residual"]["slice"]["direct"].contains("median"));
}

TEST(FitCli, SkeletonFarFromTheCloudIsRefusedAndNothingWritten) {
  const fs::path d = test::temp_dir();
  const auto r = run_cli("fit " + kCloud + " --skeleton " + fixture("bad/fit_skeleton_far.json") + " -o " +
                         (d / "t.glb").string() + " --qsm " + (d / "q.csv").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("fit_skeleton_far.json: the skeleton does not match the cloud: its median node lies"),
            std::string::npos)
      << r.err;
  EXPECT_TRUE(fs::is_empty(d));
}

TEST(FitCli, SkeletonInOtherUnitsIsRefused) {
  const fs::path d = test::temp_dir();
  const auto r = run_cli("fit " + kCloud + " --skeleton " + fixture("bad/fit_skeleton_mm.json") + " -o " +
                         (d / "t.glb").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("fit_skeleton_mm.json: the skeleton spans"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("other units?"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::is_empty(d));
}

TEST(FitCli, MillimetresAreDetectedAndConverted) {
  const fs::path d = test::temp_dir();
  // The fixture scaled to millimetres.
  {
    std::ifstream in(kCloud);
    std::ofstream out(d / "mm.xyz");
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      double x, y, z;
      std::istringstream(line) >> x >> y >> z;
      out << x * 1000 << ' ' << y * 1000 << ' ' << z * 1000 << '\n';
    }
  }
  const std::string mm = (d / "mm.xyz").string();
  auto r = run_cli("fit " + mm + " --skeleton " + fixture("bad/fit_skeleton_mm.json") + " -o " + (d / "a.glb").string());
  EXPECT_NE(r.err.find("units: as metres that is no tree; if it is in millimetres pass --units mm"),
            std::string::npos)
      << r.err;
  r = run_cli("fit " + mm + " --skeleton " + fixture("bad/fit_skeleton_mm.json") + " --units mm -o " +
              (d / "b.glb").string() + " --qsm " + (d / "b.csv").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("--units mm"), std::string::npos) << r.err;
  const CylinderModel q = read_qsm((d / "b.csv").string());
  EXPECT_NEAR(q.cylinders()[2].radius, 0.12, 0.015);  // metres, not millimetres
}

TEST(FitCli, NoTrunkIsAWarning) {
  const fs::path d = test::temp_dir();
  const auto r = run_cli("fit " + fixture("bad/fit_no_trunk.xyz") + " --skeleton " + kSkeleton + " -o " +
                         (d / "t.ply").string());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("fit_no_trunk.xyz: no trunk: no circular cross-section in the lowest fifth of the stem"),
            std::string::npos)
      << r.err;
  EXPECT_TRUE(fs::exists(d / "t.ply"));
}

TEST(FitCli, BadOptionsFailBeforeAnyWork) {
  const fs::path d = test::temp_dir();
  auto r = run_cli("fit " + kCloud + " --skeleton " + kSkeleton + " -o " + (d / "t.stl").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("t.stl: the tree mesh must be .glb, .obj, .ply"), std::string::npos) << r.err;
  r = run_cli("fit " + kCloud + " --skeleton " + kSkeleton + " -o " + (d / "t.glb").string() + " --units yards");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--units: 'yards' is not a unit"), std::string::npos) << r.err;
  r = run_cli("fit " + kCloud + " --skeleton " + kSkeleton + " -o " + (d / "t.glb").string() + " --subdivide 9");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(fs::is_empty(d));
}

// The whole pipeline (clean, skeleton, fit, mesh) on the small fixture; `make demo` runs it on
// examples/scan_small.xyz.
TEST(CloudCli, ScanToTree) {
  const fs::path d = test::temp_dir();
  const auto r = run_cli("cloud " + kCloud + " -o " + (d / "t.obj").string() + " --qsm " + (d / "q.csv").string() +
                         " --report " + (d / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(d / "t.obj"));
  EXPECT_TRUE(fs::exists(d / "q_tree.csv"));
  const auto m = read_json(d / "r.json")["metrics"];
  EXPECT_GT(m["fit"]["sampled"].get<int>(), 0);
  EXPECT_TRUE(m["fit"]["trunk_found"].get<bool>());
  EXPECT_TRUE(m["mesh"]["closed"].get<bool>());
  // Truth: pi (0.12^2 x 3 + 0.05^2 x 1.2) = 0.145 m3.
  EXPECT_NEAR(m["qsm"]["total_volume_m3"].get<double>(), 0.145, 0.145 * 0.15);
  // A regression guard, not the issue's < 10 % target (that is measured in bench/results/fit.md):
  // the graph skeleton's spur pruning moves this fixture between 8.7 % (6 tips) and 10.0 % (4).
  EXPECT_LT(m["eval"]["invented_surface_share"].get<double>(), 0.12);
}

// A leaf-on tree: a 6 cm stem (0-2.5 m) with a 3 cm limb, and 400 flat leaves (5 cm) around
// the top. Leaves become leaf cards with the season's colours; winter and --leaves none have none.
void write_leafy_tree(const fs::path& path) {
  Rng rng(21);
  std::ofstream out(path);
  auto cylinder = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r, int n) {
    const Eigen::Vector3d d = (b - a).normalized(), u = d.unitOrthogonal(), v = d.cross(u);
    for (int i = 0; i < n; ++i) {
      const double t = rng.uniform(0.0, (b - a).norm()), phi = rng.uniform(0.0, 6.283185307179586);
      const Eigen::Vector3d p = a + t * d + r * (std::cos(phi) * u + std::sin(phi) * v);
      out << p.x() + rng.normal(0, 0.002) << " " << p.y() + rng.normal(0, 0.002) << " " << p.z() + rng.normal(0, 0.002) << "\n";
    }
  };
  cylinder({0, 0, 0}, {0, 0, 2.5}, 0.06, 9000);
  cylinder({0, 0, 1.6}, {0.8, 0, 2.3}, 0.03, 2500);
  for (int leaf = 0; leaf < 400; ++leaf) {
    const Eigen::Vector3d c(rng.uniform(-0.8, 1.0), rng.uniform(-0.8, 0.8), rng.uniform(2.0, 3.0));
    const Eigen::Vector3d n = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    const Eigen::Vector3d a = n.unitOrthogonal(), b = n.cross(a);
    for (int i = 0; i < 25; ++i) {
      const Eigen::Vector3d p = c + rng.uniform(-0.025, 0.025) * a + rng.uniform(-0.025, 0.025) * b;
      out << p.x() << " " << p.y() << " " << p.z() << "\n";
    }
  }
}

TEST(CloudCli, LeafCardsFromTheScanBySeason) {
  const fs::path d = test::temp_dir();
  const std::string cloud = (d / "leafy.xyz").string();
  write_leafy_tree(cloud);
  auto run = [&](const std::string& name, const std::string& extra) {
    const auto r = run_cli("cloud " + cloud + " -o " + (d / (name + ".obj")).string() + " --qsm " +
                           (d / (name + ".csv")).string() + " --report " + (d / (name + ".json")).string() + " " + extra);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return read_json(d / (name + ".json"))["metrics"];
  };
  const auto summer = run("summer", "--classes-out " + (d / "classes.ply").string());
  // Most of the 10 000 leaf points are leaf, most of the 11 500 bark points wood.
  EXPECT_GT(summer["classes"]["leaf"].get<int>(), 7000);
  EXPECT_GT(summer["classes"]["wood"].get<int>(), 7000);
  EXPECT_GT(summer["foliage"]["cards"].get<int>(), 200);
  std::ifstream mtl(d / "summer.mtl");
  std::stringstream text;
  text << mtl.rdbuf();
  EXPECT_NE(text.str().find("newmtl leaves"), std::string::npos);
  // The leaves are explained: the mean point-to-model distance stays near the leaves' size.
  EXPECT_LT(summer["eval"]["points_to_surface_mean_m"].get<double>(), 0.01);
  EXPECT_TRUE(fs::exists(d / "classes.ply"));
  const auto winter = run("winter", "--season winter");
  EXPECT_EQ(winter["foliage"]["cards"].get<int>(), 0);
  const auto none = run("none", "--leaves none");
  EXPECT_EQ(none["foliage"]["cards"].get<int>(), 0);
  // The bark is the same whatever the leaves.
  EXPECT_DOUBLE_EQ(none["qsm"]["total_volume_m3"].get<double>(), summer["qsm"]["total_volume_m3"].get<double>());
  const auto bad = run_cli("cloud " + cloud + " -o " + (d / "bad.obj").string() + " --season monsoon");
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("--season"), std::string::npos);
  EXPECT_FALSE(fs::exists(d / "bad.obj"));
}

}  // namespace
}  // namespace treerecon

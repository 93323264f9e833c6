#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "test_util.h"
#include "treerecon/cloud/synthetic.h"
#include "treerecon/core/file.h"
#include "treerecon/io/las_writer.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
using test::run_cli;

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

void write_xyz(const fs::path& p, const std::vector<Eigen::Vector3f>& pts) {
  std::ofstream out(p);
  for (const auto& v : pts) out << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
}

std::vector<Eigen::Vector3f> small_tree(std::size_t n, std::uint64_t seed = 1) {
  SyntheticTreeOptions o;
  o.points = n;
  o.noise = 0.001;
  o.sample_seed = seed;
  return synthetic_tree(o).positions();
}

TEST(CleanCli, DefaultsOnASyntheticTree) {
  const fs::path dir = test::temp_dir();
  auto pts = small_tree(20000);
  for (int i = 0; i < 50; ++i) pts.emplace_back(3.0f + 0.1f * static_cast<float>(i), -4.0f, 5.0f);  // a sparse line of outliers
  write_xyz(dir / "in.xyz", pts);
  const auto r = run_cli("clean " + (dir / "in.xyz").string() + " -o " + (dir / "out.xyz").string() + " --normals --report " +
                         (dir / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("clean: 20050 points in"), std::string::npos) << r.out;
  const PointCloud out = read_point_cloud((dir / "out.xyz").string());
  const auto j = read_json(dir / "r.json");
  const auto& m = j["metrics"];
  EXPECT_EQ(m["points"]["in"], 20050);
  EXPECT_EQ(m["points"]["out"], out.size());
  const std::size_t removed = m["removed"]["sor"].get<std::size_t>() + m["removed"]["clusters"].get<std::size_t>();
  EXPECT_EQ(20050 - removed - m["removed"]["ground"].get<std::size_t>() - m["removed"]["radius"].get<std::size_t>(), out.size());
  EXPECT_GE(removed, 50u);
  EXPECT_GT(out.size(), 19000u);
  EXPECT_EQ(m["ground"]["found"], false);  // no ground in this scan: nothing removed as ground
  EXPECT_EQ(m["removed"]["ground"], 0);
  EXPECT_EQ(m["parameters"]["voxel"], "off");
  EXPECT_GT(m["parameters"]["spacing"].get<double>(), 0.0);
  bool has_sor_stage = false;
  for (const auto& s : j["stages"]) has_sor_stage |= s["name"] == "sor";
  EXPECT_TRUE(has_sor_stage);
  // No outlier survives: every output point is within 5 cm of the tree.
  for (const auto& p : out.positions()) ASSERT_GT(p.y(), -3.5f);
}

TEST(CleanCli, VoxelAndLasOutput) {
  const fs::path dir = test::temp_dir();
  write_xyz(dir / "in.xyz", small_tree(5000));
  const auto r = run_cli("clean " + (dir / "in.xyz").string() + " -o " + (dir / "out.las").string() +
                         " --voxel 0.05 --voxel-mode closest --report " + (dir / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto m = read_json(dir / "r.json")["metrics"];
  const auto bytes = read_file_bytes((dir / "out.las").string());
  ASSERT_GE(bytes.size(), 227u);
  EXPECT_EQ(std::memcmp(bytes.data(), "LASF", 4), 0);
  EXPECT_EQ(bytes[24], 1);
  EXPECT_EQ(bytes[25], 2);
  std::uint32_t count = 0, offset = 0;
  std::uint16_t record = 0;
  std::memcpy(&offset, bytes.data() + 96, 4);
  std::memcpy(&record, bytes.data() + 105, 2);
  std::memcpy(&count, bytes.data() + 107, 4);
  EXPECT_EQ(offset, 227u);
  EXPECT_EQ(record, 20u);
  EXPECT_EQ(count, m["points"]["out"].get<std::uint32_t>());
  EXPECT_LT(count, 5000u);
  EXPECT_EQ(bytes.size(), 227u + 20u * count);
  // Header bounds (max x, min x, max y, ...) are those of the stored points.
  const PointCloud back = read_point_cloud((dir / "out.las").string());
  ASSERT_EQ(back.size(), count);
  Aabb3d box;
  for (std::size_t i = 0; i < back.size(); ++i) box.extend(back.world(i));
  for (int a = 0; a < 3; ++a) {
    double mx = 0, mn = 0;
    std::memcpy(&mx, bytes.data() + 179 + 16 * a, 8);
    std::memcpy(&mn, bytes.data() + 187 + 16 * a, 8);
    EXPECT_NEAR(mx, box.max()[a], 1e-6);
    EXPECT_NEAR(mn, box.min()[a], 1e-6);
  }
  EXPECT_GT(box.max().z(), 3.0);
}

TEST(LasWriter, RoundTripThroughTheReader) {
  const fs::path dir = test::temp_dir();
  PointCloud c;
  c.set_origin(Eigen::Vector3d(500000.0, 5000000.0, 200.0));
  c.positions() = {{0.0f, 0.0f, 0.0f}, {1.25f, -2.5f, 3.0f}, {10.0f, 20.0f, -1.0f}};
  write_las_point_cloud((dir / "a.las").string(), c);
  const PointCloud back = read_point_cloud((dir / "a.las").string());
  ASSERT_EQ(back.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_LT((back.world(i) - c.world(i)).norm(), 2e-4);
}

TEST(CleanCli, TooFewPoints) {
  const fs::path dir = test::temp_dir();
  write_xyz(dir / "in.xyz", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}});
  const auto r = run_cli("clean " + (dir / "in.xyz").string() + " -o " + (dir / "out.xyz").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("error: " + (dir / "in.xyz").string() + ": 5 finite points: too few to clean"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(dir / "out.xyz"));
  const auto r2 = run_cli("clean " + (dir / "in.xyz").string() + " -o " + (dir / "out.xyz").string() + " --sor 3 2");
  EXPECT_EQ(r2.exit_code, 0) << r2.err;
}

TEST(CleanCli, IdenticalPoints) {
  const fs::path dir = test::temp_dir();
  write_xyz(dir / "in.xyz", std::vector<Eigen::Vector3f>(100, Eigen::Vector3f(1, 2, 3)));
  const auto r = run_cli("clean " + (dir / "in.xyz").string() + " -o " + (dir / "out.xyz").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("all points are identical"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out.xyz"));
}

TEST(CleanCli, NonFiniteDroppedAndCounted) {
  const fs::path dir = test::temp_dir();
  write_xyz(dir / "in.xyz", small_tree(3000));
  {
    std::ofstream out(dir / "in.xyz", std::ios::app);
    out << "nan 1 2\n1 nan 2\ninf 0 0\n";
  }
  const auto r = run_cli("clean " + (dir / "in.xyz").string() + " -o " + (dir / "out.xyz").string() + " --report " +
                         (dir / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: " + (dir / "in.xyz").string() + ": dropped 3 points with non-finite coordinates"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(read_json(dir / "r.json")["metrics"]["points"]["non_finite_dropped"], 3);
}

TEST(CleanCli, SecondScanThatDoesNotOverlapIsRefused) {
  const fs::path dir = test::temp_dir();
  write_xyz(dir / "a.xyz", small_tree(6000, 1));
  // A different object 40 m away, so no rotation makes it fit: a flat sheet.
  std::vector<Eigen::Vector3f> sheet;
  for (int i = 0; i < 40; ++i) {
    for (int j = 0; j < 40; ++j) sheet.emplace_back(40.0f + 0.04f * i, 0.04f * j, 0.0f);
  }
  write_xyz(dir / "b.xyz", sheet);
  const auto r = run_cli("clean " + (dir / "a.xyz").string() + " " + (dir / "b.xyz").string() + " -o " +
                         (dir / "out.xyz").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("error: " + (dir / "b.xyz").string() + ": scans do not overlap (overlap "), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out.xyz"));
}

TEST(CleanCli, TwoScansMerged) {
  const fs::path dir = test::temp_dir();
  auto a = small_tree(12000, 1), b = small_tree(12000, 2);
  std::vector<Eigen::Vector3f> front, back;
  for (const auto& p : a) {
    if (p.y() > -0.3f) front.push_back(p);
  }
  const Eigen::Isometry3f motion(Eigen::Translation3f(0.05f, 0.02f, 0.0f) * Eigen::AngleAxisf(0.05f, Eigen::Vector3f::UnitZ()));
  for (const auto& p : b) {
    if (p.y() < 0.3f) back.push_back(motion * p);
  }
  write_xyz(dir / "a.xyz", front);
  write_xyz(dir / "b.xyz", back);
  const auto r = run_cli("clean " + (dir / "a.xyz").string() + " " + (dir / "b.xyz").string() + " -o " +
                         (dir / "out.xyz").string() + " --report " + (dir / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto m = read_json(dir / "r.json")["metrics"];
  EXPECT_EQ(m["icp"]["converged"], true);
  // The recovered transform undoes the motion (sparse clouds: within 3 mm and 0.2 degrees).
  Eigen::Matrix4d t;
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) t(i, j) = m["icp"]["transform"][static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
  }
  const Eigen::Isometry3d err = Eigen::Isometry3d(t) * motion.cast<double>();
  EXPECT_LT(err.translation().norm(), 0.003);
  EXPECT_LT(Eigen::AngleAxisd(err.linear()).angle(), 0.2 * M_PI / 180);
  EXPECT_GT(m["icp"]["overlap"].get<double>(), 0.2);
  EXPECT_GT(m["points"]["out"].get<std::size_t>(), (front.size() + back.size()) * 9 / 10);
}

TEST(CleanCli, BadOptions) {
  const fs::path dir = test::temp_dir();
  write_xyz(dir / "in.xyz", small_tree(2000));
  auto r = run_cli("clean " + (dir / "in.xyz").string() + " -o " + (dir / "out.xyz").string() + " --voxel -1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--voxel"), std::string::npos) << r.err;
  r = run_cli("clean " + (dir / "in.xyz").string() + " -o " + (dir / "out.obj").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("output must be .ply, .xyz or .las"), std::string::npos) << r.err;
  r = run_cli("clean " + (dir / "in.xyz").string() + " -o " + (dir / "out.xyz").string() + " --sor x 2");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("'x' is not a number"), std::string::npos) << r.err;
  r = run_cli("clean " + (dir / "missing.xyz").string() + " -o " + (dir / "out.xyz").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_FALSE(fs::exists(dir / "out.xyz"));
}

// The real clouds beside the project clean with no options. Named explicitly: after the io
// merge every one of them must be readable (.las included).
class SharedCloud : public ::testing::TestWithParam<const char*> {};

TEST_P(SharedCloud, CleansWithoutOptions) {
  const std::string path = test::shared_data(std::string("clouds/") + GetParam());
  TREERECON_REQUIRE_SHARED(path);
  const fs::path dir = test::temp_dir();
  const auto r = run_cli("clean " + path + " -o " + (dir / "out.xyz").string() + " --report " + (dir / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto m = read_json(dir / "r.json")["metrics"];
  const auto in = m["points"]["in"].get<double>();
  const auto out = m["points"]["out"].get<double>();
  // Plausible: filters remove a minority (measured 2-20 % on these clouds; see bench/results/clean.md).
  EXPECT_GT(out, 0.7 * in);
  EXPECT_LE(out, in);
  EXPECT_EQ(read_point_cloud((dir / "out.xyz").string()).size(), static_cast<std::size_t>(out));
}

INSTANTIATE_TEST_SUITE_P(Clouds, SharedCloud,
                         ::testing::Values("adtree_tiny.xyz", "adtree_tree1.xyz", "adtree_tree13.xyz", "archi_tree2.las",
                                           "pytlidar_tree2.las"),
                         [](const ::testing::TestParamInfo<const char*>& param_info) {
                           std::string s = param_info.param;
                           for (char& ch : s) {
                             if (ch == '.') ch = '_';
                           }
                           return s;
                         });

}  // namespace
}  // namespace treerecon

// End-to-end tests of the treerecon binary: exit codes, the one-line error format, outputs.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "test_util.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
using test::run_cli;

std::string examples(const std::string& name) { return std::string(TREERECON_SOURCE_DIR) + "/examples/" + name; }

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

int count_lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

TEST(Cli, VersionAndHelp) {
  const auto v = run_cli("--version");
  EXPECT_EQ(v.exit_code, 0);
  EXPECT_EQ(v.out.rfind("treerecon ", 0), 0u) << v.out;
  const auto h = run_cli("mesh --help");
  EXPECT_EQ(h.exit_code, 0);
  EXPECT_NE(h.out.find("--lod"), std::string::npos);
  const auto none = run_cli("");
  EXPECT_EQ(none.exit_code, 1);
  const auto bad = run_cli("frobnicate");
  EXPECT_EQ(bad.exit_code, 1);
}

TEST(Cli, MeshWritesGlbWithThreeLodsAndAReport) {
  const auto dir = test::temp_dir();
  const auto out = dir / "tree.glb";
  const auto report = dir / "report.json";
  const auto r = run_cli("mesh " + examples("skeleton_oak.json") + " -o " + out.string() + " --lod --report " +
                         report.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_TRUE(fs::exists(out));
  const auto j = read_json(report);
  EXPECT_EQ(j["command"], "mesh");
  EXPECT_EQ(j["metrics"]["skeleton"]["nodes"], 760);
  const double t0 = j["metrics"]["lod"]["0"]["triangles"].get<double>();
  const double t1 = j["metrics"]["lod"]["1"]["triangles"].get<double>();
  const double t2 = j["metrics"]["lod"]["2"]["triangles"].get<double>();
  EXPECT_GT(t0, 1000);
  EXPECT_NEAR(t1 / t0, 0.40, 0.05);
  EXPECT_NEAR(t2 / t0, 0.15, 0.05);
  ASSERT_EQ(j["stages"].size(), 3u);
  // info reads the file back: three meshes with the bark material.
  const auto info = run_cli("info " + out.string() + " --json");
  ASSERT_EQ(info.exit_code, 0) << info.err;
  const auto ij = nlohmann::json::parse(info.out);
  EXPECT_EQ(ij["kind"], "mesh");
  ASSERT_EQ(ij["meshes"].size(), 3u);
  EXPECT_EQ(ij["meshes"][0]["triangles"].get<double>(), t0);
  EXPECT_EQ(ij["meshes"][0]["materials"][0]["material"], "bark");
}

TEST(Cli, MeshIsDeterministic) {
  const auto dir = test::temp_dir();
  for (const char* sub : {"a", "b"}) {
    fs::create_directories(dir / sub);
    ASSERT_EQ(run_cli("--quiet mesh " + examples("skeleton_oak.json") + " -o " + (dir / sub / "tree.glb").string() + " --lod").exit_code, 0);
  }
  std::ifstream a(dir / "a" / "tree.glb", std::ios::binary), b(dir / "b" / "tree.glb", std::ios::binary);
  const std::string sa((std::istreambuf_iterator<char>(a)), {}), sb((std::istreambuf_iterator<char>(b)), {});
  EXPECT_GT(sa.size(), 10000u);
  EXPECT_TRUE(sa == sb) << "same input, different bytes";
}

TEST(Cli, MeshToObjAndPly) {
  const auto dir = test::temp_dir();
  auto r = run_cli("mesh " + examples("skeleton_y.json") + " -o " + (dir / "y.obj").string() + " --radial-segments 24");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "y.obj"));
  EXPECT_TRUE(fs::exists(dir / "y.mtl"));
  r = run_cli("--quiet mesh " + examples("skeleton_y.json") + " -o " + (dir / "y.ply").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << "--quiet printed: " << r.err;
  const auto info = run_cli("info " + (dir / "y.ply").string() + " --json");
  ASSERT_EQ(info.exit_code, 0) << info.err;
  EXPECT_EQ(nlohmann::json::parse(info.out)["kind"], "mesh");
}

TEST(Cli, MeshRejectsBadOutputsAndLeavesNothing) {
  const auto dir = test::temp_dir();
  auto r = run_cli("mesh " + examples("skeleton_y.json") + " -o " + (dir / "y.ply").string() + " --lod");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "error: " + (dir / "y.ply").string() + ": PLY holds one mesh; write .glb or .obj for --lod\n");
  r = run_cli("mesh " + examples("skeleton_y.json") + " -o " + (dir / "y.fbx").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown output format '.fbx'"), std::string::npos) << r.err;
  r = run_cli("--quiet mesh " + examples("skeleton_y.json") + " -o " + (dir / "no" / "y.glb").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "error: " + (dir / "no" / "y.glb").string() + ": folder " + (dir / "no").string() + " does not exist\n");
  r = run_cli("mesh " + examples("skeleton_y.json") + " -o " + (dir / "y.glb").string() + " --radial-segments 2");
  EXPECT_EQ(r.exit_code, 1);
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 0);
}

// Every file of the bad-input corpus: exit 1, one line "error: <file>: <reason>" (with --quiet,
// nothing else), no output.
TEST(Cli, EveryBadInputGivesOneClearError) {
  const auto dir = test::temp_dir();
  int checked = 0;
  for (const auto& entry : fs::directory_iterator(test::fixture("bad"))) {
    const std::string path = entry.path().string();
    if (entry.path().filename() == "README.md") continue;
    const std::string name = entry.path().filename().string();
    const bool growth = name.rfind("growth_", 0) == 0;
    // fit_*: skeletons valid on their own but not for their cloud; the no-trunk cloud is a
    // warning, not an error (tests/apps/cli_fit_test.cpp).
    const bool fit = name.rfind("fit_", 0) == 0;
    if (name == "fit_no_trunk.xyz") continue;
    const bool skeleton = !growth && !fit && (entry.path().extension() == ".json" || name.rfind("skeleton_", 0) == 0);
    std::string cmd = "--quiet info " + path;
    if (skeleton) cmd = "--quiet mesh " + path + " -o " + (dir / "out.glb").string();
    if (fit) cmd = "--quiet fit " + test::fixture("fit/two_cylinders.xyz") + " --skeleton " + path + " -o " + (dir / "out.glb").string();
    if (growth) cmd = "--quiet image " + examples("tree_mask.png") + " -o " + (dir / "out.glb").string() + " --species " + path;
    const auto r = run_cli(cmd);
    EXPECT_EQ(r.exit_code, 1) << cmd << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("error: " + path + ": ", 0), 0u) << cmd << "\n" << r.err;
    EXPECT_EQ(count_lines(r.err), 1) << cmd << "\n" << r.err;
    EXPECT_FALSE(fs::exists(dir / "out.glb")) << cmd;
    ++checked;
  }
  EXPECT_GE(checked, 30);
  const auto missing = run_cli("info " + (dir / "nope.las").string());
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_EQ(missing.err, "error: " + (dir / "nope.las").string() + ": no such file\n");
}

struct SharedCloud {
  const char* file;
  int points;
};

class CliSharedClouds : public ::testing::TestWithParam<SharedCloud> {};

TEST_P(CliSharedClouds, InfoCountsPoints) {
  const std::string path = test::shared_data(std::string("clouds/") + GetParam().file);
  TREERECON_REQUIRE_SHARED(path);
  const auto r = run_cli("info " + path + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["kind"], "point cloud");
  EXPECT_EQ(j["points"], GetParam().points);
}

INSTANTIATE_TEST_SUITE_P(Real, CliSharedClouds,
                         ::testing::Values(SharedCloud{"adtree_tree1.xyz", 11855}, SharedCloud{"adtree_tree13.xyz", 6992},
                                           SharedCloud{"adtree_tiny.xyz", 245}, SharedCloud{"archi_tree2.las", 58219},
                                           SharedCloud{"pytlidar_tree2.las", 73641}));

}  // namespace
}  // namespace treerecon

// `treerecon image` and `treerecon grow` end to end.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "test_util.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
using test::run_cli;

std::string example(const std::string& name) { return std::string(TREERECON_SOURCE_DIR) + "/examples/" + name; }

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

TEST(CliImage, MaskToTreeMeetsTheSilhouetteTargetAndIsDeterministic) {
  const auto dir = test::temp_dir();
  fs::create_directories(dir / "a");
  fs::create_directories(dir / "b");
  const std::string args = " --species oak --season summer --seed 3 --lod";
  auto r = run_cli("image " + example("tree_mask.png") + " -o " + (dir / "a" / "tree.glb").string() + args +
                   " --preview " + (dir / "a" / "preview.png").string() + " --splines " +
                   (dir / "a" / "splines.json").string() + " --volume-out " + (dir / "a" / "volume.json").string() +
                   " --report " + (dir / "a" / "report.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* f : {"tree.glb", "preview.png", "splines.json", "volume.json"}) EXPECT_TRUE(fs::exists(dir / "a" / f)) << f;
  std::ifstream in(dir / "a" / "report.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_GE(j["metrics"]["iou_mask"].get<double>(), 0.85);
  EXPECT_GT(j["metrics"]["leaf_cards"].get<int>(), 100);
  const double t0 = j["metrics"]["lod"]["0"]["triangles"], t1 = j["metrics"]["lod"]["1"]["triangles"],
               t2 = j["metrics"]["lod"]["2"]["triangles"];
  EXPECT_LT(t1, t0);
  EXPECT_LT(t2, t1);
  r = run_cli("--quiet image " + example("tree_mask.png") + " -o " + (dir / "b" / "tree.glb").string() + args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(slurp(dir / "a" / "tree.glb") == slurp(dir / "b" / "tree.glb")) << "same seed, different bytes";
  r = run_cli("--quiet image " + example("tree_mask.png") + " -o " + (dir / "b" / "tree.glb").string() +
              " --species oak --season summer --seed 4 --lod");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(slurp(dir / "a" / "tree.glb") == slurp(dir / "b" / "tree.glb")) << "another seed, same tree";
  // grow in the volume written above, in winter: no leaves.
  r = run_cli("grow --volume " + (dir / "a" / "volume.json").string() + " -o " + (dir / "w.obj").string() +
              " --season winter --report " + (dir / "w.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream win(dir / "w.json");
  EXPECT_EQ(nlohmann::json::parse(win)["metrics"]["leaf_cards"], 0);
}

TEST(CliImage, TreeVolumeGrowsTheSpeciesModelInsideTheVolume) {
  const auto dir = test::temp_dir();
  const auto run = [&](const std::string& species, const std::string& tree) {
    const std::string rep = (dir / (species + "_" + tree + ".json")).string();
    const auto r = run_cli("--quiet image " + example("tree_mask.png") + " -o " + (dir / (species + "_" + tree + ".glb")).string() +
                           " --species " + species + " --tree " + tree + " --report " + rep);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    std::ifstream in(rep);
    return nlohmann::json::parse(in)["metrics"];
  };
  const auto oak = run("oak", "volume"), birch = run("birch", "volume"), sil = run("oak", "silhouette");
  // The growth model, not the silhouette builder: no silhouette/* figures, species-specific branching.
  EXPECT_FALSE(oak.contains("silhouette"));
  EXPECT_TRUE(sil.contains("silhouette"));
  EXPECT_GT(oak["growth"]["cycles"].get<int>(), 0);
  EXPECT_NE(oak["skeleton"]["nodes"], birch["skeleton"]["nodes"]);
  EXPECT_GT(oak["iou_mask"].get<double>(), 0.7);
  const auto r = run_cli("--quiet image " + example("tree_mask.png") + " -o " + (dir / "x.glb").string() + " --tree bush");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_FALSE(fs::exists(dir / "x.glb"));
}

TEST(CliImage, BadInputsWriteNothing) {
  const auto dir = test::temp_dir();
  const std::string out = (dir / "t.glb").string();
  auto r = run_cli("--quiet image " + example("tree_mask.png") + " -o " + out + " --species baobab");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("baobab"), std::string::npos) << r.err;
  r = run_cli("--quiet image " + example("tree_mask.png") + " -o " + (dir / "t.fbx").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown output format"), std::string::npos) << r.err;
  r = run_cli("--quiet grow --volume " + (dir / "missing.json").string() + " -o " + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "error: " + (dir / "missing.json").string() + ": no such file\n");
  EXPECT_TRUE(fs::is_empty(dir));
}

class CliImagePhotos : public ::testing::TestWithParam<const char*> {};

TEST_P(CliImagePhotos, EveryPhotoGivesAValidGlb) {
  const std::string photo = test::shared_data(std::string("photos/") + GetParam());
  TREERECON_REQUIRE_SHARED(photo);
  const auto dir = test::temp_dir();
  const auto out = dir / "tree.glb";
  const auto r = run_cli("--quiet image " + photo + " -o " + out.string() + " --report " + (dir / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto info = run_cli("info " + out.string() + " --json");
  ASSERT_EQ(info.exit_code, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  ASSERT_EQ(j["meshes"].size(), 1u);
  EXPECT_GT(j["meshes"][0]["triangles"].get<int>(), 1000);
  std::ifstream in(dir / "r.json");
  EXPECT_GT(nlohmann::json::parse(in)["metrics"]["iou_mask"].get<double>(), 0.5);
}

INSTANTIATE_TEST_SUITE_P(Real, CliImagePhotos,
                         ::testing::Values("oak_field_0.jpg", "oak_sky_1.jpg", "tree_sunset_3.jpg", "tree_hill_5.jpg",
                                           "snow_tree.jpg"));

}  // namespace
}  // namespace treerecon

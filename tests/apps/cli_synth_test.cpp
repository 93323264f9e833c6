// `treerecon synth` and `treerecon eval` end to end: the dataset layout, same seed same bytes,
// the truth against itself, and bad inputs through the CLI.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "test_util.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
using test::run_cli;
using test::slurp;

nlohmann::json json_file(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

// Small and fast (Debug build): young trees, few rays.
const std::string kSmall = " --cycles 6 --rays 48x40 --photo-size 96x64 --views 2 --height 4";

TEST(CliSynth, WritesTheDatasetAndTheSameSeedGivesTheSameBytes) {
  const auto dir = test::temp_dir();
  const std::string a = (dir / "a").string(), b = (dir / "b").string();
  auto r = run_cli("--quiet synth -o " + a + " --count 2 --species oak,pine --seed 5 --noise kinect" + kSmall);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_cli("--quiet synth -o " + b + " --count 2 --species oak,pine --seed 5 --noise kinect" + kSmall);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto ds = json_file(dir / "a" / "dataset.json");
  ASSERT_EQ(ds["trees"].size(), 2u);
  EXPECT_EQ(ds["trees"][1]["species"], "pine");
  EXPECT_EQ(ds["trees"][1]["seed"], 6);
  int files = 0;
  for (const char* tree : {"tree_0000", "tree_0001"}) {
    for (const char* f : {"skeleton.json", "cylinders.csv", "cylinders_tree.csv", "tree.glb", "truth.json", "scan_00.ply",
                          "scan_00.json", "scan_01.ply", "scan_01.json", "merged.ply", "mask.png", "photo.png",
                          "camera.json"}) {
      const fs::path pa = dir / "a" / tree / f, pb = dir / "b" / tree / f;
      ASSERT_TRUE(fs::exists(pa)) << pa;
      EXPECT_GT(fs::file_size(pa), 0u) << pa;
      EXPECT_TRUE(slurp(pa) == slurp(pb)) << "same seed, different bytes: " << f;
      ++files;
    }
  }
  EXPECT_EQ(files, 26);
  const auto truth = json_file(dir / "a" / "tree_0000" / "truth.json");
  EXPECT_GT(truth["volume_m3"].get<double>(), 0.0);
  EXPECT_GT(truth["dbh_m"].get<double>(), 0.02);
  const auto scan = json_file(dir / "a" / "tree_0000" / "scan_00.json");
  EXPECT_EQ(scan["rays"], 48 * 40);
  EXPECT_EQ(scan["sensor_position"].size(), 3u);
  EXPECT_GT(scan["bark_points"].get<int>(), 50);
  // The merged scan holds every view's points.
  EXPECT_EQ(truth["merged_points"].get<std::size_t>(),
            truth["scans"][0]["points"].get<std::size_t>() + truth["scans"][1]["points"].get<std::size_t>());
  // Another seed, another tree.
  r = run_cli("--quiet synth -o " + b + " --count 1 --species oak --seed 9" + kSmall);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(slurp(dir / "a" / "tree_0000" / "tree.glb") == slurp(dir / "b" / "tree_0000" / "tree.glb"));

  // eval: the truth's own skeleton, cylinders and mesh give zero error.
  const std::string t0 = (dir / "a" / "tree_0000").string();
  for (const char* f : {"skeleton.json", "cylinders.csv", "tree.glb"}) {
    const std::string report = (dir / (std::string(f) + ".report.json")).string();
    r = run_cli("eval " + t0 + "/" + f + " --truth " + t0 + " --spacing 0.01 --report " + report);
    ASSERT_EQ(r.exit_code, 0) << f << ": " << r.err;
    EXPECT_NE(r.out.find("silhouette IoU"), std::string::npos) << r.out;
    const auto acc = json_file(report)["metrics"]["accuracy"];
    EXPECT_NEAR(acc["volume"]["rel_error"].get<double>(), 0.0, 1e-9) << f;
    if (std::string(f) != "cylinders.csv") {  // 12-sided cylinders are not the smooth tubes
      EXPECT_LT(acc["surface"]["reconstruction_to_truth_m"]["median"].get<double>(), 1e-4) << f;
    }
    if (std::string(f) != "tree.glb") {
      EXPECT_DOUBLE_EQ(acc["recall"].get<double>(), 1.0) << f;
      EXPECT_DOUBLE_EQ(acc["precision"].get<double>(), 1.0) << f;
      EXPECT_NEAR(acc["dbh"]["error_m"].get<double>(), 0.0, 1e-9) << f;
      for (const auto& c : acc["radius_classes"]) EXPECT_NEAR(c["mean_abs_m"].get<double>(), 0.0, 1e-6) << f;
    } else {
      EXPECT_DOUBLE_EQ(acc["silhouette_iou"].get<double>(), 1.0);
      EXPECT_NEAR(acc["dbh"]["rel_error"].get<double>(), 0.0, 0.02);
    }
  }
}

TEST(CliSynth, BadOptionsGiveOneClearError) {
  const auto dir = test::temp_dir();
  const std::string out = (dir / "ds").string();
  struct Case {
    std::string args, error;
  };
  std::ofstream(dir / "file.txt") << "x";
  const Case cases[] = {
      {"--noise loud", "error: --noise: 'loud' is not kinect, tls or a sigma in metres (0..1)\n"},
      {"--noise 2", "error: --noise: '2' is not kinect, tls or a sigma in metres (0..1)\n"},
      {"--photo-size 10", "error: --photo-size: '10' is not WxH with sides 1..8192\n"},
      {"--rays 0x5", "error: --rays: '0x5' is not WxH with sides 1..4096\n"},
      {"--species oak,,pine", "error: --species: 'oak,,pine': empty name in the list\n"},
  };
  for (const auto& c : cases) {
    const auto r = run_cli("--quiet synth -o " + out + " " + c.args);
    EXPECT_EQ(r.exit_code, 1) << c.args;
    EXPECT_EQ(r.err, c.error) << c.args;
  }
  auto r = run_cli("--quiet synth -o " + out + " --species nosuchtree");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind("error: nosuchtree: ", 0), 0u) << r.err;
  r = run_cli("--quiet synth -o " + (dir / "file.txt").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "error: " + (dir / "file.txt").string() + ": exists and is not a folder\n");
  EXPECT_FALSE(fs::exists(out));
}

TEST(CliEval, BadInputsGiveOneClearError) {
  const auto dir = test::temp_dir();
  const std::string skel = std::string(TREERECON_SOURCE_DIR) + "/examples/skeleton_oak.json";
  const std::string missing = (dir / "nope").string();
  auto r = run_cli("--quiet eval " + skel + " --truth " + missing);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "error: " + missing + ": no such folder (give a tree folder written by `treerecon synth`)\n");
  r = run_cli("--quiet eval " + skel + " --truth " + skel);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "error: " + skel + ": not a folder (give a tree folder written by `treerecon synth`)\n");
  fs::create_directories(dir / "empty");
  r = run_cli("--quiet eval " + skel + " --truth " + (dir / "empty").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind("error: " + (dir / "empty" / "skeleton.json").string() + ": missing: a ground-truth folder holds", 0), 0u)
      << r.err;

  // A truth folder whose files are empty: the first one read is named.
  fs::create_directories(dir / "hollow");
  for (const char* f : {"skeleton.json", "cylinders.csv", "tree.glb"}) std::ofstream(dir / "hollow" / f);
  r = run_cli("--quiet eval " + skel + " --truth " + (dir / "hollow").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind("error: " + (dir / "hollow" / "skeleton.json").string() + ": ", 0), 0u) << r.err;

  // Bad reconstructions against a good truth folder.
  const std::string ds = (dir / "ds").string();
  r = run_cli("--quiet synth -o " + ds + kSmall);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string truth = ds + "/tree_0000";
  const std::string bad = std::string(TREERECON_TEST_DATA) + "/bad/";
  const std::pair<std::string, std::string> recs[] = {
      {bad + "reconstruction.txt", "unknown reconstruction format '.txt' (a mesh .glb .obj .ply, a skeleton .json .ply or a cylinder table .csv)"},
      {bad + "empty_qsm.csv", ""},
      {bad + "qsm_short_row.csv", "line "},
      {bad + "empty_skeleton.json", ""},
      {bad + "empty.ply", "empty file"},
      {(dir / "none.glb").string(), "no such file"},
  };
  for (const auto& [path, what] : recs) {
    r = run_cli("--quiet eval " + path + " --truth " + truth);
    EXPECT_EQ(r.exit_code, 1) << path;
    EXPECT_EQ(r.err.rfind("error: " + path + ": " + what, 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
}

}  // namespace
}  // namespace treerecon

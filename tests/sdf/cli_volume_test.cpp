// treerecon volume / render from the command line: outputs, exit codes, error lines.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "test_util.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;

std::string drawn_mask(const fs::path& dir) {
  cv::Mat m(200, 160, CV_8U, cv::Scalar(0));
  cv::ellipse(m, cv::Point(80, 80), cv::Size(60, 55), 0, 0, 360, cv::Scalar(255), -1);
  cv::rectangle(m, cv::Rect(74, 120, 12, 70), cv::Scalar(255), -1);
  const std::string p = (dir / "mask.png").string();
  cv::imwrite(p, m);
  return p;
}

TEST(CliVolume, MaskToVolumeWithAllOutputs) {
  const auto dir = test::temp_dir();
  const std::string mask = drawn_mask(dir);
  const std::string out = (dir / "v.json").string();
  const auto r = test::run_cli("volume " + mask + " -o " + out + " --height 12 --mask-out " + (dir / "m.png").string() +
                               " --preview " + (dir / "p.png").string() + " --preview-size 64x64 --glsl " + (dir / "v.glsl").string() +
                               " --mesh " + (dir / "v.obj").string() + " --mesh-resolution 40 --report " +
                               (dir / "r.json").string() + " -q");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* f : {"v.json", "m.png", "p.png", "v.glsl", "v.obj", "r.json"}) EXPECT_TRUE(fs::exists(dir / f)) << f;
  nlohmann::json rep;
  std::ifstream(dir / "r.json") >> rep;
  EXPECT_GE(rep["metrics"]["iou_front"].get<double>(), 0.95);
  EXPECT_NEAR(rep["metrics"]["height_m"].get<double>(), 12.0, 1e-9);
  nlohmann::json vol;
  std::ifstream(out) >> vol;
  EXPECT_EQ(vol["version"], 1);
  EXPECT_EQ(vol["frame"], "y-up metres");
  EXPECT_EQ(vol["source"]["mode"], "mask");
  EXPECT_TRUE(vol["silhouette_complete"].get<bool>());
  const auto rr = test::run_cli("render " + out + " -o " + (dir / "side.png").string() + " --azimuth 90 --size 64x48 -q");
  ASSERT_EQ(rr.exit_code, 0) << rr.err;
  const cv::Mat img = cv::imread((dir / "side.png").string());
  EXPECT_EQ(img.cols, 64);
  EXPECT_EQ(img.rows, 48);
}

TEST(CliVolume, BadInputsExitOneWithoutOutput) {
  const auto dir = test::temp_dir();
  const std::string black = (dir / "black.png").string();
  cv::imwrite(black, cv::Mat(64, 64, CV_8U, cv::Scalar(0)));
  const std::string out = (dir / "v.json").string();
  auto r = test::run_cli("volume " + black + " -o " + out + " --preview " + (dir / "p.png").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("error: " + black + ": the mask is empty (all black)"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(dir / "p.png"));

  const std::string cut = (dir / "cut.jpg").string();
  std::ofstream(cut, std::ios::binary) << "\xFF\xD8\xFF\xE0 not really a jpeg";
  r = test::run_cli("volume " + cut + " -o " + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("error: " + cut + ": "), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));

  r = test::run_cli("volume " + drawn_mask(dir) + " -o " + out + " --step 0");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--step"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));

  const std::string bad = (dir / "bad.json").string();
  std::ofstream(bad) << "{\"version\":1,\"blend\":0,\"primitives\":[{\"y0\":1,\"y1\":0,\"left\":1,\"right\":1}]}";
  r = test::run_cli("render " + bad + " -o " + (dir / "x.png").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("error: " + bad + ": primitives/0: y1 must be above y0"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "x.png"));
}

}  // namespace
}  // namespace treerecon

// `treerecon image` on a drawn mask with two trees on the same ground: both are grown.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "test_util.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;

// x range (metres) of an OBJ's vertices.
std::pair<double, double> obj_x_range(const fs::path& p) {
  std::ifstream in(p);
  std::string line;
  double lo = 1e30, hi = -1e30;
  while (std::getline(in, line)) {
    if (line.rfind("v ", 0) != 0) continue;
    std::istringstream s(line.substr(2));
    double x = 0;
    s >> x;
    lo = std::min(lo, x), hi = std::max(hi, x);
  }
  return {lo, hi};
}

TEST(CliImageTrees, TwoTreesOnOneGroundAreBothGrown) {
  const auto dir = test::temp_dir();
  // A 370 px tall tree at x 120 (crown radius 70), a 230 px tall one at x 330 (crown 50).
  cv::Mat m(440, 440, CV_8U, cv::Scalar(0));
  cv::rectangle(m, cv::Rect(112, 180, 16, 250), cv::Scalar(255), -1);
  cv::circle(m, cv::Point(120, 130), 70, cv::Scalar(255), -1);
  cv::rectangle(m, cv::Rect(325, 300, 10, 130), cv::Scalar(255), -1);
  cv::circle(m, cv::Point(330, 250), 50, cv::Scalar(255), -1);
  const std::string mask = (dir / "two.png").string();
  cv::imwrite(mask, m);
  const auto r = test::run_cli("image " + mask + " -o " + (dir / "t.obj").string() + " --report " +
                               (dir / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("2 trees"), std::string::npos) << r.err;
  std::ifstream in(dir / "r.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["metrics"]["silhouette"]["trees"].get<int>(), 2);
  // Height 10 m over 370 rows (60..429). The mesh spans both crowns, x 50..380 px.
  const auto [lo, hi] = obj_x_range(dir / "t.obj");
  EXPECT_NEAR((hi - lo) / (10.0 / 370.0), 330.0, 12.0);
}

TEST(CliImageTrees, OneTreeWithASpeckStaysOneTree) {
  const auto dir = test::temp_dir();
  cv::Mat m(300, 300, CV_8U, cv::Scalar(0));
  cv::rectangle(m, cv::Rect(142, 150, 16, 140), cv::Scalar(255), -1);
  cv::circle(m, cv::Point(150, 100), 70, cv::Scalar(255), -1);
  cv::rectangle(m, cv::Rect(260, 284, 4, 6), cv::Scalar(255), -1);  // a speck on the ground
  const std::string mask = (dir / "one.png").string();
  cv::imwrite(mask, m);
  const auto r = test::run_cli("image " + mask + " -o " + (dir / "t.obj").string() + " --report " +
                               (dir / "r.json").string() + " -q");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(dir / "r.json");
  EXPECT_EQ(nlohmann::json::parse(in)["metrics"]["silhouette"]["trees"].get<int>(), 1);
}

}  // namespace
}  // namespace treerecon

// Automatic photo masks: one generated photo with a known tree per failure class seen on real
// photos (grey cloudy sky, greyscale, backlit silhouette, trunk before a forest line, two trees
// and --pick, a crown cut by the frame, a trunk before a wall or a fence), the confidence, and the --box / --pick flags.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/image/mask.h"

namespace treerecon {
namespace {

constexpr int kW = 360, kH = 300, kHorizon = 220;

struct Scene {
  enum class Sky { Blue, GreyClouds, Sunset };
  Sky sky = Sky::Blue;
  bool greyscale = false;
  bool backlit = false;      // a dark, smooth silhouette against a bright sky
  bool forest_line = false;  // a dark green band along the horizon behind the trunk
  bool second_tree = false;  // a smaller tree at the left
  bool cut_by_top = false;   // the crown runs off the top of the photo
  bool building = false;     // a beige wall with a dark roof line along the horizon behind the trunk
  bool fence = false;        // dark vertical slats along the horizon behind the trunk
  bool edge_tree = false;    // a tall tree cut by the left edge whose crown touches the centre one
  bool low_branch = false;   // a leafy limb from the crown to the left edge: the sky under it is cut off
};

struct Generated {
  RgbImage photo;
  Mask tree;    // the centre tree
  Mask second;  // the left tree, when there is one
};

Mask to_mask(const cv::Mat& m) {
  Mask out(m.cols, m.rows);
  std::copy(m.datastart, m.dataend, out.pixels.begin());
  for (auto& p : out.pixels) p = p ? 255 : 0;
  return out;
}

// Crown (ellipse) and trunk (down into the ground by 15 px) of a tree; RGB colours.
void draw_tree(cv::Mat& img, cv::Mat& truth, cv::Point crown, cv::Size axes, int trunk_x, int trunk_w, const Scene& sc,
               cv::RNG& rng) {
  cv::Mat crown_m(img.size(), CV_8U, cv::Scalar(0)), trunk_m(img.size(), CV_8U, cv::Scalar(0));
  cv::ellipse(crown_m, crown, axes, 0, 0, 360, 255, -1);
  cv::rectangle(trunk_m, cv::Rect(trunk_x - trunk_w / 2, crown.y, trunk_w, kHorizon + 15 - crown.y), 255, -1);
  cv::Mat leaves(img.size(), CV_8UC3);
  if (sc.backlit) {
    leaves.setTo(cv::Scalar(25, 22, 18));
    cv::Mat n(img.size(), CV_8UC3);
    rng.fill(n, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(3));
    leaves += n;
  } else {
    // Leaves: light and dark specks (texture), the cue that separates a crown from a sky.
    cv::Mat n(img.size(), CV_32FC3);
    rng.fill(n, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(1));
    cv::Mat base(img.size(), CV_32FC3, cv::Scalar(50, 110, 40));
    cv::Mat f = base + n * 28.0;
    f.convertTo(leaves, CV_8UC3);
  }
  leaves.copyTo(img, crown_m);
  img.setTo(sc.backlit ? cv::Scalar(20, 18, 15) : cv::Scalar(100, 72, 50), trunk_m & ~crown_m);
  truth |= crown_m | trunk_m;
}

Generated generate(const Scene& sc) {
  cv::RNG rng(12345);
  cv::Mat img(kH, kW, CV_8UC3);
  for (int y = 0; y < kH; ++y) {
    const double t = static_cast<double>(y) / kHorizon;
    cv::Scalar c;
    switch (sc.sky) {
      case Scene::Sky::Blue: c = cv::Scalar(70 + 90 * t, 130 + 70 * t, 230 - 10 * t); break;
      case Scene::Sky::GreyClouds: c = cv::Scalar(175 + 20 * t, 178 + 20 * t, 185 + 20 * t); break;
      case Scene::Sky::Sunset: c = cv::Scalar(250, 170 + 60 * t, 90 + 100 * t); break;
    }
    img.row(y).setTo(c);
  }
  if (sc.sky == Scene::Sky::GreyClouds) {
    // Soft bright and dark cloud blobs.
    cv::Mat clouds(kH, kW, CV_32F, cv::Scalar(0));
    for (int i = 0; i < 25; ++i)
      cv::circle(clouds, cv::Point(rng.uniform(0, kW), rng.uniform(0, kHorizon)), rng.uniform(15, 45), rng.uniform(-25.0, 30.0), -1);
    cv::GaussianBlur(clouds, clouds, cv::Size(0, 0), 14);
    for (int y = 0; y < kHorizon; ++y)
      for (int x = 0; x < kW; ++x) {
        auto& p = img.at<cv::Vec3b>(y, x);
        for (int c = 0; c < 3; ++c) p[c] = cv::saturate_cast<std::uint8_t>(p[c] + clouds.at<float>(y, x));
      }
  }
  {
    cv::Mat grass(kH - kHorizon, kW, CV_32FC3);
    rng.fill(grass, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(12));
    grass += cv::Scalar(105, 160, 60);
    grass.convertTo(img.rowRange(kHorizon, kH), CV_8UC3);
  }
  cv::Mat sky_noise(kH, kW, CV_32FC3);
  rng.fill(sky_noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(1.0));
  if (sc.forest_line) {
    cv::Mat band(kHorizon - 175, kW, CV_32FC3);
    rng.fill(band, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(18));
    band += cv::Scalar(30, 70, 30);
    band.convertTo(img.rowRange(175, kHorizon), CV_8UC3);
  }
  if (sc.building) {
    cv::Mat wall(kHorizon - 160, kW, CV_32FC3);
    rng.fill(wall, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(4));
    wall += cv::Scalar(190, 175, 140);
    wall.convertTo(img.rowRange(160, kHorizon), CV_8UC3);
    img.rowRange(160, 168).setTo(cv::Scalar(60, 55, 50));
  }
  if (sc.fence)
    for (int x = 0; x < kW; x += 9) img(cv::Rect(x, 185, 4, kHorizon - 185)).setTo(cv::Scalar(70, 60, 50));
  Generated g;
  cv::Mat truth(kH, kW, CV_8U, cv::Scalar(0)), second(kH, kW, CV_8U, cv::Scalar(0));
  if (sc.edge_tree) draw_tree(img, second, cv::Point(40, 130), cv::Size(95, 90), 40, 12, sc, rng);
  if (sc.second_tree) draw_tree(img, second, cv::Point(55, 135), cv::Size(40, 40), 55, 10, sc, rng);
  if (sc.cut_by_top)
    draw_tree(img, truth, cv::Point(200, 50), cv::Size(95, 100), 200, 18, sc, rng);
  else
    draw_tree(img, truth, cv::Point(200, 100), cv::Size(75, 60), 200, 16, sc, rng);
  if (sc.low_branch) {
    // Leaves like the crown's, from the trunk to the left edge in the lower half of the photo.
    cv::Mat limb(kH, kW, CV_8U, cv::Scalar(0)), n(kH, kW, CV_32FC3), f;
    limb(cv::Rect(0, 150, 205, 14)).setTo(255);
    rng.fill(n, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(1));
    cv::Mat leaves = cv::Mat(kH, kW, CV_32FC3, cv::Scalar(50, 110, 40)) + n * 28.0;
    leaves.convertTo(f, CV_8UC3);
    f.copyTo(img, limb);
    truth |= limb;
  }
  cv::Mat f;
  img.convertTo(f, CV_32FC3);
  f += sky_noise;
  f.convertTo(img, CV_8UC3);
  if (sc.greyscale) {
    cv::Mat grey;
    cv::cvtColor(img, grey, cv::COLOR_RGB2GRAY);
    cv::cvtColor(grey, img, cv::COLOR_GRAY2RGB);
  }
  g.photo.width = kW;
  g.photo.height = kH;
  g.photo.pixels.assign(img.datastart, img.dataend);
  g.tree = to_mask(truth);
  g.second = to_mask(second);
  return g;
}

PhotoSegmentation segment(const Generated& g, const MaskOptions& mo = {}) {
  std::vector<std::string> warnings;
  return segment_photo_scored(g.photo, "synthetic", mo, warnings);
}

TEST(MaskSegment, BlueSkyTreeFoundWithHighConfidence) {
  const Generated g = generate({});
  const PhotoSegmentation r = segment(g);
  EXPECT_GE(mask_iou(r.mask, g.tree), 0.9);
  EXPECT_GE(r.confidence, kLowMaskConfidence);
  EXPECT_LE(r.confidence, 1.0);
}

// A grey, cloudy sky: the old single sky colour rejected it ("the top is not a uniform sky").
TEST(MaskSegment, GreyCloudySky) {
  Scene sc;
  sc.sky = Scene::Sky::GreyClouds;
  const Generated g = generate(sc);
  EXPECT_GE(mask_iou(segment(g).mask, g.tree), 0.85);
}

// Greyscale: no hue at all, the crown is told from the clouds by its texture.
TEST(MaskSegment, GreyscalePhoto) {
  Scene sc;
  sc.sky = Scene::Sky::GreyClouds;
  sc.greyscale = true;
  const Generated g = generate(sc);
  EXPECT_GE(mask_iou(segment(g).mask, g.tree), 0.85);
}

// Backlit: a dark silhouette with no texture against a bright sunset.
TEST(MaskSegment, BacklitDarkTree) {
  Scene sc;
  sc.sky = Scene::Sky::Sunset;
  sc.backlit = true;
  const Generated g = generate(sc);
  EXPECT_GE(mask_iou(segment(g).mask, g.tree), 0.9);
}

// The trunk in front of a darker forest line continues down to the ground instead of stopping
// at the forest line, and the forest line itself is not tree.
TEST(MaskSegment, TrunkBeforeAForestLine) {
  Scene sc;
  sc.forest_line = true;
  const Generated g = generate(sc);
  const PhotoSegmentation r = segment(g);
  EXPECT_GE(mask_iou(r.mask, g.tree), 0.85);
  int lowest = -1;
  for (int y = 0; y < kH; ++y)
    if (r.mask.at(200, y)) lowest = y;
  EXPECT_GE(lowest, kHorizon + 5) << "the trunk stops at the forest line";
  for (int x : {15, 340}) EXPECT_FALSE(r.mask.at(x, 200)) << "forest line at x " << x;
}

// A trunk before a wall or a fence: the trunk continues down to the ground in front of them, and
// neither the wall nor the fence becomes part of the tree.
TEST(MaskSegment, TrunkBeforeABuildingOrAFence) {
  for (const bool building : {true, false}) {
    Scene sc;
    sc.building = building;
    sc.fence = !building;
    const Generated g = generate(sc);
    const PhotoSegmentation r = segment(g);
    EXPECT_GE(mask_iou(r.mask, g.tree), 0.85) << (building ? "building" : "fence");
    int lowest = -1;
    for (int y = 0; y < kH; ++y)
      if (r.mask.at(200, y)) lowest = y;
    EXPECT_GE(lowest, kHorizon + 5) << (building ? "building" : "fence") << ": the trunk stops at it";
    for (int x : {15, 340}) EXPECT_FALSE(r.mask.at(x, 200)) << (building ? "building" : "fence") << " at x " << x;
  }
}

// Two trees: the one nearest the centre by default, the other with --pick.
TEST(MaskSegment, TwoTreesNearestCentreOrPick) {
  Scene sc;
  sc.second_tree = true;
  const Generated g = generate(sc);
  EXPECT_GE(mask_iou(segment(g).mask, g.tree), 0.85);
  MaskOptions mo;
  mo.pick = std::array<int, 2>{55, 135};
  EXPECT_GE(mask_iou(segment(g, mo).mask, g.second), 0.8);
}

// A crown cut by the top of the photo: still found, with less confidence than a whole tree.
TEST(MaskSegment, CrownCutByTheFrame) {
  Scene sc;
  sc.cut_by_top = true;
  const Generated g = generate(sc);
  const PhotoSegmentation r = segment(g);
  EXPECT_GE(mask_iou(r.mask, g.tree), 0.85);
  EXPECT_LT(r.confidence, segment(generate({})).confidence);
}

// Sky under a low limb that runs off the frame is cut off from the rest of the sky (no sky seed
// reaches it): it is still background, not a part of the crown.
TEST(MaskSegment, SkyCutOffUnderALowLimbIsBackground) {
  Scene sc;
  sc.low_branch = true;
  const Generated g = generate(sc);
  const PhotoSegmentation r = segment(g);
  EXPECT_GE(mask_iou(r.mask, g.tree), 0.85);
  int pocket = 0, inside = 0;
  for (int y = 170; y < kHorizon - 5; ++y)
    for (int x = 10; x < 180; ++x, ++pocket) inside += r.mask.at(x, y) ? 1 : 0;
  EXPECT_LT(inside, pocket / 20) << inside << " of " << pocket << " sky pixels under the limb are in the mask";
}

TEST(MaskSegment, BoxUsesGrabCutFromTheBox) {
  const Generated g = generate({});
  MaskOptions mo;
  mo.box = PixelBox{110, 25, 290, 245};
  const PhotoSegmentation r = segment(g, mo);
  EXPECT_GE(mask_iou(r.mask, g.tree), 0.8);
  EXPECT_EQ(r.confidence, 1.0);
}

TEST(MaskSegment, Deterministic) {
  Scene grey, edge;
  grey.sky = Scene::Sky::GreyClouds;
  grey.forest_line = true;
  edge.edge_tree = true;  // GrabCut decides much here: its start matters
  for (const Scene& sc : {grey, edge}) {
    const Generated g = generate(sc);
    const PhotoSegmentation a = segment(g);
    // GrabCut's k-means draws from OpenCV's global RNG: what ran before must not change the mask.
    cv::theRNG() = cv::RNG(987654321);
    const PhotoSegmentation b = segment(g);
    EXPECT_EQ(a.mask.pixels, b.mask.pixels);
    EXPECT_EQ(a.confidence, b.confidence);
  }
}

TEST(MaskSegment, NoSkyGivesAnErrorThatSaysWhatToDo) {
  cv::Mat noise(240, 320, CV_8UC3);
  cv::RNG(7).fill(noise, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(255));
  RgbImage p;
  p.width = noise.cols;
  p.height = noise.rows;
  p.pixels.assign(noise.datastart, noise.dataend);
  std::vector<std::string> w;
  try {
    segment_photo_scored(p, "noise.png", {}, w);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("--box"), std::string::npos) << what;
    EXPECT_NE(what.find("treerecon view"), std::string::npos) << what;
  }
}

// The flags: parse errors name the flag (exit 1); a good --box and the confidence in the report.
TEST(MaskSegment, BoxAndPickFlags) {
  const auto dir = test::temp_dir();
  const Generated g = generate({});
  cv::Mat img(g.photo.height, g.photo.width, CV_8UC3, const_cast<std::uint8_t*>(g.photo.pixels.data()));
  cv::Mat bgr;
  cv::cvtColor(img, bgr, cv::COLOR_RGB2BGR);
  const std::string photo = (dir / "photo.png").string();
  cv::imwrite(photo, bgr);
  const std::string out = (dir / "v.json").string();
  for (const char* bad_c : {"--box 1,2,3", "--box a,b,c,d", "--pick 5", "--pick 1,2,3", "--pick -1,4"}) {
    const std::string bad = bad_c;
    const auto r = test::run_cli("volume " + photo + " -o " + out + " --quiet " + bad);
    EXPECT_EQ(r.exit_code, 1) << bad;
    const std::string flag = bad.substr(0, bad.find(' '));
    EXPECT_NE(r.err.find("error: " + flag + ": "), std::string::npos) << bad << ": " << r.err;
  }
  const auto both = test::run_cli("volume " + photo + " -o " + out + " --quiet --box 110,25,290,245 --pick 200,100");
  EXPECT_EQ(both.exit_code, 1);
  const std::string report = (dir / "r.json").string(), mask = (dir / "m.png").string();
  const auto ok = test::run_cli("image " + photo + " -o " + (dir / "t.glb").string() + " --quiet --box 110,25,290,245 --mask-out " +
                                mask + " --report " + report);
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_TRUE(std::filesystem::exists(mask));
  const auto pick = test::run_cli("volume " + photo + " -o " + out + " --quiet --pick 200,100 --report " + report);
  ASSERT_EQ(pick.exit_code, 0) << pick.err;
  std::ifstream in(report);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"confidence\""), std::string::npos) << text;
}

// A real photo (shared data) where sky seen between the crown and a neighbour cut by the frame was
// taken as crown (IoU 0.848 against the reference before the sky pockets were made background).
TEST(MaskSegment, SharedPhotoSkyBetweenCrownsIsBackground) {
  const std::string photo = test::shared_data("photos/urbanstreet_styphnolobium.png");
  const std::string ref = test::shared_data("photos/masks/urbanstreet_styphnolobium.png");
  TREERECON_REQUIRE_SHARED(photo);
  TREERECON_REQUIRE_SHARED(ref);
  const MaskResult r = extract_mask(photo);
  const cv::Mat m = cv::imread(ref, cv::IMREAD_GRAYSCALE);
  ASSERT_EQ(m.cols, r.mask.width);
  ASSERT_EQ(m.rows, r.mask.height);
  EXPECT_GE(mask_iou(r.mask, to_mask(m > 127)), 0.87);
}

// The real photos with reference masks (shared data): every one gives a mask or one clear error.
TEST(MaskSegment, SharedPhotosGiveAMaskOrAClearError) {
  const std::string dir = test::shared_data("photos");
  TREERECON_REQUIRE_SHARED(dir);
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    try {
      MaskOptions mo;
      mo.work_size = 320;
      const MaskResult r = extract_mask(e.path().string(), mo);
      EXPECT_GE(r.confidence, 0.0);
      EXPECT_LE(r.confidence, 1.0);
      EXPECT_GT(r.mask.count(), 0u) << e.path();
    } catch (const InputError& err) {
      const std::string what = err.what();
      EXPECT_NE(what.find("--box"), std::string::npos) << e.path() << ": " << what;
    }
  }
}

}  // namespace
}  // namespace treerecon

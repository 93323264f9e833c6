// GrabCut from a box and refinement with strokes, on synthetic photos with a known tree.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "treerecon/core/error.h"
#include "treerecon/image/grabcut.h"

namespace treerecon {
namespace {

// A green crown and a brown trunk on a noisy sky-to-grass background; `truth` is the tree.
RgbImage photo_with_tree(Mask& truth) {
  const int W = 320, H = 240;
  cv::Mat img(H, W, CV_8UC3);
  cv::Mat noise(H, W, CV_8UC3);
  cv::randn(noise, cv::Scalar(0, 0, 0), cv::Scalar(6, 6, 6));
  for (int y = 0; y < H; ++y) img.row(y).setTo(y < 190 ? cv::Scalar(150, 185, 230) : cv::Scalar(110, 150, 70));
  cv::Mat t(H, W, CV_8U, cv::Scalar(0));
  cv::ellipse(t, cv::Point(160, 90), cv::Size(70, 55), 0, 0, 360, 255, -1);
  cv::rectangle(t, cv::Rect(152, 140, 16, 60), 255, -1);
  img.setTo(cv::Scalar(40, 110, 35), t);
  cv::Mat trunk(H, W, CV_8U, cv::Scalar(0));
  cv::rectangle(trunk, cv::Rect(152, 140, 16, 60), 255, -1);
  img.setTo(cv::Scalar(95, 70, 50), trunk);
  img += noise;
  RgbImage out;
  out.width = W;
  out.height = H;
  out.pixels.assign(img.datastart, img.dataend);
  truth = Mask(W, H);
  std::copy(t.datastart, t.dataend, truth.pixels.begin());
  return out;
}

TEST(GrabCut, BoxAroundTheTreeFindsIt) {
  Mask truth;
  const RgbImage photo = photo_with_tree(truth);
  const Mask m = mask_from_box(photo, PixelBox{80, 25, 240, 205}, "photo");
  EXPECT_GT(mask_iou(m, truth), 0.9);
}

TEST(GrabCut, StrokesAddAndRemove) {
  Mask truth;
  const RgbImage photo = photo_with_tree(truth);
  // A start that misses the trunk and spills into the sky on the left.
  Mask start(photo.width, photo.height);
  for (int y = 30; y < 150; ++y)
    for (int x = 40; x < 232; ++x) start.set(x, y, true);
  Mask add(photo.width, photo.height), remove(photo.width, photo.height);
  for (int y = 150; y < 195; ++y) add.set(160, y, true);      // a stroke down the trunk
  for (int y = 40; y < 140; ++y) remove.set(50, y, true);     // a stroke through the sky
  const Mask r = refine_mask(photo, start, add, remove, "photo");
  EXPECT_GT(mask_iou(r, truth), 0.85);
  EXPECT_TRUE(r.at(160, 180));  // the trunk is in
  EXPECT_FALSE(r.at(50, 90));   // the sky stroke is out
}

TEST(GrabCut, BadBoxesAndSizesAreInputErrors) {
  Mask truth;
  const RgbImage photo = photo_with_tree(truth);
  EXPECT_THROW(mask_from_box(photo, PixelBox{400, 10, 500, 50}, "photo"), InputError);
  EXPECT_THROW(mask_from_box(photo, PixelBox{10, 10, 14, 300}, "photo"), InputError);
  EXPECT_THROW(refine_mask(photo, Mask(10, 10), Mask(), Mask(), "photo"), InputError);
  const PixelBox b = parse_pixel_box("30, 40,10,20");
  EXPECT_EQ(b.x0, 10);
  EXPECT_EQ(b.y0, 20);
  EXPECT_EQ(b.x1, 30);
  EXPECT_EQ(b.y1, 40);
  EXPECT_THROW(parse_pixel_box("1,2,3"), InputError);
  EXPECT_THROW(parse_pixel_box("1,2,3,4,5"), InputError);
  EXPECT_THROW(parse_pixel_box("a,b,c,d"), InputError);
}

}  // namespace
}  // namespace treerecon

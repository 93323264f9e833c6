// Decoding photos: EXIF orientation turns phone photos upright, as every viewer shows them.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "test_util.h"
#include "treerecon/image/image.h"

namespace treerecon {
namespace {

// A 64 x 32 JPEG (stored sideways) whose left quarter is red and the rest blue, with an EXIF
// APP1 segment carrying `orientation` in the given byte order.
std::vector<std::uint8_t> sideways_jpeg(int orientation, bool little) {
  cv::Mat bgr(32, 64, CV_8UC3, cv::Scalar(255, 0, 0));
  bgr(cv::Rect(0, 0, 16, 32)).setTo(cv::Scalar(0, 0, 255));
  std::vector<std::uint8_t> jpeg;
  cv::imencode(".jpg", bgr, jpeg);
  const auto o = static_cast<std::uint8_t>(orientation);
  const std::vector<std::uint8_t> tiff =
      little ? std::vector<std::uint8_t>{'I', 'I', 42, 0, 8, 0, 0, 0, 1, 0, 0x12, 0x01, 3, 0, 1, 0, 0, 0, o, 0, 0, 0, 0, 0, 0, 0}
             : std::vector<std::uint8_t>{'M', 'M', 0, 42, 0, 0, 0, 8, 0, 1, 0x01, 0x12, 0, 3, 0, 0, 0, 1, 0, o, 0, 0, 0, 0, 0, 0};
  std::vector<std::uint8_t> app1 = {0xff, 0xe1, 0, 0, 'E', 'x', 'i', 'f', 0, 0};
  app1.insert(app1.end(), tiff.begin(), tiff.end());
  app1[2] = static_cast<std::uint8_t>((app1.size() - 2) >> 8);
  app1[3] = static_cast<std::uint8_t>((app1.size() - 2) & 0xff);
  std::vector<std::uint8_t> out(jpeg.begin(), jpeg.begin() + 2);
  out.insert(out.end(), app1.begin(), app1.end());
  out.insert(out.end(), jpeg.begin() + 2, jpeg.end());
  return out;
}

bool red_at(const RgbImage& im, int x, int y) {
  const std::uint8_t* p = &im.pixels[(static_cast<std::size_t>(y) * static_cast<std::size_t>(im.width) + static_cast<std::size_t>(x)) * 3];
  return p[0] > 150 && p[2] < 100;
}

TEST(ImageIo, ExifOrientationTurnsThePhotoUpright) {
  const auto dir = test::temp_dir();
  struct Case {
    int orientation;
    int width, height;
    int red_x, red_y;  // a pixel inside the red quarter after turning
  };
  // Stored: red = columns 0..15 of 64 x 32. 6 (turn clockwise): red on top; 8: red at the bottom;
  // 3 (half turn): red on the right; 1: unchanged.
  for (const Case c : {Case{1, 64, 32, 4, 16}, Case{3, 64, 32, 60, 16}, Case{6, 32, 64, 16, 4}, Case{8, 32, 64, 16, 60}}) {
    for (const bool little : {true, false}) {
      const auto path = (dir / ("o" + std::to_string(c.orientation) + (little ? "ii" : "mm") + ".jpg")).string();
      const auto bytes = sideways_jpeg(c.orientation, little);
      std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
      EXPECT_EQ(exif_orientation(bytes), c.orientation);
      const LoadedImage img = load_image(path);
      EXPECT_EQ(img.orientation, c.orientation);
      ASSERT_EQ(img.rgb.width, c.width) << c.orientation;
      ASSERT_EQ(img.rgb.height, c.height) << c.orientation;
      EXPECT_TRUE(red_at(img.rgb, c.red_x, c.red_y)) << "orientation " << c.orientation;
      EXPECT_FALSE(red_at(img.rgb, c.width - 1 - c.red_x, c.height - 1 - c.red_y)) << "orientation " << c.orientation;
    }
  }
  // Garbage after the APP1 marker: no orientation, no crash.
  std::vector<std::uint8_t> junk = {0xff, 0xd8, 0xff, 0xe1, 0x00, 0x10, 'E', 'x', 'i', 'f', 0, 0, 'X', 'X'};
  EXPECT_EQ(exif_orientation(junk), 1);
}

}  // namespace
}  // namespace treerecon

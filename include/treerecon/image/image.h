#pragma once
// Plain image types for the single-view pipeline, free of OpenCV so later modules do not pull
// it in. Rows are stored top to bottom, row 0 is the top of the photo.
#include <cstdint>
#include <string>
#include <vector>

namespace treerecon {

// Interleaved 8-bit RGB.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  // 3 * width * height

  bool empty() const noexcept { return width <= 0 || height <= 0; }
};

// A binary mask: 255 = tree (foreground), 0 = background.
struct Mask {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  // width * height, each 0 or 255

  Mask() = default;
  Mask(int w, int h) : width(w), height(h), pixels(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), 0) {}
  bool empty() const noexcept { return width <= 0 || height <= 0; }
  bool at(int x, int y) const {
    return pixels[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)] != 0;
  }
  void set(int x, int y, bool on) {
    pixels[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)] = on ? 255 : 0;
  }
  std::size_t count() const;
};

// Intersection over union of two masks of the same size (1 when both are empty).
double mask_iou(const Mask& a, const Mask& b);

// What was read from an image file.
struct LoadedImage {
  RgbImage rgb;            // colour converted to 8-bit RGB (16-bit scaled, grey expanded)
  int bit_depth = 8;       // 8 or 16 as stored
  int channels = 3;        // as stored: 1, 2 (grey+alpha), 3 or 4
  bool has_transparency = false;  // an alpha channel with at least one pixel below opaque
  Mask alpha;              // when has_transparency: alpha >= 50 % -> 255
  bool looks_like_mask = false;   // every pixel (near) black or white
  int orientation = 1;            // the JPEG's EXIF orientation (1-8), applied: pixels are upright
};

// The EXIF orientation tag (1-8) of a JPEG file's bytes; 1 when there is none or it is unreadable.
int exif_orientation(const std::vector<std::uint8_t>& jpeg_bytes);

// Reads PNG (8/16 bit), JPEG (baseline and progressive; turned upright by its EXIF orientation), BMP, TGA, GIF and PNM (stb_image). Throws IoError when the file
// cannot be read and InputError when it is not a decodable image (corrupt or truncated).
LoadedImage load_image(const std::string& path);

// PNG encoders (lossless); throw IoError on failure. Writes are atomic.
std::vector<std::uint8_t> encode_png(const RgbImage& image);
std::vector<std::uint8_t> encode_png(const Mask& mask);
void write_png(const std::string& path, const RgbImage& image);
void write_png(const std::string& path, const Mask& mask);

}  // namespace treerecon

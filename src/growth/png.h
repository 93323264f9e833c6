#pragma once
// PNG encode/decode for the growth module (stb, compiled static into png.cpp so other modules'
// stb copies cannot clash at link time).
#include <cstdint>
#include <vector>

namespace treerecon::detail {

// channels 1, 3 or 4; rows top to bottom.
std::vector<std::uint8_t> encode_png(const std::uint8_t* pixels, int width, int height, int channels);

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgba;  // width * height * 4
};
// Empty image if the bytes are not a decodable image.
Image decode_png_rgba(const std::vector<std::uint8_t>& png);

}  // namespace treerecon::detail

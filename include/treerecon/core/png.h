#pragma once
// PNG encode/decode (stb_image_write / stb_image, compiled once, static, in core: the growth,
// mesh and image modules share it instead of each carrying its own copy of the encoder).
#include <cstdint>
#include <vector>

namespace treerecon::png {

// channels 1, 3 or 4; rows top to bottom. Empty if stb cannot encode (it never fails on valid
// arguments).
std::vector<std::uint8_t> encode(const std::uint8_t* pixels, int width, int height, int channels);

struct Rgba {
  int width = 0, height = 0;
  std::vector<std::uint8_t> pixels;  // width * height * 4
};
// Empty image if the bytes are not a decodable PNG.
Rgba decode_rgba(const std::vector<std::uint8_t>& bytes);

}  // namespace treerecon::png

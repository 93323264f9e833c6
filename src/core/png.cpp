#include "treerecon/core/png.h"

#include <cstring>

// stb comes from /usr/include (a system header), so its own warnings stay out of our build.
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb/stb_image_write.h>
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#include <stb/stb_image.h>

namespace treerecon::png {

namespace {
void append(void* context, void* data, int size) {
  auto* out = static_cast<std::vector<std::uint8_t>*>(context);
  const auto* bytes = static_cast<const std::uint8_t*>(data);
  out->insert(out->end(), bytes, bytes + size);
}
}  // namespace

std::vector<std::uint8_t> encode(const std::uint8_t* pixels, int width, int height, int channels) {
  std::vector<std::uint8_t> out;
  stbi_write_png_to_func(append, &out, width, height, channels, pixels, width * channels);
  return out;
}

Rgba decode_rgba(const std::vector<std::uint8_t>& png) {
  Rgba img;
  if (png.empty()) return img;
  int w = 0, h = 0, c = 0;
  unsigned char* data = stbi_load_from_memory(png.data(), static_cast<int>(png.size()), &w, &h, &c, 4);
  if (!data) return img;
  img.width = w;
  img.height = h;
  img.pixels.assign(data, data + static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4);
  stbi_image_free(data);
  return img;
}

}  // namespace treerecon::png

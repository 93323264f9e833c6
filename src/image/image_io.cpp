// Image files through stb_image (compiled static here; PNG writing is core/png.h). OpenCV's imgcodecs
// did this before, but it links 120+ shared libraries (GDAL, HDF5, OpenEXR...) into every
// treerecon command: 53 MB peak RSS for `treerecon --help`, against 18 MB without it.
#include <algorithm>
#include <cstring>
#include <memory>

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_NO_HDR
#define STBI_NO_LINEAR
#include <stb/stb_image.h>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/core/png.h"
#include "treerecon/image/image.h"

namespace treerecon {

std::size_t Mask::count() const {
  return static_cast<std::size_t>(std::count_if(pixels.begin(), pixels.end(), [](std::uint8_t v) { return v != 0; }));
}

double mask_iou(const Mask& a, const Mask& b) {
  if (a.width != b.width || a.height != b.height) throw InternalError("mask_iou", "masks differ in size");
  std::size_t inter = 0, uni = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    const bool x = a.pixels[i] != 0, y = b.pixels[i] != 0;
    inter += (x && y) ? 1 : 0;
    uni += (x || y) ? 1 : 0;
  }
  return uni == 0 ? 1.0 : static_cast<double>(inter) / static_cast<double>(uni);
}

namespace {

std::uint32_t big_endian(const std::uint8_t* p, int bytes) {
  std::uint32_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  return v;
}

// Turns interleaved pixels upright by an EXIF orientation (TIFF 6.0 / Exif 2.3 tag 0x0112):
// for each display pixel, the stored pixel it shows.
std::vector<std::uint8_t> orient(const std::vector<std::uint8_t>& px, int& width, int& height, int channels, int o) {
  const int W = width, H = height;
  const bool swap = o >= 5;
  const int dw = swap ? H : W, dh = swap ? W : H;
  std::vector<std::uint8_t> out(px.size());
  const auto c = static_cast<std::size_t>(channels);
  for (int dy = 0; dy < dh; ++dy)
    for (int dx = 0; dx < dw; ++dx) {
      int sx = dx, sy = dy;
      switch (o) {
        case 2: sx = W - 1 - dx; break;
        case 3: sx = W - 1 - dx; sy = H - 1 - dy; break;
        case 4: sy = H - 1 - dy; break;
        case 5: sx = dy; sy = dx; break;
        case 6: sx = dy; sy = H - 1 - dx; break;
        case 7: sx = W - 1 - dy; sy = H - 1 - dx; break;
        case 8: sx = W - 1 - dy; sy = dx; break;
        default: break;
      }
      const std::size_t from = (static_cast<std::size_t>(sy) * static_cast<std::size_t>(W) + static_cast<std::size_t>(sx)) * c;
      const std::size_t to = (static_cast<std::size_t>(dy) * static_cast<std::size_t>(dw) + static_cast<std::size_t>(dx)) * c;
      std::memcpy(&out[to], &px[from], c);
    }
  width = dw;
  height = dh;
  return out;
}

}  // namespace

int exif_orientation(const std::vector<std::uint8_t>& b) {
  if (b.size() < 4 || b[0] != 0xff || b[1] != 0xd8) return 1;
  for (std::size_t i = 2; i + 4 <= b.size();) {
    if (b[i] != 0xff) return 1;
    const std::uint8_t marker = b[i + 1];
    if (marker == 0xda || marker == 0xd9) return 1;  // image data: no more headers
    const std::size_t length = big_endian(b.data() + i + 2, 2);
    if (length < 2 || i + 2 + length > b.size()) return 1;
    const std::uint8_t* seg = b.data() + i + 4;
    const std::size_t n = length - 2;
    if (marker == 0xe1 && n >= 14 && std::memcmp(seg, "Exif\0\0", 6) == 0) {
      const std::uint8_t* t = seg + 6;
      const std::size_t tn = n - 6;
      const bool little = t[0] == 'I' && t[1] == 'I';
      if (!little && !(t[0] == 'M' && t[1] == 'M')) return 1;
      auto u16 = [&](std::size_t at) -> std::uint32_t {
        return little ? t[at] | (t[at + 1] << 8) : (t[at] << 8) | t[at + 1];
      };
      auto u32 = [&](std::size_t at) -> std::uint32_t {
        return little ? u16(at) | (u16(at + 2) << 16) : (u16(at) << 16) | u16(at + 2);
      };
      const std::size_t ifd = u32(4);
      if (ifd + 2 > tn) return 1;
      const std::size_t entries = u16(ifd);
      for (std::size_t e = 0; e < entries && ifd + 2 + 12 * (e + 1) <= tn; ++e) {
        const std::size_t at = ifd + 2 + 12 * e;
        if (u16(at) == 0x0112) {
          const std::uint32_t v = u16(at + 8);
          return v >= 1 && v <= 8 ? static_cast<int>(v) : 1;
        }
      }
      return 1;
    }
    i += 2 + length;
  }
  return 1;
}

LoadedImage load_image(const std::string& path) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  if (bytes.empty()) throw InputError(path, "empty file, not an image");
  // libjpeg decodes truncated files with a grey tail and only warns: check the end marker.
  const bool jpeg = bytes.size() >= 3 && bytes[0] == 0xFF && bytes[1] == 0xD8 && bytes[2] == 0xFF;
  if (jpeg) {
    std::size_t end = bytes.size();
    while (end > 2 && bytes[end - 1] == 0) --end;  // tolerate zero padding
    if (end < 2 || bytes[end - 2] != 0xFF || bytes[end - 1] != 0xD9)
      throw InputError(path, "truncated JPEG (no end-of-image marker)");
  }
  if (bytes.size() > static_cast<std::size_t>(INT32_MAX)) throw InputError(path, "image file larger than 2 GiB");
  const auto* data = bytes.data();
  const int size = static_cast<int>(bytes.size());
  int width = 0, height = 0, channels = 0;
  // Size first, so a forged header cannot make us allocate gigabytes.
  if (!stbi_info_from_memory(data, size, &width, &height, &channels))
    throw InputError(path, "not a decodable image (corrupt, truncated or unsupported format: PNG, JPEG, BMP, TGA, GIF, PNM)");
  if (width < 1 || height < 1) throw InputError(path, "not a 2D image");
  if (width > 20000 || height > 20000) throw InputError(path, "image larger than 20000 pixels on a side");

  LoadedImage out;
  out.channels = channels;
  const bool sixteen = stbi_is_16_bit_from_memory(data, size) != 0;
  out.bit_depth = sixteen ? 16 : 8;
  std::vector<std::uint8_t> pixels(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) *
                                   static_cast<std::size_t>(channels));
  int w = 0, h = 0, c = 0;
  if (sixteen) {
    std::unique_ptr<stbi_us, void (*)(void*)> p(stbi_load_16_from_memory(data, size, &w, &h, &c, 0), stbi_image_free);
    if (!p || w != width || h != height || c != channels)
      throw InputError(path, std::string("cannot decode the image: ") + stbi_failure_reason());
    for (std::size_t k = 0; k < pixels.size(); ++k) pixels[k] = static_cast<std::uint8_t>((p.get()[k] + 128u) / 257u);
  } else {
    std::unique_ptr<stbi_uc, void (*)(void*)> p(stbi_load_from_memory(data, size, &w, &h, &c, 0), stbi_image_free);
    if (!p || w != width || h != height || c != channels)
      throw InputError(path, std::string("cannot decode the image: ") + stbi_failure_reason());
    std::memcpy(pixels.data(), p.get(), pixels.size());
  }
  // Phones store photos sideways with an EXIF tag; every viewer (and the browser) shows them
  // upright, so the tree is found, and masks are drawn, in that upright frame.
  if (jpeg) {
    out.orientation = exif_orientation(bytes);
    if (out.orientation != 1) pixels = orient(pixels, width, height, channels, out.orientation);
  }
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  out.rgb.width = width;
  out.rgb.height = height;
  out.rgb.pixels.resize(n * 3);
  const bool has_alpha = channels == 2 || channels == 4;
  const int colour = channels >= 3 ? 3 : 1;
  bool transparent = false;
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint8_t* px = &pixels[k * static_cast<std::size_t>(channels)];
    for (int ch = 0; ch < 3; ++ch) out.rgb.pixels[k * 3 + static_cast<std::size_t>(ch)] = px[colour == 3 ? ch : 0];
    if (has_alpha && px[channels - 1] < 255) transparent = true;
  }
  if (transparent) {
    out.has_transparency = true;
    out.alpha = Mask(width, height);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x)
        out.alpha.set(x, y,
                      pixels[(static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)) *
                                 static_cast<std::size_t>(channels) +
                             static_cast<std::size_t>(channels - 1)] >= 128);
  }
  // Mask autodetection: every pixel grey and within 16 levels of black or white.
  bool bw = true;
  for (std::size_t i = 0; i + 2 < out.rgb.pixels.size() && bw; i += 3) {
    const int r = out.rgb.pixels[i], g = out.rgb.pixels[i + 1], b = out.rgb.pixels[i + 2];
    if (std::max({std::abs(r - g), std::abs(g - b), std::abs(r - b)}) > 16) bw = false;
    if (r > 16 && r < 239) bw = false;
  }
  out.looks_like_mask = bw;
  return out;
}

namespace {
std::vector<std::uint8_t> encode(const std::uint8_t* pixels, int width, int height, int channels) {
  std::vector<std::uint8_t> buf = png::encode(pixels, width, height, channels);
  if (buf.empty()) throw IoError("png", "cannot encode PNG");
  return buf;
}
void write_bytes(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  write_file_atomically(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  });
}
}  // namespace

std::vector<std::uint8_t> encode_png(const RgbImage& image) {
  if (image.empty()) throw InternalError("png", "empty image");
  return encode(image.pixels.data(), image.width, image.height, 3);
}

std::vector<std::uint8_t> encode_png(const Mask& mask) {
  if (mask.empty()) throw InternalError("png", "empty mask");
  // Masks hold 0/1 or 0/255; write 0/255 so the PNG is black and white.
  std::vector<std::uint8_t> bw(mask.pixels.size());
  for (std::size_t k = 0; k < bw.size(); ++k) bw[k] = mask.pixels[k] ? 255 : 0;
  return encode(bw.data(), mask.width, mask.height, 1);
}

void write_png(const std::string& path, const RgbImage& image) { write_bytes(path, encode_png(image)); }
void write_png(const std::string& path, const Mask& mask) { write_bytes(path, encode_png(mask)); }

}  // namespace treerecon

#pragma once
// Builds LAS files in memory for tests and benchmarks (there is no LAS writer in treerecon).
// Header and record layout from the ASPRS LAS 1.4 R15 specification.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

namespace treerecon::test {

struct LasPoint {
  double x = 0, y = 0, z = 0;
  std::uint16_t intensity = 0;
  std::uint16_t r = 0, g = 0, b = 0;
};

struct LasSpec {
  int minor = 2;     // LAS 1.minor
  int format = 0;    // point data record format 0-10
  double scale = 0.001;
  double offset[3] = {0, 0, 0};
  int extra_bytes = 0;  // appended to every record (record length > standard)
  int vlr_bytes = 0;    // gap between header and points (stands in for VLRs)
};

inline std::vector<std::uint8_t> make_las(const LasSpec& spec, const std::vector<LasPoint>& points) {
  static constexpr int kSize[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};
  static constexpr int kRgb[11] = {-1, -1, 20, 28, -1, 28, -1, 30, 30, -1, 30};
  const std::size_t header = spec.minor >= 4 ? 375 : spec.minor == 3 ? 235 : 227;
  const std::size_t rec = static_cast<std::size_t>(kSize[spec.format] + spec.extra_bytes);
  const std::size_t offset = header + static_cast<std::size_t>(spec.vlr_bytes);
  std::vector<std::uint8_t> out(offset + rec * points.size(), 0);
  auto put = [&out](std::size_t at, auto v) { std::memcpy(out.data() + at, &v, sizeof(v)); };
  std::memcpy(out.data(), "LASF", 4);
  out[24] = 1;
  out[25] = static_cast<std::uint8_t>(spec.minor);
  put(94, static_cast<std::uint16_t>(header));
  put(96, static_cast<std::uint32_t>(offset));
  out[104] = static_cast<std::uint8_t>(spec.format);
  put(105, static_cast<std::uint16_t>(rec));
  put(107, static_cast<std::uint32_t>(spec.format >= 6 ? 0 : points.size()));
  for (int k = 0; k < 3; ++k) {
    put(131 + 8 * static_cast<std::size_t>(k), spec.scale);
    put(155 + 8 * static_cast<std::size_t>(k), spec.offset[k]);
  }
  if (spec.minor >= 4) put(247, static_cast<std::uint64_t>(points.size()));
  for (std::size_t i = 0; i < points.size(); ++i) {
    const std::size_t at = offset + i * rec;
    const LasPoint& p = points[i];
    put(at + 0, static_cast<std::int32_t>(std::llround((p.x - spec.offset[0]) / spec.scale)));
    put(at + 4, static_cast<std::int32_t>(std::llround((p.y - spec.offset[1]) / spec.scale)));
    put(at + 8, static_cast<std::int32_t>(std::llround((p.z - spec.offset[2]) / spec.scale)));
    put(at + 12, p.intensity);
    if (kRgb[spec.format] >= 0) {
      const std::size_t c = at + static_cast<std::size_t>(kRgb[spec.format]);
      put(c, p.r);
      put(c + 2, p.g);
      put(c + 4, p.b);
    }
  }
  return out;
}

}  // namespace treerecon::test

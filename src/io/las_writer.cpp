#include "treerecon/io/las_writer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon {

namespace {
template <class T>
void put(std::vector<char>& buf, std::size_t at, T value) {
  std::memcpy(buf.data() + at, &value, sizeof(T));  // LAS is little endian, as is x86_64
}
}  // namespace

void write_las_point_cloud(const std::string& path, const PointCloud& cloud) {
  const std::size_t n = cloud.size();
  if (n > std::numeric_limits<std::uint32_t>::max()) {
    throw InputError(path, "more than 4294967295 points do not fit in LAS 1.2");
  }
  cloud.validate(path);
  const bool rgb = cloud.has_colors();
  const std::uint8_t format = rgb ? 2 : 0;
  const std::uint16_t record = rgb ? 26 : 20;
  constexpr std::uint16_t kHeader = 227;

  // Relative positions are exact in units of the scale from the origin (the offset).
  const Aabb3f box = cloud.bounds();
  double extent = 0;
  for (int a = 0; a < 3; ++a) {
    extent = std::max({extent, std::abs(static_cast<double>(box.min()[a])), std::abs(static_cast<double>(box.max()[a]))});
  }
  double scale = 1e-4;
  while (n > 0 && extent / scale > 2.0e9) scale *= 10;
  const Eigen::Vector3d offset = cloud.origin();

  std::vector<char> header(kHeader, 0);
  std::memcpy(header.data(), "LASF", 4);
  header[24] = 1;
  header[25] = 2;
  const char system[] = "OTHER";
  std::memcpy(header.data() + 26, system, sizeof(system) - 1);
  const std::string software = std::string("treerecon ") + TREERECON_VERSION;
  std::memcpy(header.data() + 58, software.data(), std::min<std::size_t>(31, software.size()));
  put<std::uint16_t>(header, 94, kHeader);
  put<std::uint32_t>(header, 96, kHeader);
  put<std::uint32_t>(header, 100, 0);
  put<std::uint8_t>(header, 104, format);
  put<std::uint16_t>(header, 105, record);
  put<std::uint32_t>(header, 107, static_cast<std::uint32_t>(n));
  put<std::uint32_t>(header, 111, static_cast<std::uint32_t>(n));  // all first returns
  for (int a = 0; a < 3; ++a) {
    put<double>(header, 131 + 8 * static_cast<std::size_t>(a), scale);
    put<double>(header, 155 + 8 * static_cast<std::size_t>(a), offset[a]);
  }

  std::vector<char> points(n * record, 0);
  std::array<std::int32_t, 3> lo{std::numeric_limits<std::int32_t>::max(), std::numeric_limits<std::int32_t>::max(),
                                 std::numeric_limits<std::int32_t>::max()};
  std::array<std::int32_t, 3> hi{std::numeric_limits<std::int32_t>::min(), std::numeric_limits<std::int32_t>::min(),
                                 std::numeric_limits<std::int32_t>::min()};
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t at = i * record;
    for (int a = 0; a < 3; ++a) {
      const auto q = static_cast<std::int32_t>(std::llround(static_cast<double>(cloud.positions()[i][a]) / scale));
      lo[static_cast<std::size_t>(a)] = std::min(lo[static_cast<std::size_t>(a)], q);
      hi[static_cast<std::size_t>(a)] = std::max(hi[static_cast<std::size_t>(a)], q);
      put<std::int32_t>(points, at + 4 * static_cast<std::size_t>(a), q);
    }
    if (cloud.has_intensity()) {
      const float v = cloud.intensity()[i];
      const auto iv = std::isfinite(v) ? static_cast<std::uint16_t>(std::clamp(std::lround(v), 0L, 65535L)) : std::uint16_t{0};
      put<std::uint16_t>(points, at + 12, iv);
    }
    points[at + 14] = static_cast<char>(1 | (1 << 3));  // return 1 of 1
    if (rgb) {
      for (std::size_t c = 0; c < 3; ++c) put<std::uint16_t>(points, at + 20 + 2 * c, static_cast<std::uint16_t>(cloud.colors()[i][c] * 257));
    }
  }
  // Bounds (max x, min x, max y, min y, max z, min z) of the stored coordinates.
  for (int a = 0; a < 3; ++a) {
    const std::size_t ua = static_cast<std::size_t>(a);
    const double mx = n ? hi[ua] * scale + offset[a] : 0.0;
    const double mn = n ? lo[ua] * scale + offset[a] : 0.0;
    put<double>(header, 179 + 16 * ua, mx);
    put<double>(header, 187 + 16 * ua, mn);
  }
  write_file_atomically(path, [&](std::ostream& out) {
    out.write(header.data(), static_cast<std::streamsize>(header.size()));
    out.write(points.data(), static_cast<std::streamsize>(points.size()));
  });
}

}  // namespace treerecon

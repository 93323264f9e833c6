// TEMPORARY (branch `clean` only): a minimal read_point_cloud / write_point_cloud so the
// `clean` command builds and is tested before the io branch is merged. DELETE THIS FILE at
// merge; the real io module replaces it (and must dispatch .las output to
// write_las_point_cloud from treerecon/io/las_writer.h).
// Reads .xyz/.txt (x y z per line, extra columns ignored, NaN kept for the caller to drop)
// and .las (coordinates only); writes .xyz and .las.
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/las_writer.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {

PointCloud read_xyz_point_cloud(const std::string& path) {
  require_readable_file(path);
  std::ifstream in(path);
  if (!in) throw IoError(path, "cannot open");
  PointCloud cloud;
  std::string line;
  std::size_t line_no = 0;
  bool origin_set = false;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    for (char& ch : line) {
      if (ch == ',' || ch == '\t' || ch == '\r') ch = ' ';
    }
    double v[3];
    const char* s = line.c_str();
    int got = 0;
    for (; got < 3; ++got) {
      char* end = nullptr;
      v[got] = std::strtod(s, &end);
      if (end == s) break;
      s = end;
    }
    if (got == 0 && line_no == 1) continue;  // header line
    if (got < 3) {
      if (line.find_first_not_of(' ') == std::string::npos) continue;
      throw InputError(path, "line " + std::to_string(line_no) + ": expected x y z");
    }
    const Eigen::Vector3d p(v[0], v[1], v[2]);
    if (!origin_set && p.allFinite()) {
      Eigen::Vector3d o(std::floor(p.x()), std::floor(p.y()), std::floor(p.z()));
      cloud.set_origin(o);
      origin_set = true;
    }
    cloud.add_world(p);
  }
  if (in.bad()) throw IoError(path, "read failed");
  return cloud;
}

PointCloud read_las_point_cloud(const std::string& path) {
  const std::vector<std::uint8_t> b = read_file_bytes(path);
  if (b.size() < 227 || std::memcmp(b.data(), "LASF", 4) != 0) throw InputError(path, "not a LAS file");
  auto get = [&](std::size_t at, auto value) {
    std::memcpy(&value, b.data() + at, sizeof(value));
    return value;
  };
  const auto minor = b[25];
  const auto offset_to_points = get(96, std::uint32_t{});
  const auto format = static_cast<std::uint8_t>(b[104] & 0x3f);
  if (b[104] & 0x80) throw InputError(path, "compressed LAS (.laz) is not supported; decompress with laszip");
  const auto record = get(105, std::uint16_t{});
  std::uint64_t count = get(107, std::uint32_t{});
  if (minor >= 4 && b.size() >= 255 && count == 0) count = get(247, std::uint64_t{});
  if (format > 10 || record < 12) throw InputError(path, "unsupported point format");
  if (offset_to_points + count * record > b.size()) throw InputError(path, "truncated point data");
  Eigen::Vector3d scale(get(131, double{}), get(139, double{}), get(147, double{}));
  Eigen::Vector3d off(get(155, double{}), get(163, double{}), get(171, double{}));
  PointCloud cloud;
  cloud.set_origin(off);
  cloud.reserve(count);
  for (std::uint64_t i = 0; i < count; ++i) {
    const std::size_t at = offset_to_points + i * record;
    const Eigen::Vector3d q(get(at, std::int32_t{}), get(at + 4, std::int32_t{}), get(at + 8, std::int32_t{}));
    cloud.positions().push_back(q.cwiseProduct(scale).cast<float>());
  }
  return cloud;
}

PointCloud read_ply_point_cloud(const std::string& path) {
  throw InputError(path, "PLY reading is not in this branch yet (placeholder io)");
}

PointCloud read_point_cloud(const std::string& path) {
  const std::string ext = file_extension(path);
  if (ext == "xyz" || ext == "txt" || ext == "asc" || ext == "csv") return read_xyz_point_cloud(path);
  if (ext == "las") return read_las_point_cloud(path);
  if (ext == "ply") return read_ply_point_cloud(path);
  throw InputError(path, "unknown point-cloud extension '." + ext + "'");
}

void write_point_cloud(const std::string& path, const PointCloud& cloud) {
  const std::string ext = file_extension(path);
  if (ext == "las") return write_las_point_cloud(path, cloud);
  if (ext != "xyz") throw InputError(path, "placeholder io writes .xyz and .las only");
  cloud.validate(path);
  write_file_atomically(path, [&](std::ostream& out) {
    char buf[160];
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const Eigen::Vector3d p = cloud.world(i);
      int len = std::snprintf(buf, sizeof(buf), "%.5f %.5f %.5f", p.x(), p.y(), p.z());
      if (cloud.has_normals()) {
        const auto& nr = cloud.normals()[i];
        len += std::snprintf(buf + len, sizeof(buf) - static_cast<std::size_t>(len), " %.6f %.6f %.6f", nr.x(), nr.y(), nr.z());
      }
      out.write(buf, len);
      out.put('\n');
    }
  });
}

}  // namespace treerecon

// XYZ text writer: "x y z" per line, plus r g b, nx ny nz and intensity columns when the cloud
// has them (then a "//X Y Z R G B Nx Ny Nz Intensity" header line names the columns, which
// CloudCompare and our reader understand). std::to_chars keeps it fast and exact: with a zero
// origin the float positions are written in shortest round-trip form; with a non-zero origin
// the world coordinates are written with 6 decimals (micrometres).
#include <charconv>

#include "io/formats.h"
#include "io/ply_format.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon::io {

namespace {

void write_xyz(const std::string& path, const PointCloud& cloud, char sep) {
  write_file_atomically(path, [&](std::ostream& out) {
    ply::BinaryWriter w(out);
    const bool extra = cloud.has_colors() || cloud.has_normals() || cloud.has_intensity();
    if (extra) {
      std::string h = "//X";
      auto col = [&](const char* name) { h += sep, h += name; };
      col("Y");
      col("Z");
      if (cloud.has_colors()) col("R"), col("G"), col("B");
      if (cloud.has_normals()) col("Nx"), col("Ny"), col("Nz");
      if (cloud.has_intensity()) col("Intensity");
      h += '\n';
      w.text(h);
    }
    const bool world = !cloud.origin().isZero();
    const auto& o = cloud.origin();
    std::string line;
    // Appends one number; 400 chars hold the fixed form of any double (1e308 takes ~316).
    auto put = [&line](auto v, auto... format) {
      char tmp[400];
      const auto r = std::to_chars(tmp, tmp + sizeof(tmp), v, format...);
      line.append(tmp, r.ptr);
    };
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      line.clear();
      const auto& q = cloud.positions()[i];
      for (int k = 0; k < 3; ++k) {
        if (k > 0) line += sep;
        if (world) {
          put(o[k] + static_cast<double>(q[k]), std::chars_format::fixed, 6);
        } else {
          put(q[k]);
        }
      }
      if (cloud.has_colors()) {
        for (auto c : cloud.colors()[i]) {
          line += sep;
          put(static_cast<unsigned>(c));
        }
      }
      if (cloud.has_normals()) {
        for (int k = 0; k < 3; ++k) {
          line += sep;
          put(cloud.normals()[i][k]);
        }
      }
      if (cloud.has_intensity()) {
        line += sep;
        put(cloud.intensity()[i]);
      }
      line += '\n';
      w.text(line);
    }
    w.flush();
  });
}

}  // namespace

void write_xyz_point_cloud(const std::string& path, const PointCloud& cloud) {
  write_xyz(path, cloud, file_extension(path) == "csv" ? ',' : ' ');
}

}  // namespace treerecon::io

#pragma once
// Point-cloud readers and writers. The format follows the file extension:
//   in:  .ply (ASCII, binary little/big endian, any property types), .xyz .txt .asc .csv
//        (space/tab/comma separated, optional header line, extra columns ignored),
//        .las (1.0-1.4, point formats 0-10, scale and offset applied), .laz (LASzip
//        compressed LAS, point formats 0-3 and 6-8; decoded in memory, chunks in parallel).
//   out: .ply (binary little endian), .xyz (ASCII x y z [nx ny nz]).
// Errors: IoError (cannot open/read/write), InputError (malformed; names the line or element).
#include <cstddef>
#include <string>

#include "treerecon/core/point_cloud.h"

namespace treerecon {

PointCloud read_point_cloud(const std::string& path);

// Reading options. By default a point with a NaN/inf coordinate (or normal) is an InputError
// naming the line or vertex; with drop_non_finite such points are skipped and counted.
struct ReadOptions {
  bool drop_non_finite = false;
};
struct ReadStats {
  std::size_t dropped_non_finite = 0;
};
PointCloud read_point_cloud(const std::string& path, const ReadOptions& options, ReadStats* stats = nullptr);
void write_point_cloud(const std::string& path, const PointCloud& cloud);

// Format-specific entry points (the dispatcher above calls these).
PointCloud read_ply_point_cloud(const std::string& path);
PointCloud read_xyz_point_cloud(const std::string& path);
PointCloud read_las_point_cloud(const std::string& path);

}  // namespace treerecon

#pragma once
// Point-cloud, mesh and skeleton parsers that work on bytes in memory, so the fuzz targets
// (fuzz/*_fuzz.cpp) and the file readers share one code path. `source` names the input in
// error messages. Internal to the io module.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "treerecon/core/mesh.h"
#include "treerecon/core/point_cloud.h"
#include "treerecon/core/skeleton.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon::io {

PointCloud parse_ply_point_cloud(const std::uint8_t* data, std::size_t size, const std::string& source,
                                 const ReadOptions& options = {}, ReadStats* stats = nullptr);
std::vector<Mesh> parse_ply_meshes(const std::uint8_t* data, std::size_t size, const std::string& source);
Skeleton parse_ply_skeleton(const std::uint8_t* data, std::size_t size, const std::string& source);
PointCloud parse_xyz_point_cloud(const std::uint8_t* data, std::size_t size, const std::string& source,
                                 const ReadOptions& options = {}, ReadStats* stats = nullptr);
PointCloud parse_las_point_cloud(const std::uint8_t* data, std::size_t size, const std::string& source,
                                 const ReadOptions& options = {}, ReadStats* stats = nullptr);

// Origin for data whose first point is `first`: zero when every coordinate is small
// (|c| <= 1e4), else `first` rounded to whole metres, so float offsets from it keep
// sub-millimetre precision over the extent of a tree or plot (float spacing at 1 km is 0.06 mm).
Eigen::Vector3d choose_origin(const Eigen::Vector3d& first);

}  // namespace treerecon::io

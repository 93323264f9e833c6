#pragma once
// A point cloud with one integer label per point (e.g. wood/leaf classes from
// cloud/wood_leaf.h), written as a binary little-endian PLY: the cloud's own properties (as
// write_point_cloud writes them) followed by `property uchar class`.
// Errors: InputError (path not .ply, classes.size() != cloud.size()), IoError (cannot write).
#include <cstdint>
#include <string>
#include <vector>

#include "treerecon/core/point_cloud.h"

namespace treerecon {

void write_classified_point_cloud(const std::string& path, const PointCloud& cloud,
                                  const std::vector<std::uint8_t>& classes);

}  // namespace treerecon

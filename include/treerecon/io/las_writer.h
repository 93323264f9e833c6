#pragma once
// LAS 1.2 writer (ASPRS LAS Specification 1.2, 2008): point data format 0, or 2 when the
// cloud has colours. Coordinates are stored as int32 with scale 0.0001 m (coarsened by
// factors of 10 if the extent needs it) and offset = the cloud's origin, so georeferenced
// clouds keep their coordinates. Intensity is clamped to 0..65535; colours are scaled
// 8 -> 16 bit (x 257). Every point is return 1 of 1, class 0. The creation date is left 0 so
// the same cloud always gives the same bytes. Written atomically.
#include <string>

#include "treerecon/core/point_cloud.h"

namespace treerecon {

// Throws InputError for non-finite coordinates or more than 2^32 - 1 points, IoError if the
// file cannot be written.
void write_las_point_cloud(const std::string& path, const PointCloud& cloud);

}  // namespace treerecon

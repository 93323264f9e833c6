#pragma once
// Clustered downsampling on a voxel grid (Pauly, Gross and Kobbelt 2002, "Efficient
// simplification of point-sampled surfaces", sec. 3.1 uniform incremental clustering by a
// regular grid): every occupied cell becomes one point.
#include <cstdint>

#include "treerecon/core/point_cloud.h"

namespace treerecon {

enum class VoxelMode : std::uint8_t {
  Average,  // mean of the cell's points; normals averaged and renormalised, colours averaged
  Closest,  // the input point closest to the cell centre (attributes copied: no new values)
};

// Cells are aligned to multiples of `size` in the cloud's relative frame (a cloud whose
// points sit on a grid of pitch `size`, offset by half a cell, keeps every point). Output
// order: by cell, lexicographic in (z, y, x), so the same input gives the same bytes.
// Throws InputError if size is not positive or the grid would need more than 2^21 cells
// along an axis.
PointCloud voxel_downsample(const PointCloud& cloud, double size, VoxelMode mode);

// Number of occupied cells at this size (no output cloud built).
std::size_t count_voxels(const PointCloud& cloud, double size);

// A voxel size for which about `target` cells are occupied: two secant steps on the
// surface-like law count ~ size^-2, starting from `spacing`. Returns 0 when the cloud
// already has at most `target` points.
double voxel_size_for_count(const PointCloud& cloud, double spacing, std::size_t target);

}  // namespace treerecon

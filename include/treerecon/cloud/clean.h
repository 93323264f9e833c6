#pragma once
// The whole preparation of a tree scan (`treerecon clean`): non-finite points, statistical
// and radius outliers, registration of a second scan, ground, small clusters, voxel
// downsampling, normals. Every parameter left unset is derived from the data (see
// docs/clean.md); the values used are written to the report.
#include <cstdint>
#include <optional>
#include <string>

#include "treerecon/cloud/downsample.h"
#include "treerecon/core/point_cloud.h"
#include "treerecon/core/progress.h"
#include "treerecon/core/report.h"

namespace treerecon {

struct CleanOptions {
  // Statistical outlier removal; k = 16, std ratio = 2.0 when unset. sor = false skips it.
  bool sor = true;
  std::optional<std::size_t> sor_k;
  std::optional<double> sor_std_ratio;
  // Radius outlier removal, off unless enabled; radius = 4 x spacing, min = 4 when unset.
  bool radius_outlier = false;
  std::optional<double> radius;
  std::optional<std::size_t> radius_min_neighbours;
  // Grid components (cell = cluster_link, default 6 x spacing) smaller than this are dropped;
  // unset = max(10, 0.01 % of the largest component); 0 disables.
  std::optional<std::size_t> min_cluster;
  std::optional<double> cluster_link;
  bool ground = true;  // ground "auto": removed only if a ground plane is detected
  // Voxel size; unset = none when at most voxel_above points remain, else a size giving
  // about voxel_target points; 0 disables.
  std::optional<double> voxel;
  VoxelMode voxel_mode = VoxelMode::Average;
  std::size_t voxel_above = 200000;
  std::size_t voxel_target = 150000;
  bool normals = false;
  double min_overlap = 0.10;  // a second scan overlapping less is refused
  std::uint64_t seed = 1;
};

struct CleanInput {
  PointCloud cloud;
  std::string name;  // file name, for errors
  std::size_t dropped_on_read = 0;  // non-finite points the reader already dropped (counted as such)
};

// Cleans `first` (and registers and merges `second` if given). Throws InputError naming the
// file for unusable input (too few points, all identical, scans that do not overlap or
// whose registration did not converge). Metrics and per-stage seconds go to `report`.
PointCloud clean_point_cloud(CleanInput first, std::optional<CleanInput> second, const CleanOptions& options,
                             Progress& progress, Report& report);

}  // namespace treerecon

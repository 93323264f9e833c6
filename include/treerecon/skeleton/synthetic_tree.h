#pragma once
// Synthetic trees with a known answer, for tests and benchmarks: a tree of cylinders (trunk,
// first- and second-order branches) whose lateral surfaces are sampled uniformly by area, with
// isotropic Gaussian noise. The cylinder axes are the ground truth for compare.h.
#include <cstdint>
#include <vector>

#include "treerecon/core/point_cloud.h"
#include "treerecon/skeleton/compare.h"

namespace treerecon {

struct SyntheticAxisTreeOptions {
  std::size_t points = 20000;
  double noise = 0.003;        // standard deviation of the Gaussian noise (m)
  double trunk_radius = 0.15;
  double trunk_height = 4.0;
  int first_order = 5;         // branches on the trunk (radius 3-8 cm)
  int second_order = 2;        // branches on each first-order branch (radius 1-2 cm)
  std::uint64_t seed = 1;
  // Cloud origin (world coordinates of the trunk base), to exercise georeferenced input.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
};

struct SyntheticAxisTree {
  std::vector<AxisSegment> axes;  // world coordinates; one per cylinder
  PointCloud cloud;
};

// Deterministic for a seed. A branch axis starts on its parent's axis; surface points that
// fall inside the parent cylinder are not generated (as a scanner would not see them).
SyntheticAxisTree make_synthetic_axis_tree(const SyntheticAxisTreeOptions& options);

}  // namespace treerecon

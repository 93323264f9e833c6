#pragma once
// Synthetic tree scans with known geometry, for tests and benchmarks: a vertical trunk and
// straight cylindrical branches sampled uniformly by area, optional leaf-like clumps,
// Gaussian noise, a sloped ground patch and uniform outliers. Z-up, trunk base at (0, 0, 0).
#include <cstdint>
#include <vector>

#include "treerecon/core/point_cloud.h"

namespace treerecon {

struct SyntheticTreeOptions {
  std::size_t points = 50000;     // points on the tree (trunk + branches + leaves)
  int branches = 12;
  double trunk_radius = 0.15;
  double trunk_height = 4.0;
  double noise = 0.0;             // Gaussian sd (metres) added to every coordinate
  double leaf_fraction = 0.0;     // share of the tree points in clumps around branch tips
  std::uint64_t seed = 1;          // geometry (cylinders)
  std::uint64_t sample_seed = 0;   // point sampling and noise; 0 = derived from seed
};

struct Cylinder {
  Eigen::Vector3d base;
  Eigen::Vector3d axis;  // unit
  double length = 0;
  double radius = 0;
};

// The cylinders synthetic_tree samples (trunk first), for known answers.
std::vector<Cylinder> synthetic_tree_cylinders(const SyntheticTreeOptions& options);

PointCloud synthetic_tree(const SyntheticTreeOptions& options);

// Points on a disc of `radius` around the origin, on the plane through the origin that is
// tilted by slope_deg about the X axis (rising towards +Y), spacing ~ `spacing` (jittered
// grid), minus a hole of hole_radius (where the trunk stands). Gaussian noise along Z.
std::vector<Eigen::Vector3f> synthetic_ground(double radius, double slope_deg, double spacing, double hole_radius,
                                              double noise, std::uint64_t seed);

}  // namespace treerecon

#pragma once
// Ground removal for scans of single trees (Z-up): a seeded RANSAC plane (Fischler and
// Bolles 1981) fitted to the bottom envelope of the cloud, accepted as ground only when it
// is near horizontal and covers an area much larger than a trunk cross-section; points on it
// and in a thin band above it are removed, except those under the trunk.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace treerecon {

struct GroundOptions {
  double spacing = 0.0;            // point spacing (required, > 0)
  double distance_threshold = 0.0; // RANSAC inlier distance; 0 = 3 x spacing
  double band = 0.0;               // removed band above the plane; 0 = 2 x distance_threshold
  double max_slope_deg = 30.0;     // steeper planes are not ground
  double min_fill = 0.35;          // share of the inliers' XY box covered by inliers
  double min_extent_fraction = 0.2;// inlier extent vs the cloud's XY extent, both axes...
  double min_extent = 1.0;         // ... or at least this many metres (whichever is smaller)
  int iterations = 500;
  std::uint64_t seed = 1;
};

struct GroundResult {
  bool found = false;
  std::string reason;              // why no ground was accepted (empty if found)
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, pointing up
  double offset = 0.0;             // plane: normal . p + offset = 0 (relative coordinates)
  double slope_deg = 0.0;
  std::size_t plane_inliers = 0;   // bottom-envelope points on the plane
  std::size_t removed = 0;         // points marked false in keep
  std::size_t trunk_kept = 0;      // band points kept because they lie under the trunk
};

// Marks ground points false in `keep` (one entry per point; false entries are ignored).
GroundResult remove_ground(const std::vector<Eigen::Vector3f>& points, const GroundOptions& options,
                           std::vector<bool>& keep);

}  // namespace treerecon

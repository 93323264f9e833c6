#pragma once
// Crown figures of one tree as tree databases give them (pytreedb / Weiser et al. 2022, forest
// inventory usage), measured on the tree's points rather than on its skeleton, so a poor
// branch fit does not move them. Only a first guess of the stem's position is taken from the
// model. Definitions (docs/fit.md, "Tree summary: crown figures"):
//   crown base height   height above the tree's base of the lowest point of the crown, where
//                       the crown starts at the lowest 0.5 m height band where the points
//                       spread horizontally away from the stem (beyond max(2.5 r, r + 0.3 m)
//                       from the axis, r = the points' stem radius 1-2 m up) in this band and in at
//                       least 3 of the 4 bands from it up: one low twig or epicormic shoot
//                       does not make a crown, one gap between the lowest branches does not
//                       break it
//   projection areas    of the crown points (those at or above the crown base) projected on
//                       the ground plane: convex hull, and a concave hull = the rasterised
//                       footprint closed with a disc whose diameter is the concave length
//                       (gaps narrower than it are filled; holes inside are filled)
//   mean crown diameter mean of the longest crown spread (the convex hull's diameter) and the
//                       spread perpendicular to it (forestry's "average crown spread")
//   crown volume        volume of the 3D convex hull of the crown points (Qhull)
// Heights are along the cloud's up axis (PointCloud::up()); areas in its ground plane.
#include <limits>
#include <optional>
#include <vector>

#include "treerecon/core/cylinder_model.h"
#include "treerecon/core/point_cloud.h"

namespace treerecon {

// The stem as the crown measure needs it: a polyline bottom to top (world coordinates, the
// same frame as PointCloud::world()), only a first guess of where the stem is.
struct StemAxis {
  std::vector<Eigen::Vector3d> points;
  // m; <= 0 (the default): measured on the points 1-2 m up. A model's radius is not used: where
  // the stem is poorly scanned it is far off (the airborne oak's fitted DBH is 1.35 m, not 0.42).
  double radius = 0.0;
};

// The stem (branch 1, order 0) of a cylinder model as a polyline (radius left 0). Empty when the
// model has no stem.
StemAxis stem_axis(const CylinderModel& model);

struct CrownOptions {
  double band = 0.5;           // m, height band of the crown-base search
  double spread_factor = 2.5;  // off-stem = farther than this x stem radius from the axis ...
  double min_clearance = 0.3;  // ... and than stem radius + this (m)
  int sustain_window = 4;      // of this band and the ones above it, in a window of this many ...
  int sustain_bands = 3;       // ... this many must be off-stem (one gap between branches is fine)
  // Concave hull length; <= 0: derived, max(3 x projected point spacing sqrt(convex area /
  // crown points), 0.4 m).
  double concave_length = 0.0;
};

struct CrownMetrics {
  double base = 0.0;         // m along the up axis, relative to the cloud's origin: the tree's base
  double base_height = 0.0;  // m above the base
  double projection_area_convex = 0.0;   // m^2
  double projection_area_concave = 0.0;  // m^2
  double diameter_max = 0.0;             // m, longest spread
  double diameter_perpendicular = 0.0;   // m, spread perpendicular to it
  double diameter_mean = 0.0;            // m
  double volume = 0.0;                   // m^3, convex hull
  double concave_length = 0.0;           // m, the length used for the concave hull
  std::size_t points = 0;                // crown points
};

// Empty when the cloud has too few points or no crown base is found (the points never leave
// the stem: a bare pole, or a cloud clipped around the stem). An empty stem axis is replaced by
// a vertical line through the median of the lowest metre of points.
std::optional<CrownMetrics> crown_metrics(const PointCloud& cloud, const StemAxis& stem,
                                          const CrownOptions& options = {});

// Writes the crown figures into the summary's crown fields (NaN when `crown` is empty).
void set_crown(TreeSummary& summary, const std::optional<CrownMetrics>& crown);

// 2D helpers (exposed for tests): area of the convex hull of points, and its diameter and
// width perpendicular to that diameter.
struct Spread {
  double area = 0.0;
  double longest = 0.0;
  double perpendicular = 0.0;
};
Spread convex_spread(const std::vector<Eigen::Vector2d>& points);
// Volume of the 3D convex hull (0 for fewer than 4 points or flat sets).
double convex_hull_volume(const std::vector<Eigen::Vector3d>& points);

}  // namespace treerecon

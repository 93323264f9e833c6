#pragma once
// Wood/leaf classification of a tree point cloud from geometry alone (no learned model), in the
// spirit of LeWoS (Wang et al. 2020, "LeWoS: A universal leaf-wood classification method to
// facilitate the 3D modelling of large tropical trees using terrestrial LiDAR", Methods Ecol.
// Evol. 11(3)) and multiscale dimensionality features (Demantke et al. 2011; Brodu and Lague
// 2012, CANUPO):
//   1. per point, linearity (l1 - l2) / l1 of the k-neighbourhood covariance at several k,
//      and at one coarse radius (a fraction of the cloud's diagonal, on voxel centroids) where
//      a trunk thicker than the fine neighbourhoods becomes a line; the most linear scale counts;
//   2. linear points are linked into segments (Euclidean clusters at a link distance of a few
//      point spacings); a segment is wood when it is longer than a few neighbourhood radii, so
//      the short linear bits inside foliage (leaf edges, midribs) stay leaf;
//   3. a majority vote over each point's neighbours smooths the labels.
// Every length is derived from the data (point spacing, neighbourhood radius): one set of
// defaults for all clouds. Deterministic: the same input gives the same classes. docs/wood-leaf.md
//
// To keep the wood only (e.g. before fitting cylinders):
//   WoodLeafResult r = classify_wood_leaf(cloud, {}, progress);
//   cloud.filter(r.wood_mask());
#include <cstddef>
#include <cstdint>
#include <vector>

#include "treerecon/core/point_cloud.h"
#include "treerecon/core/progress.h"

namespace treerecon {

// Class codes in WoodLeafResult::classes (and the `class` property written by
// write_classified_point_cloud, io/classified_cloud_io.h).
inline constexpr std::uint8_t kWoodClass = 0;
inline constexpr std::uint8_t kLeafClass = 1;

struct WoodLeafOptions {
  // Neighbourhood sizes (k nearest other points) of the multiscale linearity; each >= 3.
  std::vector<std::size_t> scales = {16, 32, 64};
  // The coarse scale's radius as a fraction of the bounding-box diagonal; 0 turns it off.
  double coarse_fraction = 0.04;
  // A point is a wood candidate when its linearity at some fine scale exceeds this, or at the
  // coarse scale exceeds coarse_linearity (both in (0, 1)).
  double linearity = 0.75;
  double coarse_linearity = 0.85;
  // Candidates closer than link_spacings x the point spacing join one segment.
  double link_spacings = 6.0;
  // A segment is wood when its extent along its main axis is at least this many times the
  // median neighbourhood radius at the smallest scale.
  double min_length_radii = 3.0;
  // Neighbours (besides the point) in the final majority vote; 0 turns it off.
  std::size_t smooth_k = 16;
  // Seed of the spacing estimate's sample.
  std::uint64_t seed = 1;
};

struct WoodLeafResult {
  // One entry per input point: kWoodClass or kLeafClass.
  std::vector<std::uint8_t> classes;
  std::size_t wood = 0, leaf = 0;
  // False when the cloud was too small or degenerate to classify: every point is then wood,
  // so a caller that keeps the wood keeps the cloud as it was.
  bool classified = false;
  double spacing = 0.0;          // point spacing used (estimate_spacing)
  double radius = 0.0;           // median neighbourhood radius at the smallest scale
  double coarse_radius = 0.0;    // radius of the coarse scale
  std::size_t segments = 0;      // linear segments found
  std::size_t wood_segments = 0; // of those, long enough to be wood

  // true where the point is wood: the mask for PointCloud::filter.
  std::vector<bool> wood_mask() const;
};

// Classifies every point of `cloud` (positions only; normals, colours and any labels are not
// used). Throws InputError for invalid options or a non-finite coordinate. O(n log n);
// parallel (TBB); the same classes for any thread count.
WoodLeafResult classify_wood_leaf(const PointCloud& cloud, const WoodLeafOptions& options, Progress& progress);

// A tree stands on its trunk: when the wood starts more than gap_share of the cloud's height
// above its lowest point (a thick, smooth, fully scanned stem reads as planar, hence leaf, at
// every scale here), the leaf points below the lowest wood point become wood. Returns how many.
std::size_t stem_base_to_wood(const PointCloud& cloud, WoodLeafResult& result, double gap_share = 0.05);

}  // namespace treerecon

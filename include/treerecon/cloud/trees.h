#pragma once
// Several trees in one scan (a plot, or a tree cut out with its neighbours): `treerecon cloud`
// reconstructs one tree, so it looks for more than one first (docs/fit.md, "Several trees in one
// scan").
//   trunks  terrestrial scans: points in a band 1.0-2.0 m above the ground (the RANSAC ground
//           plane of cloud/ground.h, else the lowest point), clustered horizontally; a cluster
//           is a trunk when it is narrow (<= 1.2 m), fills the band's height and the stem goes
//           on below it towards the ground. Trunks closer than 1.25 m are one tree (a low fork).
//   crowns  when no trunk is seen (airborne scans): tops of a canopy height raster (1 m cells,
//           local maxima over 5 x 5 cells, at least half the tallest top's height); two tops are
//           one tree unless the canopy between them dips by more than a quarter of the lower
//           top's height (or to a gap).
// Z-up clouds at least 3 m tall only; Y-up or lower clouds (single-view output, saplings,
// normalised photogrammetry) are taken as one tree.
#include <cstdint>
#include <string>
#include <vector>

#include "treerecon/core/point_cloud.h"

namespace treerecon {

struct TreeDetection {
  enum class Kind : std::uint8_t { None, Trunks, Crowns };
  Kind kind = Kind::None;
  // One horizontal position per tree (relative to the cloud's origin): the trunk's centre,
  // or the highest top of the crown.
  std::vector<Eigen::Vector2d> trees;
  std::size_t nearest_centre = 0;  // index into trees: nearest the centre of the cloud's box

  std::size_t count() const noexcept { return trees.size(); }
  bool several() const noexcept { return trees.size() >= 2; }
  const char* kind_name() const noexcept;  // "trunks", "crowns" or "trees"
};

TreeDetection detect_trees(const PointCloud& cloud, std::uint64_t seed = 1);

// Keep-mask of the points horizontally nearer to tree `index` than to any other (a Voronoi
// cut around its trunk or top).
std::vector<bool> tree_points(const PointCloud& cloud, const TreeDetection& detection,
                              std::size_t index);

}  // namespace treerecon

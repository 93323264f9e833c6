#pragma once
// Leaf cards where a scan has leaves (`treerecon cloud --leaves scan`, docs/fit.md): the leaf
// points are binned into cubic cells about one card long; every cell with enough points gets a
// card through the points' centroid, in the plane that fits them best (PCA: the normal is the
// direction of least spread), its long side along their greatest spread. So the foliage stands
// where the scanner saw it and a leaf-on scan becomes a complete tree, with the leaf material,
// season colours and levels of detail of the photo pipeline (growth/foliage.h).
#include <cstdint>
#include <vector>

#include "treerecon/core/mesh.h"
#include "treerecon/core/point_cloud.h"
#include "treerecon/growth/foliage.h"

namespace treerecon {

struct ScanFoliageOptions {
  // Card length (m); 0 = from the leaf points: kCellSpacings x their spacing, within
  // [min_leaf_size, max_leaf_size].
  double leaf_size = 0.0;
  double min_leaf_size = 0.04;
  double max_leaf_size = 0.10;  // a large leaf: on sparse scans a card stands for one return
  double leaf_aspect = 1.6;        // length / width of a card
  std::size_t min_points = 1;      // leaf points a cell needs for a card
  Season season = Season::Summer;  // colours; density (spring/summer all cells, autumn fewer, winter none)
  double density_scale = 1.0;      // share of the cells that get a card (1 = all), times the season's
  std::uint64_t seed = 1;
};

struct ScanFoliage {
  Mesh mesh;            // material "leaves"; in the cloud's frame (mesh.origin = cloud.origin())
  double leaf_size = 0; // card length used (m)
  std::size_t cards = 0, cells = 0;
};

// `leaf[i]` marks cloud point i as leaf. Deterministic in `seed`. Winter gives no cards.
ScanFoliage scan_foliage(const PointCloud& cloud, const std::vector<bool>& leaf, const ScanFoliageOptions& options);

// The first `share` (0..1) of the cards: they are written in a seeded random order, so any prefix
// is an even thinning of the crown (the foliage of a lower level of detail).
Mesh thin_cards(const Mesh& foliage, double share);

}  // namespace treerecon

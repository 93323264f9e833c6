#pragma once
// Point-cloud filters: non-finite points, point spacing, statistical and radius outlier
// removal, small connected clusters. Each filter returns a keep-mask (true = keep) so callers
// can combine them and count what each removed; PointCloud::filter applies a mask.
#include <cstdint>
#include <vector>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/point_cloud.h"

namespace treerecon {

// Removes points with a NaN or infinite coordinate (with their attributes); returns how many.
std::size_t drop_non_finite(PointCloud& cloud);

// Typical distance between neighbouring points: the median distance to the nearest other
// point over `samples` points drawn with `seed` (all points if fewer). Exact duplicates are
// skipped so duplicated scans do not give 0. Returns 0 only if every sampled point has an
// identical twin and nothing else is near (degenerate input).
double estimate_spacing(const KdTree& tree, std::size_t samples = 2000, std::uint64_t seed = 1);

struct SorStats {
  std::size_t removed = 0;
  double mean = 0.0;       // global mean of the per-point mean k-NN distances
  double stddev = 0.0;     // their standard deviation
  double threshold = 0.0;  // mean + std_ratio * stddev
};

// Statistical outlier removal (Rusu et al. 2008, "Towards 3D point cloud based object maps
// for household environments", sec. 4; as in PCL StatisticalOutlierRemoval and Open3D
// remove_statistical_outlier): a point is an outlier when its mean distance to its k nearest
// neighbours exceeds mean + std_ratio * stddev of that quantity over the cloud.
// Streams the neighbour lists: 4 bytes per point besides the tree. Sets keep[i] = false for
// outliers (keep must have one entry per tree point; entries already false stay false, but
// all points count in the statistics).
SorStats statistical_outlier_mask(const KdTree& tree, std::size_t k, double std_ratio, std::vector<bool>& keep);

// Radius outlier removal (PCL RadiusOutlierRemoval): a point with fewer than min_neighbours
// other points within `radius` is an outlier. Returns how many it newly marked.
std::size_t radius_outlier_mask(const KdTree& tree, double radius, std::size_t min_neighbours,
                                std::vector<bool>& keep);

struct ClusterStats {
  std::size_t removed = 0;
  std::size_t clusters = 0;         // components among the kept points
  std::size_t removed_clusters = 0;
  std::size_t largest = 0;          // points in the largest component
  std::size_t min_size = 0;         // the size limit applied
};

// Connected components on a voxel grid of cell size `cell`: occupied cells that touch (26-
// neighbourhood) are one component. Points closer than `cell` are always in the same
// component; points farther than 2 sqrt(3) cell apart are linked only through others. An
// O(n log n) stand-in for Euclidean clustering (Rusu 2009, PhD thesis, sec. 6.2; PCL
// EuclideanClusterExtraction), which needs a radius search per point (~200 neighbours at a
// link of 8 spacings: 5-10x slower on 800 k points). Label per point (-1 where keep is false),
// labels 0.. in order of each component's first cell; deterministic.
std::vector<std::int32_t> grid_cluster_labels(const std::vector<Eigen::Vector3f>& points, double cell,
                                              const std::vector<bool>& keep);

// Exact Euclidean clustering: components of the graph linking kept points closer than
// link_distance (union-find over radius searches in parallel blocks). Same label order rule.
std::vector<std::int32_t> cluster_labels(const KdTree& tree, double link_distance, const std::vector<bool>& keep);

// Marks false the points of grid components (grid_cluster_labels, cell size `cell`) smaller
// than max(min_size, min_fraction_of_largest x the largest component); the largest
// component always stays.
ClusterStats small_cluster_mask(const std::vector<Eigen::Vector3f>& points, double cell, std::size_t min_size,
                                std::vector<bool>& keep, double min_fraction_of_largest = 0.0);

}  // namespace treerecon

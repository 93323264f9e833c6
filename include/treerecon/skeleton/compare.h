#pragma once
// Skeleton accuracy against known branch axes (synthetic trees, or reference skeletons):
//   recall    = share of the true axis length within `tolerance` of the skeleton,
//   precision = share of the skeleton length within `tolerance` of a true axis,
// both restricted to axes of radius >= min_radius: skeleton length near thinner axes only is
// left out of precision (neither a hit nor a miss). Lengths are sampled every `step` metres.
// Brute force over segments: O(samples x segments), fine for a few thousand of each.
#include <algorithm>
#include <vector>

#include <Eigen/Core>

#include "treerecon/core/point_cloud.h"
#include "treerecon/core/skeleton.h"

namespace treerecon {

class KdTree;

struct AxisSegment {
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

struct SkeletonAccuracy {
  double recall = 0.0;
  double precision = 0.0;
  double true_length = 0.0;      // axis length counted in recall (m)
  double skeleton_length = 0.0;  // skeleton length counted in precision (m)
};

SkeletonAccuracy compare_to_axes(const Skeleton& skeleton, const std::vector<AxisSegment>& axes,
                                 double tolerance = 0.05, double min_radius = 0.01, double step = 0.01);

// The skeleton's edges as segments (radius = mean of the two node radii).
std::vector<AxisSegment> skeleton_segments(const Skeleton& skeleton);

// How well a skeleton is supported by the cloud it was built from (no reference needed):
//   off_points_share = share of the skeleton length farther than max(floor, radius_factor x
//                      the local radius) from every point (an edge across empty space),
//   coverage         = share of the points within that distance of the skeleton.
// The skeleton is sampled every `step`; coverage checks each point's `coverage_k` nearest
// samples (exact unless a thick axis has more than k nearer thin-branch samples).
// O((samples + points) log) with two k-d trees.
struct SkeletonSupportOptions {
  double floor = 0.05;         // m: the #17 criterion max(5 cm, 2 r)
  double radius_factor = 2.0;
  double step = 0.01;          // m
  int coverage_k = 8;
  // The distance within which a skeleton piece of radius r counts as on the points.
  double tolerance(double r) const { return std::max(floor, radius_factor * r); }
};

struct SkeletonSupport {
  double off_points_share = 0.0;
  double off_points_length = 0.0;  // m
  double length = 0.0;             // m, sampled skeleton length
  double coverage = 0.0;
  std::size_t points = 0;          // finite points counted in coverage
};

SkeletonSupport skeleton_support(const Skeleton& skeleton, const PointCloud& cloud,
                                 const SkeletonSupportOptions& options = {});
// The cloud's finite points (relative to its origin), in order: the points the support (and the
// fit's pull_to_points) index in a k-d tree.
std::vector<Eigen::Vector3f> finite_positions(const PointCloud& cloud);
// The same against a k-d tree already built over finite points relative to `origin` (saves
// building one again where the caller has it).
SkeletonSupport skeleton_support(const Skeleton& skeleton, const KdTree& points, const Eigen::Vector3d& origin,
                                 const SkeletonSupportOptions& options = {});

// Distance from p to the segment [a, b].
double point_segment_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b);

}  // namespace treerecon

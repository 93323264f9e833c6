#pragma once
// Normals by local PCA (Hoppe et al. 1992, "Surface reconstruction from unorganized points"):
// the eigenvector of the smallest eigenvalue of the k-neighbourhood covariance.
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/point_cloud.h"

namespace treerecon {

// Sets cloud.normals() (one unit vector per point; unoriented) from its k nearest
// neighbours. `tree` must index cloud.positions(). Points with a degenerate neighbourhood
// (all neighbours identical) get (0, 0, 1).
void estimate_normals(PointCloud& cloud, const KdTree& tree, std::size_t k = 16);
// The same for the points of `tree`, returned.
std::vector<Eigen::Vector3f> pca_normals(const KdTree& tree, std::size_t k = 16);

// The trunk axis used for orientation: a vertical (Z) line through the XY centroid of the
// lowest `slice_fraction` of the cloud's height.
Eigen::Vector2f trunk_axis_xy(const PointCloud& cloud, double slice_fraction = 0.05);

// Flips normals so they point away from a vertical axis through axis_xy: n . (p - a) >= 0
// with a the axis point at the height of p. Points closer to the axis than `min_radius`
// (where "away" is ill defined) point up instead. Returns how many were flipped.
std::size_t orient_normals_outward(PointCloud& cloud, const Eigen::Vector2f& axis_xy, float min_radius);

}  // namespace treerecon

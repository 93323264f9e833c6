#include "debug_optimize.h"  // first: see there
#include "treerecon/cloud/normals.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "treerecon/core/error.h"

namespace treerecon {

void estimate_normals(PointCloud& cloud, const KdTree& tree, std::size_t k) {
  if (tree.size() != cloud.size() || (cloud.size() > 0 && &tree.points() != &cloud.positions())) {
    throw InternalError("estimate_normals", "the tree does not index this cloud");
  }
  cloud.normals() = pca_normals(tree, k);
}

std::vector<Eigen::Vector3f> pca_normals(const KdTree& tree, std::size_t k) {
  std::vector<Eigen::Vector3f> normals(tree.size(), Eigen::Vector3f::UnitZ());
  if (tree.size() < 3) return normals;
  const auto& pts = tree.points();
  tree.for_each_knn(k, [&](std::uint32_t i, const std::uint32_t* idx, const float*, std::size_t m) {
    if (m < 2) return;
    // Covariance about the mean of the point and its neighbours, in double (float loses the
    // small eigenvalue on thin, flat neighbourhoods far from the origin).
    Eigen::Vector3d mean = pts[i].cast<double>();
    for (std::size_t j = 0; j < m; ++j) mean += pts[idx[j]].cast<double>();
    mean /= static_cast<double>(m + 1);
    Eigen::Matrix3d cov = (pts[i].cast<double>() - mean) * (pts[i].cast<double>() - mean).transpose();
    for (std::size_t j = 0; j < m; ++j) {
      const Eigen::Vector3d d = pts[idx[j]].cast<double>() - mean;
      cov += d * d.transpose();
    }
    if (!(cov.trace() > 0)) return;
    // Closed-form 3x3 solver (Eigen computeDirect); scaled so the cubic is well conditioned.
    cov /= cov.trace();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    es.computeDirect(cov);
    Eigen::Vector3d n = es.eigenvectors().col(0);
    const double len = n.norm();
    if (len > 0 && n.allFinite()) normals[i] = (n / len).cast<float>();
  });
  return normals;
}

Eigen::Vector2f trunk_axis_xy(const PointCloud& cloud, double slice_fraction) {
  if (cloud.empty()) return Eigen::Vector2f::Zero();
  const Aabb3f box = cloud.bounds();
  const float top = box.min().z() + static_cast<float>(slice_fraction) * box.sizes().z();
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  std::size_t count = 0;
  for (const auto& p : cloud.positions()) {
    if (p.z() <= top) {
      sum += p.head<2>().cast<double>();
      ++count;
    }
  }
  if (count == 0) return box.center().head<2>();
  return (sum / static_cast<double>(count)).cast<float>();
}

std::size_t orient_normals_outward(PointCloud& cloud, const Eigen::Vector2f& axis_xy, float min_radius) {
  auto& normals = cloud.normals();
  const auto& pts = cloud.positions();
  if (normals.size() != pts.size()) throw InternalError("orient_normals_outward", "the cloud has no normals");
  std::size_t flipped = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    Eigen::Vector3f away(pts[i].x() - axis_xy.x(), pts[i].y() - axis_xy.y(), 0.0f);
    if (away.norm() < min_radius) away = Eigen::Vector3f::UnitZ();
    if (normals[i].dot(away) < 0) {
      normals[i] = -normals[i];
      ++flipped;
    }
  }
  return flipped;
}

}  // namespace treerecon

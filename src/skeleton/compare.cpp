#include "treerecon/skeleton/compare.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "treerecon/cloud/kd_tree.h"

namespace treerecon {

double point_segment_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

std::vector<AxisSegment> skeleton_segments(const Skeleton& skeleton) {
  std::vector<AxisSegment> out;
  for (const auto& n : skeleton.nodes()) {
    if (n.parent < 0) continue;
    const auto& p = skeleton.node(n.parent);
    out.push_back({p.position, n.position, 0.5 * (p.radius + n.radius)});
  }
  return out;
}

namespace {

double nearest(const Eigen::Vector3d& p, const std::vector<AxisSegment>& segs, double* radius_out) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& s : segs) {
    const double d = point_segment_distance(p, s.a, s.b);
    if (d < best) {
      best = d;
      if (radius_out) *radius_out = s.radius;
    }
  }
  return best;
}

// Calls f(point, weight) at the midpoints of pieces of length <= step covering [a, b].
template <class F>
void sample_segment(const AxisSegment& s, double step, F&& f) {
  const double len = (s.b - s.a).norm();
  if (len <= 0) return;
  const int n = std::max(1, static_cast<int>(std::ceil(len / step)));
  for (int i = 0; i < n; ++i) f(s.a + (s.b - s.a) * ((i + 0.5) / n), len / n);
}

}  // namespace

SkeletonAccuracy compare_to_axes(const Skeleton& skeleton, const std::vector<AxisSegment>& axes, double tolerance,
                                 double min_radius, double step) {
  SkeletonAccuracy acc;
  const std::vector<AxisSegment> skel = skeleton_segments(skeleton);
  std::vector<AxisSegment> thick, thin;
  for (const auto& a : axes) (a.radius >= min_radius ? thick : thin).push_back(a);

  double hit = 0;
  for (const auto& a : thick) {
    sample_segment(a, step, [&](const Eigen::Vector3d& p, double w) {
      acc.true_length += w;
      if (nearest(p, skel, nullptr) <= tolerance) hit += w;
    });
  }
  acc.recall = acc.true_length > 0 ? hit / acc.true_length : 0.0;

  double good = 0;
  for (const auto& s : skel) {
    sample_segment(s, step, [&](const Eigen::Vector3d& p, double w) {
      const double d_thick = nearest(p, thick, nullptr);
      if (d_thick <= tolerance) {
        acc.skeleton_length += w;
        good += w;
      } else if (thin.empty() || nearest(p, thin, nullptr) > tolerance) {
        acc.skeleton_length += w;  // near no axis at all: a miss
      }
    });
  }
  acc.precision = acc.skeleton_length > 0 ? good / acc.skeleton_length : 0.0;
  return acc;
}

std::vector<Eigen::Vector3f> finite_positions(const PointCloud& cloud) {
  std::vector<Eigen::Vector3f> points;
  points.reserve(cloud.size());
  for (const auto& p : cloud.positions()) {
    if (p.allFinite()) points.push_back(p);
  }
  return points;
}

SkeletonSupport skeleton_support(const Skeleton& skeleton, const PointCloud& cloud,
                                 const SkeletonSupportOptions& o) {
  const std::vector<Eigen::Vector3f> points = finite_positions(cloud);
  if (points.empty()) return {};
  const KdTree tree(points);
  return skeleton_support(skeleton, tree, cloud.origin(), o);
}

SkeletonSupport skeleton_support(const Skeleton& skeleton, const KdTree& cloud_tree, const Eigen::Vector3d& origin,
                                 const SkeletonSupportOptions& o) {
  SkeletonSupport out;
  const std::vector<Eigen::Vector3f>& points = cloud_tree.points();
  out.points = points.size();
  // Samples along the edges, relative to the cloud's origin, each with its tolerance.
  std::vector<Eigen::Vector3f> samples;
  std::vector<float> tolerance;
  std::vector<double> weight;
  for (const auto& s : skeleton_segments(skeleton)) {
    sample_segment(s, o.step, [&](const Eigen::Vector3d& p, double w) {
      samples.push_back((p - origin).cast<float>());
      tolerance.push_back(static_cast<float>(o.tolerance(s.radius)));
      weight.push_back(w);
    });
  }
  if (samples.empty() || points.empty()) return out;

  for (std::size_t i = 0; i < samples.size(); ++i) {
    out.length += weight[i];
    const float d2 = cloud_tree.nearest(samples[i]).second;
    if (d2 > tolerance[i] * tolerance[i]) out.off_points_length += weight[i];
  }
  out.off_points_share = out.length > 0 ? out.off_points_length / out.length : 0.0;

  const KdTree sample_tree(samples);
  const std::size_t k = static_cast<std::size_t>(std::max(1, o.coverage_k));
  std::vector<std::uint32_t> idx(k);
  std::vector<float> d2(k);
  std::size_t covered = 0;
  for (const auto& p : points) {
    const std::size_t n = sample_tree.knn(p, k, idx.data(), d2.data());
    for (std::size_t j = 0; j < n; ++j) {
      if (d2[j] <= tolerance[idx[j]] * tolerance[idx[j]]) {
        ++covered;
        break;
      }
    }
  }
  out.coverage = static_cast<double>(covered) / static_cast<double>(points.size());
  return out;
}

}  // namespace treerecon

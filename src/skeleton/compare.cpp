#include "treerecon/skeleton/compare.h"

#include <algorithm>
#include <cmath>
#include <limits>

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

}  // namespace treerecon

// The fitted skeleton onto the scan's points (fit.h pull_to_points, docs/fit.md; issue #15).
#include <algorithm>
#include <cmath>
#include <vector>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/fit/fit.h"

namespace treerecon {

PullStats pull_to_points(FitResult& fit, const PointCloud& cloud, const PullOptions& o) {
  PullStats st;
  Skeleton& sk = fit.skeleton;
  if (sk.empty() || cloud.empty() || fit.slices.size() != sk.size()) return st;
  std::vector<Eigen::Vector3f> points;
  points.reserve(cloud.size());
  for (const auto& p : cloud.positions()) {
    if (p.allFinite()) points.push_back(p);
  }
  if (points.empty()) return st;
  const KdTree tree(points);
  const Eigen::Vector3d origin = cloud.origin();
  // The least move that brings q within `target` of its nearest point (zero when it is already).
  auto pull = [&](const Eigen::Vector3d& q, double target, double* dist = nullptr) -> Eigen::Vector3d {
    const auto m = tree.nearest((q - origin).cast<float>());
    const double d = std::sqrt(static_cast<double>(m.second));
    if (dist) *dist = d;
    if (!(d > target)) return Eigen::Vector3d::Zero();
    const Eigen::Vector3d near = points[m.first].cast<double>() + origin;
    return (near - q) * (1.0 - target / d);
  };
  auto tolerance = [&](double r) { return o.support.tolerance(r); };
  // Every node without a kept circle moves within pull x tol of the points, so that the edges
  // between such nodes stay near them; a kept circle's centre (bark within r of it) only when
  // it is off the points.
  for (std::size_t i = 0; i < sk.size(); ++i) {
    SkeletonNode& node = sk.node(static_cast<int>(i));
    const bool kept = fit.slices[i].verdict == SweepVerdict::Kept;
    const Eigen::Vector3d v = pull(node.position, (kept ? 1.0 : o.pull) * tolerance(node.radius));
    if (v.squaredNorm() > 0) {
      node.position += v;
      ++st.moved;
    }
  }
  // Edges still off the points between their (now supported) ends: split at the sample farthest
  // from the points, the new node pulled like the others; the halves are checked again.
  constexpr double kSamplesPerTolerance = 5.0;
  constexpr double kMinSplit = 1e-3;  // m: a split this near an end does not change the edge
  // Only the halves of split edges are checked again.
  std::vector<int> check(sk.size());
  for (std::size_t i = 0; i < sk.size(); ++i) check[i] = static_cast<int>(i);
  for (int pass = 0; pass < o.passes; ++pass) {
    std::vector<std::pair<int, Eigen::Vector3d>> splits;  // child, new node's place
    for (const int i : check) {
      const SkeletonNode& c = sk.node(i);
      if (c.parent < 0) continue;
      const SkeletonNode& p = sk.node(c.parent);
      const double tol = tolerance(0.5 * (c.radius + p.radius));
      const double len = (c.position - p.position).norm();
      // Samples no farther apart than a fifth of the tolerance (1 cm at the 5 cm floor, the
      // step of skeleton_support).
      const int m = std::max(2, static_cast<int>(std::ceil(kSamplesPerTolerance * len / tol)));
      double worst = tol;
      Eigen::Vector3d at;
      for (int k = 1; k < m; ++k) {
        const Eigen::Vector3d q = p.position + (c.position - p.position) * (static_cast<double>(k) / m);
        double d = 0;
        (void)pull(q, tol, &d);
        if (d > worst) worst = d, at = q;
      }
      // Farther than gap_factor x tol from every point, the edge crosses a gap of the scan
      // itself (no point to lead it round): splitting it would only add nodes.
      if (worst > tol && worst <= o.gap_factor * tol) splits.emplace_back(i, at);
    }
    if (splits.empty()) break;
    check.clear();
    for (const auto& [child, place] : splits) {
      const int parent = sk.node(child).parent;
      const SkeletonNode& p = sk.node(parent);
      const SkeletonNode& c = sk.node(child);
      const double t = (place - p.position).norm() / std::max((c.position - p.position).norm(), 1e-12);
      // At a junction the new node belongs to the child's branch: the child's radius (a
      // lateral's first cylinder takes its own node's radius, not the junction's).
      const double r = p.children.size() > 1 ? c.radius : (1.0 - t) * p.radius + t * c.radius;
      // The new node on the point nearest to the place: pulled only part of the way, it could
      // land back on its parent (both pulled towards the same point) and the split do nothing.
      const Eigen::Vector3d pos = place + pull(place, 0.0);
      if ((pos - p.position).norm() < kMinSplit || (pos - c.position).norm() < kMinSplit) continue;
      const int id = sk.add_node(pos, r, parent);  // appended to the parent's children
      // ... in the child's place, so the branch order (axes) stays as it was.
      std::vector<int>& ch = sk.node(parent).children;
      ch.pop_back();
      *std::find(ch.begin(), ch.end(), child) = id;
      sk.node(child).parent = id;
      sk.node(id).children = {child};
      FitSlice slice;  // no cross-section of its own; the child's axis, its swept radius
      slice.swept_radius = r;
      slice.added = fit.slices[static_cast<std::size_t>(child)].added;
      slice.center = pos;
      fit.slices.push_back(slice);
      ++st.inserted;
      check.push_back(id);
      check.push_back(child);
    }
  }
  return st;
}

}  // namespace treerecon

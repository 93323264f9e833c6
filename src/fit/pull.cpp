// The fitted skeleton onto the scan's points (fit.h pull_to_points, docs/fit.md; issue #15).
#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <unordered_map>
#include <vector>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/fit/fit.h"

namespace treerecon {

namespace {

// Whether a sample of the segment [a, b] (every tol / 5, ends included) lies farther than
// `limit` from every point.
template <class Nearest>
bool segment_off(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol, double limit, const Nearest& nearest) {
  constexpr double kSamplesPerTolerance = 5.0;
  const double len = (b - a).norm();
  const int m = std::max(2, static_cast<int>(std::ceil(kSamplesPerTolerance * len / tol)));
  for (int k = 0; k <= m; ++k) {
    if (nearest(a + (b - a) * (static_cast<double>(k) / m)) > limit) return true;
  }
  return false;
}

// Edges still off the points after the pull and the splits (a gap wider than the splits
// mend: a wood-only join across foliage, two pulled nodes on either side of a hollow) follow
// the points instead: the shortest path through the cloud (A*, Hart, Nilsson and Raphael 1968;
// hops of at most hop_factor x the tolerance, so a hop's midpoint stays within the tolerance
// of a point) from the point nearest the parent to the point nearest the child, if one exists
// no longer than max_stretch x the edge + 2 tolerances within max_expansions steps. The path
// is thinned greedily to the fewest nodes whose edges stay within chord_margin x the
// tolerance of the points, and those nodes are inserted between parent and child.
template <class Tolerance, class Insert>
void reroute_through_points(Skeleton& sk, const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                            const Eigen::Vector3d& origin, const PullOptions& o, const Tolerance& tolerance,
                            const Insert& insert_before, PullStats& st) {
  auto dist = [&](const Eigen::Vector3d& q) {
    return std::sqrt(static_cast<double>(tree.nearest((q - origin).cast<float>()).second));
  };
  auto world = [&](std::uint32_t i) -> Eigen::Vector3d { return points[i].cast<double>() + origin; };
  std::vector<KdTree::Match> nb;
  std::unordered_map<std::uint32_t, double> g;
  std::unordered_map<std::uint32_t, std::uint32_t> from;
  using Entry = std::pair<double, std::uint32_t>;
  const std::size_t n0 = sk.size();  // the inserted nodes' edges are on the points by construction
  for (std::size_t ci = 0; ci < n0; ++ci) {
    const int child = static_cast<int>(ci);
    const int parent = sk.node(child).parent;
    if (parent < 0) continue;
    const Eigen::Vector3d a = sk.node(parent).position;
    const Eigen::Vector3d b = sk.node(child).position;
    const double ra = sk.node(parent).radius, rb = sk.node(child).radius;
    const double tol = tolerance(0.5 * (ra + rb));
    if (!segment_off(a, b, tol, tol, dist)) continue;
    const std::uint32_t s = tree.nearest((a - origin).cast<float>()).first;
    const std::uint32_t t = tree.nearest((b - origin).cast<float>()).first;
    const Eigen::Vector3f goal = points[t];
    auto h = [&](std::uint32_t i) { return static_cast<double>((points[i] - goal).norm()); };
    const double bound = o.max_stretch * (b - a).norm() + 2.0 * tol;
    const auto hop = static_cast<float>(o.hop_factor * tol);
    g.clear();
    from.clear();
    std::priority_queue<Entry, std::vector<Entry>, std::greater<>> open;
    g[s] = 0.0;
    open.emplace(h(s), s);
    bool found = false;
    int expansions = 0;
    while (!open.empty() && expansions < o.max_expansions) {
      const auto [f, u] = open.top();
      open.pop();
      const double gu = g[u];
      if (f > gu + h(u) + 1e-12) continue;  // stale entry
      if (u == t) {
        found = true;
        break;
      }
      ++expansions;
      tree.radius(points[u], hop, nb, false);
      for (const auto& [v, d2] : nb) {
        const double ng = gu + std::sqrt(static_cast<double>(d2));
        if (ng + h(v) > bound) continue;
        const auto it = g.find(v);
        if (it != g.end() && !(ng < it->second - 1e-12)) continue;
        g[v] = ng;
        from[v] = u;
        open.emplace(ng + h(v), v);
      }
    }
    if (!found) {
      ++st.unrouted;
      continue;
    }
    std::vector<Eigen::Vector3d> poly{b};
    for (std::uint32_t v = t;; v = from[v]) {
      poly.push_back(world(v));
      if (v == s) break;
    }
    poly.push_back(a);
    std::reverse(poly.begin(), poly.end());  // a, path ..., b
    // Greedy thinning: from each kept vertex, the farthest next vertex whose chord stays on the points.
    std::vector<std::size_t> keep{0};
    for (std::size_t i = 0; i + 1 < poly.size();) {
      std::size_t j = i + 1;
      while (j + 1 < poly.size() && !segment_off(poly[i], poly[j + 1], tol, o.chord_margin * tol, dist)) ++j;
      keep.push_back(j);
      i = j;
    }
    if (keep.size() <= 2) continue;  // the straight edge itself (ends pulled since): nothing to insert
    std::vector<double> arc{0.0};
    for (std::size_t k = 1; k < poly.size(); ++k) arc.push_back(arc.back() + (poly[k] - poly[k - 1]).norm());
    // At a junction the new nodes belong to the child's branch: the child's radius.
    const bool junction = sk.node(parent).children.size() > 1;
    for (std::size_t k = 1; k + 1 < keep.size(); ++k) {
      const double u = arc[keep[k]] / std::max(arc.back(), 1e-12);
      const double r = junction ? rb : (1.0 - u) * ra + u * rb;
      (void)insert_before(child, poly[keep[k]], r);
      ++st.rerouted_nodes;
    }
    ++st.rerouted;
  }
}

}  // namespace

PullStats pull_to_points(FitResult& fit, const PointCloud& cloud, const PullOptions& o) {
  if (fit.skeleton.empty() || cloud.empty() || fit.slices.size() != fit.skeleton.size()) return {};
  const std::vector<Eigen::Vector3f> points = finite_positions(cloud);
  if (points.empty()) return {};
  return pull_to_points(fit, KdTree(points), cloud.origin(), o);
}

PullStats pull_to_points(FitResult& fit, const KdTree& tree, const Eigen::Vector3d& origin, const PullOptions& o) {
  PullStats st;
  Skeleton& sk = fit.skeleton;
  const std::vector<Eigen::Vector3f>& points = tree.points();
  if (sk.empty() || points.empty() || fit.slices.size() != sk.size()) return st;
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
  // A new node between `child` and its parent, in the child's place among the parent's
  // children (so the branch order, the axes, stays as it was). No cross-section of its own:
  // the child's axis, its swept radius.
  auto insert_before = [&](int child, const Eigen::Vector3d& pos, double r) {
    const int parent = sk.node(child).parent;
    const int id = sk.add_node(pos, r, parent);  // appended to the parent's children
    std::vector<int>& ch = sk.node(parent).children;
    ch.pop_back();
    *std::find(ch.begin(), ch.end(), child) = id;
    sk.node(child).parent = id;
    sk.node(id).children = {child};
    FitSlice slice;
    slice.swept_radius = r;
    slice.added = fit.slices[static_cast<std::size_t>(child)].added;
    slice.center = pos;
    fit.slices.push_back(slice);
    return id;
  };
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
      const int id = insert_before(child, pos, r);
      ++st.inserted;
      check.push_back(id);
      check.push_back(child);
    }
  }
  if (o.reroute) reroute_through_points(sk, points, tree, origin, o, tolerance, insert_before, st);
  return st;
}

}  // namespace treerecon

// Direct sampling and sweeping reconstruction of branch radii (fit.h, docs/fit.md).
#include "treerecon/fit/fit.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "treerecon/cloud/filters.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/error.h"
#include "treerecon/fit/circle_fit.h"
#include "treerecon/mesh/tube_mesher.h"

namespace treerecon {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// A reliable circle "keeps its measured radius" when the swept radius is within this share of
// it (issue #15's yardstick, fit/reliable_kept in the report).
constexpr double kKeptTolerance = 0.10;
constexpr std::size_t kVerdicts = static_cast<std::size_t>(SweepVerdict::Unsupported) + 1;
// Circle inliers: within max(spacing, kInlierFloor, kInlierRatio x r) of the circle.
constexpr double kInlierFloor = 0.003;
constexpr double kInlierRatio = 0.15;
constexpr double kMinRadiusSpacings = 2.0;

double median_of(std::vector<double> v) {
  if (v.empty()) return kNaN;
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  double med = v[m];
  if (v.size() % 2 == 0) med = 0.5 * (med + *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m)));
  return med;
}

// Per node: the frame of the axis that owns it (the root axis owns the root; a lateral owns
// every node after its junction).
struct NodeFrame {
  Eigen::Vector3d t = Eigen::Vector3d::UnitZ(), n = Eigen::Vector3d::UnitX();
};

std::vector<NodeFrame> node_frames(const Skeleton& s, const std::vector<Branch>& axes) {
  std::vector<NodeFrame> f(s.size());
  for (const Branch& a : axes) {
    if (a.nodes.size() < 2) continue;
    std::vector<Eigen::Vector3d> p;
    p.reserve(a.nodes.size());
    for (int id : a.nodes) p.push_back(s.node(id).position);
    const Eigen::Vector3d t0 = (p[1] - p[0]).normalized();
    const Eigen::Vector3d e = std::abs(t0.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    const std::vector<TubeFrame> fr = parallel_transport_frames(p, e);
    for (std::size_t k = a.parent_branch >= 0 ? 1 : 0; k < a.nodes.size(); ++k) {
      f[static_cast<std::size_t>(a.nodes[k])] = {fr[k].tangent, fr[k].normal};
    }
  }
  return f;
}

struct SliceWork {
  FitSlice slice;
  // The circle's inliers (projected onto the cutting plane, local coordinates) and the plane's
  // normal: the slice's points that both residuals are measured on (the direct circle's centre
  // and radius, the swept cylinder's axis and radius).
  std::vector<Eigen::Vector3d> inliers;
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
};

// Points of the slab around the plane (c, t) within distance d of c, in plane coordinates.
void gather(const KdTree& tree, const Eigen::Vector3d& c, const NodeFrame& f, double d, double h,
            std::vector<KdTree::Match>& scratch, std::vector<Eigen::Vector2d>& out) {
  out.clear();
  const std::vector<Eigen::Vector3f>& pts = tree.points();
  const Eigen::Vector3f cf = c.cast<float>();
  tree.radius(cf, static_cast<float>(d), scratch, false);
  const Eigen::Vector3d b = f.t.cross(f.n);
  for (const KdTree::Match& m : scratch) {
    const Eigen::Vector3d q = (pts[m.first] - cf).cast<double>();
    if (std::abs(q.dot(f.t)) > h) continue;
    out.emplace_back(q.dot(f.n), q.dot(b));
  }
}

SliceWork sample_node(const KdTree& tree, const Eigen::Vector3d& c, const NodeFrame& f, double h, double spacing,
                      const FitOptions& o, std::uint64_t seed) {
  SliceWork w;
  w.slice.center = c;
  std::vector<KdTree::Match> scratch;
  std::vector<Eigen::Vector2d> plane;
  CircleFitOptions co;
  co.ransac_iterations = o.ransac_iterations;
  co.inlier_distance = std::max(spacing, kInlierFloor);
  co.inlier_ratio = kInlierRatio;
  // The smallest circle the points resolve: kMinRadiusSpacings point spacings, not 2 x the
  // inlier floor (a 1 cm stem scanned at 2 mm spacing, the labelled sapling, had no circle).
  co.min_radius_over_threshold = kMinRadiusSpacings * spacing / co.inlier_distance;
  co.min_points = o.min_points;
  co.min_coverage = o.min_coverage;
  co.seed = seed;
  double d = o.sample_distance;
  if (!(d > 0)) {
    // Adaptive: a few times the distance to the 5th nearest point (about the radius when the
    // node is inside the branch), at least 8 spacings.
    std::uint32_t idx[5];
    float sq[5];
    const std::size_t k = tree.knn(c.cast<float>(), 5, idx, sq);
    if (k == 0) return w;
    d = std::max(3.0 * std::sqrt(static_cast<double>(sq[k - 1])), 5.0 * spacing);
  }
  gather(tree, c, f, d, h, scratch, plane);
  Eigen::Vector3d plane_origin = c;  // the point plane coordinates are relative to
  w.slice.points = plane.size();
  co.max_radius = d;
  co.max_center_offset = 0.75 * d;
  std::optional<CircleFit> fit = fit_circle(plane, co);
  // The node must lie inside its cross-section (or just outside it): a circle elsewhere in the
  // ball belongs to another branch.
  if (!fit || fit->center.norm() > fit->radius + 2.0 * co.inlier_distance) return w;
  const Eigen::Vector3d b = f.t.cross(f.n);
  Eigen::Vector3d centre = c + fit->center.x() * f.n + fit->center.y() * b;
  if (!(o.sample_distance > 0)) {
    // Second round around the fitted centre, with a ball just larger than the circle, so points
    // of neighbouring branches drop out.
    const double thr = std::max(co.inlier_distance, co.inlier_ratio * fit->radius);
    const double d2 = std::min(d, 1.5 * fit->radius + 2.0 * thr);
    std::vector<Eigen::Vector2d> plane2;
    gather(tree, centre, f, d2, h, scratch, plane2);
    CircleFitOptions co2 = co;
    co2.max_radius = d2;
    co2.max_center_offset = 0.5 * fit->radius + thr;
    std::optional<CircleFit> fit2 = fit_circle(plane2, co2);
    if (fit2) {
      plane_origin = centre;
      centre += fit2->center.x() * f.n + fit2->center.y() * b;
      fit = std::move(fit2);
      plane = std::move(plane2);
      w.slice.points = plane.size();
    }
  }
  {
    // Points well inside the circle (more than 2 inlier bands in from it): bark is a shell, a
    // clump of twigs or foliage fills its circle (reliable_circle()).
    const double band = 2.0 * std::max(co.inlier_distance, co.inlier_ratio * fit->radius);
    std::size_t inside = 0;
    for (const Eigen::Vector2d& q : plane) inside += (q - fit->center).norm() < fit->radius - band;
    w.slice.inside_share = plane.empty() ? 0.0 : static_cast<double>(inside) / static_cast<double>(plane.size());
  }
  w.slice.sampled = true;
  w.slice.direct_radius = fit->radius;
  w.slice.direct_residual = fit->residual;
  w.slice.coverage = fit->coverage;
  w.slice.inliers = fit->inliers;
  w.slice.center = centre;
  w.axis = f.t;
  w.inliers.reserve(fit->inlier_indices.size());
  for (const std::uint32_t i : fit->inlier_indices) w.inliers.push_back(plane_origin + plane[i].x() * f.n + plane[i].y() * b);
  return w;
}

// Nodes whose circle was not kept, onto its arc (FitOptions::recentre_arcs): the circle of the
// swept radius r fitted to the circle's inliers (centre only, fit_circle_centre) gives a shift in
// the cutting plane, at most arc_shift x r, taken when it lowers the mean |rho_i - r| of those
// points. Along each axis the shifts of the nodes that have a say (these arcs: theirs,
// median-smoothed over `window` nodes; kept circles: none, or with refit_kept_centres the same
// fit of their own circle's inliers, not smoothed) are interpolated by arc length between
// them, fading to nothing over `window` nodes beyond the first and last. Slices inside another
// branch or unsupported by the node's own points say nothing of this node. Returns the count of
// nodes moved.
std::size_t recentre_on_arcs(Skeleton& swept, const std::vector<FitSlice>& slices, const std::vector<SliceWork>& work,
                             const std::vector<Branch>& axes, const FitOptions& o, double spacing) {
  const std::size_t w = static_cast<std::size_t>(std::max(o.window, 1));
  std::size_t moved = 0;
  for (const Branch& axis : axes) {
    const std::size_t first = axis.parent_branch >= 0 ? 1 : 0;
    if (axis.nodes.size() <= first) continue;
    const std::size_t m = axis.nodes.size() - first;
    auto id_of = [&](std::size_t k) { return axis.nodes[first + k]; };
    std::vector<double> s(m, 0.0);
    for (std::size_t k = 1; k < m; ++k) s[k] = s[k - 1] + (swept.node(id_of(k)).position - swept.node(id_of(k - 1)).position).norm();
    std::vector<Eigen::Vector3d> raw(m, Eigen::Vector3d::Zero());
    std::vector<std::size_t> known;
    for (std::size_t k = 0; k < m; ++k) {
      const std::size_t id = static_cast<std::size_t>(id_of(k));
      const FitSlice& sl = slices[id];
      if (!sl.sampled) continue;
      if (sl.consistent && !o.refit_kept_centres) {
        known.push_back(k);  // a kept circle: the node is at its centre already
        continue;
      }
      if (sl.verdict == SweepVerdict::InsideBranch || sl.verdict == SweepVerdict::Unsupported) continue;
      const SliceWork& wk = work[id];
      const double r = sl.swept_radius;
      known.push_back(k);
      // A kept circle's node sits on its centre, but the swept radius is the axis' smoothed one,
      // not the circle's: on a short arc a centre and a radius fitted together trade off, so the
      // circle's centre with another radius misses the arc (fit_bench BM_SliceFloor, 90 degree
      // arcs: 2 x the direct residual). Its centre is refitted with the swept radius too.
      if (wk.inliers.size() < o.min_points || !(r > 0)) continue;
      const Eigen::Vector3d& p = swept.node(static_cast<int>(id)).position;
      const Eigen::Vector3d n = wk.axis.unitOrthogonal(), b = wk.axis.cross(n);
      std::vector<Eigen::Vector2d> q;
      q.reserve(wk.inliers.size());
      for (const Eigen::Vector3d& x : wk.inliers) q.emplace_back((x - p).dot(n), (x - p).dot(b));
      const Eigen::Vector3d dc = sl.center - p;
      const double inlier = std::max(spacing, kInlierFloor);
      const double huber = std::min(std::max(inlier, kInlierRatio * r), 3.0 * inlier);
      const std::optional<CentreFit> cf = fit_circle_centre(q, r, Eigen::Vector2d::Zero(), {dc.dot(n), dc.dot(b)}, huber);
      if (!cf) continue;
      Eigen::Vector2d c = cf->center;
      const double limit = o.arc_shift * r;
      if (c.norm() > limit) c *= limit / c.norm();
      double before = 0, after = 0;
      for (const Eigen::Vector2d& x : q) {
        before += std::abs(x.norm() - r);
        after += std::abs((x - c).norm() - r);
      }
      if (after < before) raw[k] = c.x() * n + c.y() * b;
    }
    if (known.empty()) continue;
    std::vector<Eigen::Vector3d> shift(m, Eigen::Vector3d::Zero());
    for (std::size_t q = 0; q < known.size(); ++q) {
      // A kept circle's node follows its own circle, not the median of its window's shifts
      // (which moved kept nodes off their own circles).
      if (slices[static_cast<std::size_t>(id_of(known[q]))].consistent) {
        shift[known[q]] = raw[known[q]];
        continue;
      }
      std::vector<double> cx, cy, cz;
      for (std::size_t j : known) {
        if ((j > known[q] ? j - known[q] : known[q] - j) > w) continue;
        cx.push_back(raw[j].x());
        cy.push_back(raw[j].y());
        cz.push_back(raw[j].z());
      }
      shift[known[q]] = {median_of(cx), median_of(cy), median_of(cz)};
    }
    for (std::size_t q = 0; q + 1 < known.size(); ++q) {
      const std::size_t a = known[q], b = known[q + 1];
      for (std::size_t k = a + 1; k < b; ++k) {
        const double u = (s[k] - s[a]) / std::max(s[b] - s[a], 1e-12);
        shift[k] = (1.0 - u) * shift[a] + u * shift[b];
      }
    }
    const double fade = static_cast<double>(w + 1);
    for (std::size_t k = 0; k < known.front(); ++k) {
      shift[k] = std::max(0.0, 1.0 - static_cast<double>(known.front() - k) / fade) * shift[known.front()];
    }
    for (std::size_t k = known.back() + 1; k < m; ++k) {
      shift[k] = std::max(0.0, 1.0 - static_cast<double>(k - known.back()) / fade) * shift[known.back()];
    }
    for (std::size_t k = 0; k < m; ++k) {
      if (shift[k].squaredNorm() == 0.0) continue;
      swept.node(id_of(k)).position += shift[k];
      ++moved;
    }
  }
  return moved;
}

// Edge length in the subtree of every node (the length the node "carries").
std::vector<double> subtree_length(const Skeleton& s) {
  std::vector<double> len(s.size(), 0.0);
  const std::vector<int> order = s.preorder();
  for (auto it = order.rbegin(); it != order.rend(); ++it) {
    const SkeletonNode& n = s.node(*it);
    if (n.parent >= 0) {
      len[static_cast<std::size_t>(n.parent)] += len[static_cast<std::size_t>(*it)] +
                                                  (n.position - s.node(n.parent).position).norm();
    }
  }
  return len;
}

// Skeleton nodes searched per point for its nearest edge (each node's edge to its parent):
// enough that the nearest edge is among them wherever the node spacing is even.
constexpr std::size_t kAxisCandidates = 6;
// At most this many points feed the axis distances (a fixed stride above it): the medians of a
// few hundred points per node do not change with more.
constexpr std::size_t kAxisMaxPoints = 400000;

// FitSlice::axis_radius / axis_points for every node. A point belongs to its nearest skeleton
// edge, and on it to the nearer end; its distance to the edge counts only when it projects
// inside the edge (a point past a tip says nothing of the radius there). This is the Voronoi
// partition of the points by the skeleton (the assignment of Xu et al. 2007, sec. 3.3), and the
// median distance is the radius of the cylinder that explains those points in L1.
void axis_distance_radii(const KdTree& cloud_tree, const Skeleton& s, std::vector<FitSlice>& slices) {
  const std::size_t nn = s.size();
  if (nn < 2) return;
  std::vector<Eigen::Vector3f> node_pts(nn);
  for (std::size_t i = 0; i < nn; ++i) node_pts[i] = s.node(static_cast<int>(i)).position.cast<float>();
  const KdTree node_tree(node_pts);
  const std::vector<Eigen::Vector3f>& pts = cloud_tree.points();
  const std::size_t stride = std::max<std::size_t>(1, pts.size() / kAxisMaxPoints);
  const std::size_t m = (pts.size() + stride - 1) / stride;
  std::vector<std::uint32_t> owner(m, std::numeric_limits<std::uint32_t>::max());
  std::vector<float> dist(m, 0.0f);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m, 1024), [&](const tbb::blocked_range<std::size_t>& range) {
    std::uint32_t idx[kAxisCandidates];
    float sq[kAxisCandidates];
    for (std::size_t q = range.begin(); q < range.end(); ++q) {
      const Eigen::Vector3f& p = pts[q * stride];
      const std::size_t k = node_tree.knn(p, kAxisCandidates, idx, sq);
      float best = std::numeric_limits<float>::infinity();
      for (std::size_t c = 0; c < k; ++c) {
        const int j = static_cast<int>(idx[c]);
        const int pj = s.node(j).parent;
        if (pj < 0) continue;
        const Eigen::Vector3f a = node_pts[static_cast<std::size_t>(j)], b = node_pts[static_cast<std::size_t>(pj)];
        const Eigen::Vector3f d = b - a;
        const float l2 = d.squaredNorm();
        const float u = l2 > 0 ? (p - a).dot(d) / l2 : 0.0f;
        const float e = (a + std::clamp(u, 0.0f, 1.0f) * d - p).norm();
        if (e < best) {
          best = e;
          const bool inside = u >= 0.0f && u <= 1.0f;
          owner[q] = inside ? static_cast<std::uint32_t>(u < 0.5f ? j : pj) : std::numeric_limits<std::uint32_t>::max();
          dist[q] = e;
        }
      }
    }
  });
  // Bucket by node (counting sort), then one median per node.
  std::vector<std::size_t> start(nn + 1, 0);
  for (std::uint32_t o : owner) {
    if (o < nn) ++start[o + 1];
  }
  for (std::size_t i = 0; i < nn; ++i) start[i + 1] += start[i];
  std::vector<float> bucket(start[nn]);
  {
    std::vector<std::size_t> fill(start.begin(), start.end() - 1);
    for (std::size_t q = 0; q < m; ++q) {
      if (owner[q] < nn) bucket[fill[owner[q]]++] = dist[q];
    }
  }
  for (std::size_t i = 0; i < nn; ++i) {
    const auto b = bucket.begin() + static_cast<std::ptrdiff_t>(start[i]);
    const auto e = bucket.begin() + static_cast<std::ptrdiff_t>(start[i + 1]);
    slices[i].axis_points = static_cast<std::size_t>(e - b);
    if (b == e) continue;
    const auto mid = b + (e - b) / 2;
    std::nth_element(b, mid, e);
    slices[i].axis_radius = static_cast<double>(*mid);
    const auto quarter = b + (e - b) / 4;
    std::nth_element(b, quarter, mid);
    slices[i].axis_inner = static_cast<double>(*quarter);
    const auto outer = mid + (e - mid) * 4 / 5;  // the 90th percentile
    std::nth_element(mid, outer, e);
    slices[i].axis_outer = static_cast<double>(*outer);
  }
}

}  // namespace

const char* sweep_verdict_name(SweepVerdict v) {
  switch (v) {
    case SweepVerdict::Unsampled: return "unsampled";
    case SweepVerdict::Kept: return "kept";
    case SweepVerdict::InsideBranch: return "inside_branch";
    case SweepVerdict::Isolated: return "isolated";
    case SweepVerdict::Incoherent: return "incoherent";
    case SweepVerdict::AbovePipe: return "above_pipe";
    case SweepVerdict::TooThick: return "too_thick";
    case SweepVerdict::Unsupported: return "unsupported";
  }
  return "?";
}

ResidualStats residual_stats(std::vector<double> v) {
  ResidualStats r;
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  r.count = v.size();
  if (v.empty()) return r;
  double sum = 0;
  for (double x : v) sum += x;
  r.mean = sum / static_cast<double>(v.size());
  r.max = *std::max_element(v.begin(), v.end());
  r.min = *std::min_element(v.begin(), v.end());
  r.median = median_of(std::move(v));
  return r;
}

namespace {

// L1 antitone regression: x_0 >= x_1 >= ... minimising sum |x_i - y_i|, by pool-adjacent-
// violators with block medians (Robertson, Wright and Dykstra 1988, ch. 1). A short stretch of
// low (or high) samples is outvoted by the longer run after (or before) it instead of dragging
// everything behind it down, as a running clamp does.
std::vector<double> antitone_l1(const std::vector<double>& y) {
  struct Block {
    std::size_t begin, end;
    double value;
  };
  std::vector<Block> blocks;
  blocks.reserve(y.size());
  for (std::size_t i = 0; i < y.size(); ++i) {
    blocks.push_back({i, i + 1, y[i]});
    while (blocks.size() >= 2 && blocks[blocks.size() - 2].value < blocks.back().value) {
      const std::size_t b = blocks[blocks.size() - 2].begin, e = blocks.back().end;
      blocks.pop_back();
      // The lower median: a tie between a thick and a thin stretch keeps the thin one (the
      // method's conservative choice).
      std::vector<double> v(y.begin() + static_cast<std::ptrdiff_t>(b), y.begin() + static_cast<std::ptrdiff_t>(e));
      const std::size_t mid = (v.size() - 1) / 2;
      std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
      blocks.back() = {b, e, v[mid]};
    }
  }
  std::vector<double> x(y.size());
  for (const Block& b : blocks) std::fill(x.begin() + static_cast<std::ptrdiff_t>(b.begin), x.begin() + static_cast<std::ptrdiff_t>(b.end), b.value);
  return x;
}

double point_segment(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d d = b - a;
  const double l2 = d.squaredNorm();
  const double u = l2 > 0 ? std::clamp((p - a).dot(d) / l2, 0.0, 1.0) : 0.0;
  return (a + u * d - p).norm();
}

}  // namespace

bool reliable_circle(const FitSlice& sl, const FitOptions& o, double noise) {
  return sl.sampled && sl.direct_residual <= o.reliable_residual * sl.direct_radius &&
         sl.coverage >= o.reliable_coverage && sl.direct_residual <= o.reliable_noise * noise &&
         sl.inside_share <= o.reliable_inside;
}

double scan_noise(const Skeleton& skeleton, const std::vector<FitSlice>& slices, const FitOptions& o) {
  auto fits = [&](const FitSlice& sl) {
    return sl.sampled && sl.direct_residual <= o.reliable_residual * sl.direct_radius && sl.coverage >= o.reliable_coverage;
  };
  // The stem's lowest fifth (at least its first 5 such slices): the bark every scan of a tree
  // sees best. In a crown, most circles that pass the relative test are of foliage and twigs.
  std::vector<double> res;
  const std::vector<Branch> axes = skeleton.axes();
  if (!axes.empty() && slices.size() == skeleton.size()) {
    const std::vector<int>& stem = axes.front().nodes;
    double len = 0;
    for (std::size_t k = 1; k < stem.size(); ++k) len += (skeleton.node(stem[k]).position - skeleton.node(stem[k - 1]).position).norm();
    double s_k = 0;
    for (std::size_t k = 0; k < stem.size(); ++k) {
      if (k > 0) s_k += (skeleton.node(stem[k]).position - skeleton.node(stem[k - 1]).position).norm();
      const FitSlice& sl = slices[static_cast<std::size_t>(stem[k])];
      if (s_k > 0.2 * len && res.size() >= 5) break;
      if (fits(sl)) res.push_back(sl.direct_residual);
    }
  }
  if (res.empty()) {
    for (const FitSlice& sl : slices) {
      if (fits(sl)) res.push_back(sl.direct_residual);
    }
  }
  return res.empty() ? INFINITY : median_of(std::move(res));
}

Skeleton sweep_radii(const Skeleton& skeleton, std::vector<FitSlice>& slices, const FitOptions& o) {
  if (slices.size() != skeleton.size()) throw InternalError("sweep", "one slice per node expected");
  Skeleton out = skeleton;
  if (skeleton.empty()) return out;
  const std::vector<Branch> axes = skeleton.axes();
  const std::vector<double> carried = subtree_length(skeleton);
  const std::size_t w = static_cast<std::size_t>(std::max(o.window, 1));
  const double noise = scan_noise(skeleton, slices, o);
  std::vector<double> r(skeleton.size(), kNaN);
  // Whether the axis distances were measured (fit_skeleton; not for hand-made slices): then a
  // circle at a node that owns (almost) no points is of other branches' points.
  const bool points_measured =
      std::any_of(slices.begin(), slices.end(), [](const FitSlice& sl) { return sl.axis_points > 0; });
  // The node's own points form a shell around its axis (FitSlice::axis_radius is a radius).
  auto shell = [&](const FitSlice& sl) {
    return sl.axis_points >= o.min_axis_points && std::isfinite(sl.axis_radius) &&
           sl.axis_inner >= o.axis_shell * sl.axis_radius;
  };
  // Swept tubes so far (axes are listed parents first): the nodes in a k-d tree (input
  // positions relative to the root, float), their recentred edges tested exactly.
  const Eigen::Vector3d origin = skeleton.node(skeleton.root()).position;
  std::vector<Eigen::Vector3f> node_pts(skeleton.size());
  double max_edge = 0;
  for (std::size_t i = 0; i < skeleton.size(); ++i) {
    const SkeletonNode& n = skeleton.node(static_cast<int>(i));
    node_pts[i] = (n.position - origin).cast<float>();
    if (n.parent >= 0) max_edge = std::max(max_edge, (n.position - skeleton.node(n.parent).position).norm());
  }
  const KdTree node_tree(node_pts);
  double max_swept = 0;
  std::vector<KdTree::Match> near;
  // A lateral's node inside a swept tube (its parent's, or a sibling's that the skeleton
  // duplicated): its slice cuts that branch's surface, not its own.
  auto inside_swept = [&](const Eigen::Vector3d& p) {
    // A recentred node moved by at most its radius: search 2 r_max + the longest edge away.
    node_tree.radius((p - origin).cast<float>(), static_cast<float>(2.0 * max_swept + max_edge), near, false);
    for (const KdTree::Match& mt : near) {
      const int j = static_cast<int>(mt.first);
      const double rj = r[static_cast<std::size_t>(j)];
      if (!std::isfinite(rj)) continue;
      const int pj = skeleton.node(j).parent;
      if (pj >= 0 && std::isfinite(r[static_cast<std::size_t>(pj)])) {
        if (point_segment(p, out.node(j).position, out.node(pj).position) < std::max(rj, r[static_cast<std::size_t>(pj)])) return true;
      } else if ((p - out.node(j).position).norm() < rj) {
        return true;
      }
    }
    return false;
  };
  for (const Branch& axis : axes) {
    const std::vector<int>& nodes = axis.nodes;
    const bool lateral = axis.parent_branch >= 0;
    const std::size_t first = lateral ? 1 : 0;
    if (nodes.size() <= first) continue;
    const std::size_t m = nodes.size() - first;
    auto slice = [&](std::size_t k) -> FitSlice& { return slices[static_cast<std::size_t>(nodes[first + k])]; };
    auto pos = [&](std::size_t k) -> const Eigen::Vector3d& { return skeleton.node(nodes[first + k]).position; };
    std::vector<double> s(m, 0.0);  // arc length
    for (std::size_t k = 1; k < m; ++k) s[k] = s[k - 1] + (pos(k) - pos(k - 1)).norm();
    const int junction = nodes[0];
    const double parent_r = lateral ? r[static_cast<std::size_t>(junction)] : INFINITY;
    // A lateral is at most as thick as its parent just before the junction (when the skeleton
    // labels a stem's continuation a lateral, that is the stem's radius).
    double cap = INFINITY;
    if (lateral) {
      const int before = skeleton.node(junction).parent;
      cap = std::max(parent_r, before >= 0 && std::isfinite(r[static_cast<std::size_t>(before)])
                                   ? r[static_cast<std::size_t>(before)]
                                   : parent_r);
    }
    // The pipe model's radius at each node of a lateral (r^2 proportional to the length carried,
    // Shinozaki et al. 1964), for axes with too few samples of their own.
    // The length carried by node k and the edge into it.
    auto carried_at = [&](std::size_t k) {
      const int id = nodes[first + k];
      const int up = skeleton.node(id).parent;
      return std::max(carried[static_cast<std::size_t>(id)] + (up >= 0 ? (pos(k) - skeleton.node(up).position).norm() : 0.0), 1e-12);
    };
    std::vector<double> pipe(m, INFINITY);
    if (lateral) {
      const double total = std::max(carried[static_cast<std::size_t>(junction)], 1e-12);
      for (std::size_t k = 0; k < m; ++k) pipe[k] = parent_r * std::sqrt(std::clamp(carried_at(k) / total, 0.0, 1.0));
    }
    std::vector<double> y(m, kNaN);
    for (std::size_t k = 0; k < m; ++k) {
      FitSlice& sl = slice(k);
      sl.consistent = false;
      sl.added = false;
      sl.verdict = SweepVerdict::Unsampled;
      if (!sl.sampled || !std::isfinite(sl.direct_radius)) continue;
      if (lateral && inside_swept(pos(k))) {
        sl.verdict = SweepVerdict::InsideBranch;
        continue;
      }
      if (points_measured && (sl.axis_points < o.min_axis_points ||
                              sl.direct_radius > o.circle_support * sl.axis_outer + o.support_margin)) {
        sl.verdict = SweepVerdict::Unsupported;
        continue;
      }
      y[k] = sl.direct_radius;
    }
    // A reliable sample: the circle fits its points well (mean |r_i - r| at most
    // reliable_residual x r: the radius is well above the noise) over at least
    // reliable_coverage of the circle, near the bark's noise.
    auto reliable = [&](std::size_t k) { return reliable_circle(slice(k), o, noise); };
    // A circle that passes every reliability test but the coverage: a one-sided arc that fits
    // the bark within its noise (fit_bench BM_SliceFloor: on 90-180 degree arcs with 3-10 mm
    // noise its radius is within 4 % of the truth, while the axis distances to a skeleton off
    // towards the scanned side read 20-43 % short).
    auto tight_arc = [&](std::size_t k) {
      const FitSlice& sl = slice(k);
      return o.trust_arcs && sl.sampled && sl.direct_residual <= o.reliable_residual * sl.direct_radius &&
             sl.direct_residual <= o.reliable_noise * noise && sl.inside_share <= o.reliable_inside;
    };
    // Coherence with the axis' own samples: within the tolerance of the median of the samples up
    // to `window` nodes away, and at least one of them agrees. A reliable sample is judged by the
    // reliable ones only: on real scans the circles around it are often of foliage, twigs or a
    // second wall, and their median would outvote the one circle that fits the bark. A reliable
    // sample with only unreliable ones near it is coherent. A sample with no other sample in
    // its window is isolated (used by the method's rule on axes that are not measured).
    std::vector<std::size_t> coherent, isolated, near_median;
    for (std::size_t k = 0; k < m; ++k) {
      if (!std::isfinite(y[k])) continue;
      const bool rel = reliable(k);
      std::vector<double> win;
      const std::size_t lo = k >= w ? k - w : 0, hi = std::min(m - 1, k + w);
      std::size_t agree = 0, others = 0;
      for (std::size_t j = lo; j <= hi; ++j) {
        if (!std::isfinite(y[j])) continue;
        if (j != k) ++others;
        if (rel && j != k && !reliable(j)) continue;
        win.push_back(y[j]);
        if (j != k && std::abs(y[j] - y[k]) <= o.consistency * y[k]) ++agree;
      }
      const double med = median_of(win);
      if (std::abs(y[k] - med) <= o.consistency * med) near_median.push_back(k);
      if (others == 0) {
        isolated.push_back(k);
        slice(k).verdict = SweepVerdict::Isolated;
        continue;
      }
      if (std::abs(y[k] - med) <= o.consistency * med && (agree > 0 || (rel && win.size() == 1))) {
        coherent.push_back(k);
      } else {
        slice(k).verdict = SweepVerdict::Incoherent;
      }
    }
    const std::size_t trusted = static_cast<std::size_t>(std::count_if(coherent.begin(), coherent.end(), reliable));
    // An axis with enough reliable coherent samples is measured: judged on its own samples and
    // fitted by the L1 antitone regression. Otherwise (sparse or noisy scans: the circles are
    // not to be trusted) the method's conservative rules: the pipe test for laterals and the
    // running base-to-tip clamp.
    const bool measured = trusted >= o.min_axis_samples;
    std::vector<std::size_t> known;
    if (measured) {
      // Enough reliable samples of its own: the axis is judged on its coherent samples alone.
      known = coherent;
    } else {
      // Otherwise the method's rule: samples within the tolerance of their window's median
      // (a lone one included); a lateral's must also be consistent with the parent: a reliable
      // one at most (1 + consistency) x the parent's radius, another at most pipe_tolerance x
      // the pipe model's radius at its node.
      known = near_median;
      known.erase(std::remove_if(known.begin(), known.end(),
                                 [&](std::size_t k) {
                                   // A reliable circle is held to its parent's radius only (the pipe model
                                   // rests on the skeleton's lengths, which real crowns get wrong).
                                   const double limit = reliable(k) || tight_arc(k) ? (1.0 + o.consistency) * cap
                                                                                   : o.pipe_tolerance * pipe[k];
                                   if (!lateral || y[k] <= limit) return false;
                                   slice(k).verdict = SweepVerdict::AbovePipe;
                                   return true;
                                 }),
                  known.end());
    }
    // Radii do not grow towards the tips: a sample far above the axis' upper bound is not of this
    // branch (foliage, a neighbour). The bound: a lateral's parent just before the junction; the
    // stem's base: the median of its first 2 window + 1 reliable kept samples (the first three
    // kept ones when none is reliable). The lowest slices of a scan are often cut by the ground
    // or the crop, so fewer would let two bad ones set the bound.
    double bound = cap;
    if (!lateral && !known.empty()) {
      std::vector<double> base;
      for (std::size_t k : known) {
        if (base.size() == 2 * w + 1) break;
        if (reliable(k)) base.push_back(y[k]);
      }
      if (base.empty()) {
        for (std::size_t q = 0; q < std::min<std::size_t>(3, known.size()); ++q) base.push_back(y[known[q]]);
      }
      bound = median_of(base);
    }
    known.erase(std::remove_if(known.begin(), known.end(),
                               [&](std::size_t k) {
                                 if (!measured || y[k] <= (1.0 + o.consistency) * bound) return false;
                                 slice(k).verdict = SweepVerdict::TooThick;
                                 return true;
                               }),
                known.end());
    std::vector<double> v(m);
    const double tip = std::isfinite(parent_r) ? std::min(o.tip_radius, parent_r) : o.tip_radius;
    // Each listed sample smoothed by the median of the listed ones within the window (so the
    // sweep below does not ratchet down on noise).
    auto smoothed = [&](const std::vector<std::size_t>& list) {
      std::vector<double> out_v(list.size());
      for (std::size_t q = 0; q < list.size(); ++q) {
        std::vector<double> win;
        for (std::size_t j : list) {
          const std::size_t gap = j > list[q] ? j - list[q] : list[q] - j;
          if (gap <= w) win.push_back(y[j]);
        }
        out_v[q] = median_of(win);
      }
      return out_v;
    };
    // v at the listed nodes from `values`; linear in arc length between them, the first value
    // before them, a linear taper to the tip radius after the last one. Nodes before `from` stay.
    auto fill = [&](const std::vector<std::size_t>& list, const std::vector<double>& values, std::size_t from) {
      for (std::size_t q = 0; q < list.size(); ++q) v[list[q]] = values[q];
      for (std::size_t k = from; k < list.front(); ++k) v[k] = values.front();
      for (std::size_t q = 0; q + 1 < list.size(); ++q) {
        const std::size_t a = list[q], b = list[q + 1];
        for (std::size_t k = a + 1; k < b; ++k) v[k] = v[a] + (s[k] - s[a]) / std::max(s[b] - s[a], 1e-12) * (v[b] - v[a]);
      }
      const std::size_t last = list.back();
      const double end_r = std::min(tip, v[last]);
      for (std::size_t k = last + 1; k < m; ++k) {
        v[k] = v[last] + (s[k] - s[last]) / std::max(s[m - 1] - s[last], 1e-12) * (end_r - v[last]);
      }
    };
    if (known.empty()) {
      // No sample: the pipe model from the parent (r^2 proportional to the carried length).
      double base = std::isfinite(parent_r) ? parent_r : 10.0 * o.tip_radius;
      if (lateral) base = std::min(pipe[0], o.child_ratio * parent_r);
      base = std::max(base, tip);
      const double len = s.back();
      for (std::size_t k = 0; k < m; ++k) {
        v[k] = len > 0 ? base + (tip - base) * s[k] / len : base;
        slice(k).added = true;
      }
    } else if (!measured) {
      // The same L1 antitone fit as a measured axis (at most the cap), not the method's running
      // clamp: that clamp sets a sample thicker than its (already clamped) predecessor to 0.85 x
      // it, node after node, so one thin slice low on a stem took the rest of it down to
      // micrometres (treels_spruce: 7 cm at the base, 10 um at 3 m; issue #15).
      std::vector<double> fitted = antitone_l1(smoothed(known));
      for (double& x : fitted) x = std::max(std::min(x, cap), tip);
      fill(known, fitted, 0);
      if (lateral && v[0] > parent_r) {
        for (double& x : v) x = std::min(x, o.child_ratio * parent_r);  // at most 0.85 x the parent
      }
    } else {
      // A measured axis: the closest non-increasing sequence (L1) to its smoothed samples, at
      // most the cap, so a stretch of bad samples shorter than the good run after it is
      // outvoted instead of dragging the rest of the axis down.
      std::vector<double> fit = antitone_l1(smoothed(known));
      for (double& x : fit) x = std::min(x, cap);
      // The measurement ends where reliable kept samples thin out (fewer than half the nodes of
      // a window: a stem entering a crown of foliage and junk circles). Beyond, the method's
      // conservative sweep from there.
      std::size_t end = known.size() - 1;
      auto dense = [&](std::size_t k) {
        const std::size_t lo = k >= 2 * w ? k - 2 * w : 0;
        std::size_t n = 0;
        for (std::size_t j : known) n += j >= lo && j <= k && reliable(j);
        return 2 * n >= k - lo + 1;
      };
      while (end > 0 && !dense(known[end])) --end;
      const std::vector<std::size_t> head(known.begin(), known.begin() + static_cast<std::ptrdiff_t>(end + 1));
      fill(head, std::vector<double>(fit.begin(), fit.begin() + static_cast<std::ptrdiff_t>(end + 1)), 0);
      if (end + 1 < known.size()) {
        // Past the measurement the circles are mostly of foliage and twigs around the axis (a
        // crown), often as thick as the last measured radius, so the method's clamp either holds
        // that radius or ratchets down on them. Only reliable circles (near the bark's noise)
        // no thicker than the last measured radius are kept there (the same L1 antitone fit);
        // after the last of them the taper is bounded by the pipe model from it (r^2
        // proportional to the length carried, Shinozaki et al. 1964) where the points do not
        // say otherwise (axis distances, below).
        const std::size_t anchor = known[end];
        std::vector<std::size_t> tail{anchor};
        for (std::size_t k : near_median) {
          // Reliable circles (near the bark's noise) past the measurement are the scan's word on
          // the radius: kept unless thicker than the measured radius (radii do not grow).
          if (k > anchor && reliable(k) && y[k] <= (1.0 + o.consistency) * v[anchor]) tail.push_back(k);
        }
        for (std::size_t q = end + 1; q < known.size(); ++q) slice(known[q]).verdict = SweepVerdict::Incoherent;
        known = head;
        known.insert(known.end(), tail.begin() + 1, tail.end());
        std::vector<double> values = smoothed(tail);
        values.front() = v[anchor];
        values = antitone_l1(values);
        for (double& x : values) x = std::min(x, v[anchor]);
        fill(tail, values, anchor);
        const std::size_t last = tail.back();
        for (std::size_t k = anchor + 1; k < m; ++k) {
          if (k > last) v[k] = std::min({v[k], v[last] * std::sqrt(std::clamp(carried_at(k) / carried_at(last), 0.0, 1.0)), v[k - 1]});
        }
      }
    }
    // Past the last kept circle (or along an axis with none), the pipe model and the taper are
    // guesses; where the axis still has points, their distances to it say what the scan
    // supports (FitSlice::axis_radius): smoothed by the window median, non-increasing (the same
    // L1 antitone fit), at most the last kept radius (a lateral without any: child_ratio x its
    // parent), then the taper after the last node with points.
    {
      // A node whose own points say its radius (not inside an already swept tube).
      auto has_evidence = [&](std::size_t k) {
        const FitSlice& sl = slice(k);
        return shell(sl) && sl.verdict != SweepVerdict::InsideBranch && !(lateral && inside_swept(pos(k)));
      };
      // The median axis radius of the listed nodes within `window` nodes of list[q].
      auto window_axis_radius = [&](const std::vector<std::size_t>& list, std::size_t q) {
        std::vector<double> win;
        for (std::size_t j : list) {
          if ((j > list[q] ? j - list[q] : list[q] - j) <= w) win.push_back(slice(j).axis_radius);
        }
        return median_of(win);
      };
      const bool any_kept = !known.empty();
      const std::size_t anchor = any_kept ? *std::max_element(known.begin(), known.end()) : 0;
      std::vector<std::size_t> ev;
      for (std::size_t k = any_kept ? anchor + 1 : 0; k < m; ++k) {
        if (has_evidence(k)) ev.push_back(k);
      }
      if (!ev.empty()) {
        const double upper = std::max(tip, any_kept ? v[anchor] : (lateral ? o.child_ratio * parent_r : INFINITY));
        std::vector<std::size_t> list;
        std::vector<double> values;
        if (any_kept) {
          list.push_back(anchor);
          values.push_back(v[anchor]);
        }
        for (std::size_t q = 0; q < ev.size(); ++q) {
          list.push_back(ev[q]);
          values.push_back(std::clamp(window_axis_radius(ev, q), tip, upper));
        }
        values = antitone_l1(values);
        fill(list, values, any_kept ? anchor : 0);
        for (std::size_t k = any_kept ? anchor + 1 : 0; k < m; ++k) slice(k).added = false;
      }
      // Between and before the kept circles the interpolation is a guess too: a node with shell
      // evidence takes it (window-median smoothed), within the radii of the kept nodes around it
      // (before the first: at most (1 + consistency) x its radius).
      if (any_kept) {
        std::vector<std::size_t> kept_sorted = known;
        std::sort(kept_sorted.begin(), kept_sorted.end());
        std::vector<bool> is_kept(m, false);
        for (std::size_t k : kept_sorted) is_kept[k] = true;
        std::vector<std::size_t> gap;
        for (std::size_t k = 0; k < anchor; ++k) {
          if (!is_kept[k] && has_evidence(k)) gap.push_back(k);
        }
        // (The bounds read kept nodes only, so the gap nodes can be set in place.)
        for (std::size_t q = 0; q < gap.size(); ++q) {
          const std::size_t k = gap[q];
          const auto after = std::upper_bound(kept_sorted.begin(), kept_sorted.end(), k);
          double lo = tip, hi = (1.0 + o.consistency) * v[*after];
          if (after != kept_sorted.begin()) {
            const double before = v[*std::prev(after)];
            lo = std::max(tip, std::min(before, v[*after]));
            hi = std::max(before, v[*after]);
          }
          v[k] = std::clamp(window_axis_radius(gap, q), std::min(lo, hi), hi);
        }
      }
    }
    for (std::size_t k : known) {
      slice(k).consistent = true;
      slice(k).verdict = SweepVerdict::Kept;
      // A reliable circle is the scan's word on the radius: the fit corrects outliers, it does
      // not replace a coherent measurement (issue #15: "the sweep exists to correct outliers").
      // From the coherence tolerance below the fitted radius up to kKeptTolerance above it (and
      // at most the cap) it is kept as measured. Not more above: a slice through a junction
      // reads the elongated section as a wider circle that fits well.
      if (reliable(k) && y[k] >= (1.0 - o.consistency) * v[k] && y[k] <= (1.0 + kKeptTolerance) * v[k] && y[k] <= cap) {
        v[k] = y[k];
      }
    }
    std::vector<std::size_t> centred;  // nodes moved to their circle centre
    for (std::size_t k = 0; k < m; ++k) {
      const int id = nodes[first + k];
      r[static_cast<std::size_t>(id)] = v[k];
      max_swept = std::max(max_swept, v[k]);
      slice(k).swept_radius = v[k];
      out.node(id).radius = v[k];
      if (slice(k).consistent && o.recenter) {
        // Move the node to the circle centre (limited, so a bad centre cannot drag it far).
        const Eigen::Vector3d shift = slice(k).center - skeleton.node(id).position;
        if (shift.norm() <= std::max(slice(k).direct_radius, 1e-9)) {
          out.node(id).position = slice(k).center;
          centred.push_back(k);
        }
      }
    }
    // The centre line between two centred nodes: the nodes between them move onto the line
    // through the two centres (by arc length) when that stays inside the branch, so a skeleton
    // that zigzags inside a thick stem (at junctions) does not add length, hence volume.
    for (std::size_t q = 0; o.recenter && q + 1 < centred.size(); ++q) {
      const std::size_t a = centred[q], b = centred[q + 1];
      const Eigen::Vector3d ca = out.node(nodes[first + a]).position, cb = out.node(nodes[first + b]).position;
      for (std::size_t k = a + 1; k < b; ++k) {
        const double u = (s[k] - s[a]) / std::max(s[b] - s[a], 1e-12);
        const Eigen::Vector3d p = ca + u * (cb - ca);
        if ((p - pos(k)).norm() <= 2.0 * v[k]) out.node(nodes[first + k]).position = p;
      }
    }
  }
  // A single-node skeleton has no axis.
  for (std::size_t i = 0; i < r.size(); ++i) {
    if (!std::isfinite(r[i])) {
      r[i] = slices[i].sampled ? slices[i].direct_radius : o.tip_radius;
      slices[i].swept_radius = r[i];
      out.node(static_cast<int>(i)).radius = r[i];
    }
  }
  return out;
}

FitResult fit_skeleton(const PointCloud& cloud, const Skeleton& skeleton, const FitOptions& o, Progress& progress,
                       Report& report, const std::string& cloud_source, const std::string& skeleton_source) {
  if (cloud.size() < 10) throw InputError(cloud_source, "too few points to fit (" + std::to_string(cloud.size()) + ")");
  if (skeleton.size() < 2) throw InputError(skeleton_source, "the skeleton needs at least two nodes");
  skeleton.validate(skeleton_source);
  if (o.min_points < 3) throw InputError("fit options", "min_points must be at least 3");
  if (!(o.child_ratio > 0 && o.child_ratio <= 1)) throw InputError("fit options", "child_ratio must be in (0, 1]");
  if (!(o.tip_radius > 0)) throw InputError("fit options", "tip radius must be positive");
  if (o.window < 1) throw InputError("fit options", "window must be at least 1");
  FitResult res;
  const auto t0 = std::chrono::steady_clock::now();
  // Work relative to the cloud's origin (float precision near the data).
  Skeleton local = skeleton;
  for (std::size_t i = 0; i < local.size(); ++i) local.node(static_cast<int>(i)).position -= cloud.origin();
  KdTree tree;
  {
    auto st = report.stage("fit/index");
    tree.build(cloud.positions());
  }
  const double spacing = std::max(estimate_spacing(tree, 2000, o.seed), 1e-6);
  res.spacing = spacing;
  const std::vector<Branch> axes = local.axes();
  // Slab: half the median edge, at least 1.5 spacings so thin twigs still get points.
  std::vector<double> edges;
  for (const SkeletonNode& n : local.nodes()) {
    if (n.parent >= 0) edges.push_back((n.position - local.node(n.parent).position).norm());
  }
  double h = o.slice_half_width;
  if (!(h > 0)) h = std::max(0.5 * median_of(edges), 1.5 * spacing);
  res.slice_half_width = h;
  const std::vector<NodeFrame> frames = node_frames(local, axes);
  std::vector<SliceWork> work(local.size());
  {
    auto st = report.stage("fit/sampling");
    progress.begin("fit: sampling cross-sections", local.size());
    auto run = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i) {
        work[i] = sample_node(tree, local.node(static_cast<int>(i)).position, frames[i], h, spacing, o,
                              o.seed * 0x9E3779B97F4A7C15ull + i + 1);
      }
      progress.update(hi);
    };
    if (o.parallel) {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, local.size(), 16),
                        [&](const tbb::blocked_range<std::size_t>& r) { run(r.begin(), r.end()); });
    } else {
      run(0, local.size());
    }
    progress.end();
  }
  const auto t1 = std::chrono::steady_clock::now();
  res.slices.resize(local.size());
  for (std::size_t i = 0; i < local.size(); ++i) res.slices[i] = work[i].slice;
  std::size_t sampled = 0;
  for (const FitSlice& s : res.slices) sampled += s.sampled;
  if (sampled == 0) {
    throw InputError(cloud_source, "no cross-section could be fitted at any of the " + std::to_string(local.size()) +
                                       " skeleton nodes (no branch surface near the skeleton: is " + skeleton_source +
                                       " from this cloud, in the same units?)");
  }
  {
    auto st = report.stage("fit/axis_distances");
    axis_distance_radii(tree, local, res.slices);
  }
  Skeleton swept;
  {
    auto st = report.stage("fit/sweeping");
    swept = sweep_radii(local, res.slices, o);
  }
  {
    // Second pass with cutting planes normal to the branch, not to the skeleton edge: where the
    // skeleton zigzags inside a thick stem (at junctions), the edge direction is off by tens of
    // degrees, so the first plane was oblique and cut an ellipse (a radius too large, a centre
    // off along the axis). The branch direction at a node: the chord between the axis nodes an
    // arc length of max(2 r, 2 edges) before and after it (r: the first sweep's radius). Nodes
    // whose direction turns by more than 10 degrees are sampled again; then the sweep re-runs.
    auto st = report.stage("fit/resampling");
    const double cos_limit = std::cos(10.0 * std::numbers::pi / 180.0);
    std::vector<std::size_t> redo;
    std::vector<NodeFrame> frames2 = frames;
    for (const Branch& a : axes) {
      const std::size_t n = a.nodes.size();
      if (n < 3) continue;
      std::vector<double> s(n, 0.0);
      for (std::size_t k = 1; k < n; ++k) s[k] = s[k - 1] + (local.node(a.nodes[k]).position - local.node(a.nodes[k - 1]).position).norm();
      const double edge = s.back() / static_cast<double>(n - 1);
      for (std::size_t k = a.parent_branch >= 0 ? 1 : 0; k < n; ++k) {
        const std::size_t id = static_cast<std::size_t>(a.nodes[k]);
        const double len = std::max(2.0 * res.slices[id].swept_radius, 2.0 * edge);
        std::size_t j0 = k, j1 = k;
        while (j0 > 0 && s[k] - s[j0] < len) --j0;
        while (j1 + 1 < n && s[j1] - s[k] < len) ++j1;
        const Eigen::Vector3d chord = local.node(a.nodes[j1]).position - local.node(a.nodes[j0]).position;
        if (!(chord.norm() > 1e-9)) continue;
        const Eigen::Vector3d t = chord.normalized();
        if (t.dot(frames[id].t) >= cos_limit) continue;
        Eigen::Vector3d nn = frames[id].n - frames[id].n.dot(t) * t;
        if (nn.norm() < 1e-6) nn = t.unitOrthogonal();
        frames2[id] = {t, nn.normalized()};
        redo.push_back(id);
      }
    }
    std::vector<SliceWork> first(redo.size());
    for (std::size_t q = 0; q < redo.size(); ++q) first[q] = work[redo[q]];
    auto run = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t q = lo; q < hi; ++q) {
        const std::size_t i = redo[q];
        work[i] = sample_node(tree, local.node(static_cast<int>(i)).position, frames2[i], h, spacing, o,
                              o.seed * 0x9E3779B97F4A7C15ull + i + 1);
      }
    };
    if (o.parallel) {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, redo.size(), 8),
                        [&](const tbb::blocked_range<std::size_t>& r) { run(r.begin(), r.end()); });
    } else {
      run(0, redo.size());
    }
    for (std::size_t q = 0; q < redo.size(); ++q) {
      const std::size_t i = redo[q];
      // Keep the first circle when the normal cut finds none (too few points on the new plane).
      if (work[i].slice.sampled || !res.slices[i].sampled) {
        work[i].slice.axis_radius = res.slices[i].axis_radius;
        work[i].slice.axis_points = res.slices[i].axis_points;
        work[i].slice.axis_inner = res.slices[i].axis_inner;
        work[i].slice.axis_outer = res.slices[i].axis_outer;
        res.slices[i] = work[i].slice;
      } else {
        work[i] = std::move(first[q]);
      }
    }
    res.resampled = redo.size();
    if (!redo.empty()) swept = sweep_radii(local, res.slices, o);
  }
  res.noise = scan_noise(local, res.slices, o);
  if (o.recenter && o.recentre_arcs) {
    // Positions only: measuring the axis distances again around the moved axis and sweeping
    // again moved the radii far where no circle is kept (docs/fit.md, rule 11).
    auto st = report.stage("fit/arcs");
    res.stats.arc_recentred = recentre_on_arcs(swept, res.slices, work, axes, o, spacing);
  }
  // Swept residuals over the same points as the direct ones (the circle's inliers), against the
  // final swept cylinder: |r_i - r_p| with r_i the point's distance to the swept axis (through the
  // node's final position, along the cutting plane's normal) and r_p the swept radius. For a
  // recentred node the axis passes through the circle's centre, so r_i is the direct rho_i; for
  // a node whose circle was not kept, the direct circle's centre is no part of the model.
  for (std::size_t i = 0; i < res.slices.size(); ++i) {
    FitSlice& s = res.slices[i];
    if (!s.sampled) continue;
    const Eigen::Vector3d& p = swept.node(static_cast<int>(i)).position;
    const Eigen::Vector3d& t = work[i].axis;
    double sum = 0;
    for (const Eigen::Vector3d& q : work[i].inliers) {
      const Eigen::Vector3d d = q - p;
      sum += std::abs((d - d.dot(t) * t).norm() - s.swept_radius);
    }
    s.swept_residual = work[i].inliers.empty() ? kNaN : sum / static_cast<double>(work[i].inliers.size());
  }
  const auto t2 = std::chrono::steady_clock::now();
  // Back to world coordinates.
  for (std::size_t i = 0; i < swept.size(); ++i) {
    swept.node(static_cast<int>(i)).position += cloud.origin();
    res.slices[i].center += cloud.origin();
    if (o.keep_inliers && res.slices[i].sampled) {
      res.slices[i].plane_normal = work[i].axis;
      res.slices[i].inlier_points = work[i].inliers;
      for (Eigen::Vector3d& q : res.slices[i].inlier_points) q += cloud.origin();
    }
  }
  res.skeleton = std::move(swept);
  // Statistics.
  FitStats& st = res.stats;
  st.nodes = res.slices.size();
  st.axes = axes.size();
  std::vector<double> sd, ss;
  for (const FitSlice& s : res.slices) {
    if (!s.sampled) continue;
    ++st.sampled;
    st.consistent += s.consistent;
    st.kept += s.consistent && std::abs(s.swept_radius - s.direct_radius) <= 0.05 * s.direct_radius;
    if (reliable_circle(s, o, res.noise)) {
      ++st.reliable;
      st.reliable_kept += std::abs(s.swept_radius - s.direct_radius) <= kKeptTolerance * s.direct_radius;
    }
    // A slice inside another branch's tube cut that branch: neither radius of its own node
    // describes its points, so it is left out of both tables (counted in fit/verdict/).
    if (s.verdict == SweepVerdict::InsideBranch) continue;
    sd.push_back(s.direct_residual);
    ss.push_back(s.swept_residual);
  }
  st.slice_direct = residual_stats(sd);
  st.slice_swept = residual_stats(ss);
  st.branch_mean_direct.assign(axes.size(), kNaN);
  st.branch_mean_swept.assign(axes.size(), kNaN);
  for (std::size_t a = 0; a < axes.size(); ++a) {
    const Branch& ax = axes[a];
    double d = 0, w = 0;
    std::size_t n = 0;
    bool added = true;
    for (std::size_t k = ax.parent_branch >= 0 ? 1 : 0; k < ax.nodes.size(); ++k) {
      const FitSlice& s = res.slices[static_cast<std::size_t>(ax.nodes[k])];
      added = added && s.added;
      if (!s.sampled || s.verdict == SweepVerdict::InsideBranch) continue;
      d += s.direct_residual;
      w += s.swept_residual;
      ++n;
    }
    st.added_axes += added;
    if (n > 0) {
      st.branch_mean_direct[a] = d / static_cast<double>(n);
      st.branch_mean_swept[a] = w / static_cast<double>(n);
    }
  }
  st.branch_direct = residual_stats(st.branch_mean_direct);
  st.branch_swept = residual_stats(st.branch_mean_swept);
  st.seconds_sampling = std::chrono::duration<double>(t1 - t0).count();
  st.seconds_sweeping = std::chrono::duration<double>(t2 - t1).count();
  // Trunk: a consistent sample in the lowest fifth of the stem.
  res.trunk_found = false;
  if (!axes.empty()) {
    const std::vector<int>& stem = axes.front().nodes;
    double len = 0;
    std::vector<double> s(stem.size(), 0.0);
    for (std::size_t k = 1; k < stem.size(); ++k) {
      len += (local.node(stem[k]).position - local.node(stem[k - 1]).position).norm();
      s[k] = len;
    }
    for (std::size_t k = 0; k < stem.size(); ++k) {
      if (s[k] <= 0.2 * len + 1e-12 && res.slices[static_cast<std::size_t>(stem[k])].consistent) res.trunk_found = true;
    }
  }
  return res;
}

namespace {

std::string pct(double a, double b) {
  char buf[32];
  if (!(a > 0)) return "-";
  std::snprintf(buf, sizeof buf, "%+.1f %%", 100.0 * (b - a) / a);
  return buf;
}

void table(std::string& out, const char* title, const ResidualStats& d, const ResidualStats& s) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s (%zu): mm       mean   median      max      min\n", title, d.count);
  out += buf;
  std::snprintf(buf, sizeof buf, "  direct sampling   %8.2f %8.2f %8.2f %8.2f\n", d.mean * 1e3, d.median * 1e3,
                d.max * 1e3, d.min * 1e3);
  out += buf;
  std::snprintf(buf, sizeof buf, "  sweeping          %8.2f %8.2f %8.2f %8.2f\n", s.mean * 1e3, s.median * 1e3,
                s.max * 1e3, s.min * 1e3);
  out += buf;
  std::snprintf(buf, sizeof buf, "  increase          %8s %8s %8s %8s\n", pct(d.mean, s.mean).c_str(),
                pct(d.median, s.median).c_str(), pct(d.max, s.max).c_str(), pct(d.min, s.min).c_str());
  out += buf;
}

nlohmann::json stats_json(const ResidualStats& r) {
  return {{"mean", r.mean}, {"median", r.median}, {"max", r.max}, {"min", r.min}, {"count", r.count}};
}

double increase(double a, double b) { return a > 0 ? 100.0 * (b - a) / a : 0.0; }

}  // namespace

std::string residual_table(const FitStats& st) {
  std::string out = "residual error |r_i - r_p|\n";
  table(out, "per slice", st.slice_direct, st.slice_swept);
  table(out, "per branch", st.branch_direct, st.branch_swept);
  return out;
}

void report_fit(const FitResult& fit, Report& report) {
  const FitStats& st = fit.stats;
  report.set("fit/nodes", st.nodes);
  report.set("fit/sampled", st.sampled);
  report.set("fit/consistent", st.consistent);
  report.set("fit/kept", st.kept);
  report.set("fit/reliable", st.reliable);
  report.set("fit/reliable_kept", st.reliable_kept);
  report.set("fit/reliable_kept_share", st.reliable > 0 ? static_cast<double>(st.reliable_kept) / static_cast<double>(st.reliable) : 0.0);
  report.set("fit/axes", st.axes);
  report.set("fit/added_axes", st.added_axes);
  report.set("fit/slice_half_width", fit.slice_half_width);
  report.set("fit/spacing", fit.spacing);
  report.set("fit/trunk_found", fit.trunk_found);
  report.set("fit/resampled", fit.resampled);
  report.set("fit/arc_recentred", st.arc_recentred);
  if (std::isfinite(fit.noise)) report.set("fit/noise_m", fit.noise);
  // What the sweeping did with each cross-section (SweepVerdict).
  std::size_t verdicts[kVerdicts] = {};
  for (const FitSlice& sl : fit.slices) ++verdicts[static_cast<std::size_t>(sl.verdict)];
  for (std::size_t v = 0; v < kVerdicts; ++v) {
    report.set(std::string("fit/verdict/") + sweep_verdict_name(static_cast<SweepVerdict>(v)), verdicts[v]);
  }
  for (const auto& [name, d, s] : {std::tuple{"slice", st.slice_direct, st.slice_swept},
                                   std::tuple{"branch", st.branch_direct, st.branch_swept}}) {
    const std::string k = std::string("fit/residual/") + name;
    report.set(k + "/direct", stats_json(d));
    report.set(k + "/swept", stats_json(s));
    report.set(k + "/increase_percent", nlohmann::json{{"mean", increase(d.mean, s.mean)},
                                                       {"median", increase(d.median, s.median)},
                                                       {"max", increase(d.max, s.max)},
                                                       {"min", increase(d.min, s.min)}});
  }
  nlohmann::json per_branch = nlohmann::json::array();
  for (std::size_t a = 0; a < st.branch_mean_direct.size(); ++a) {
    const double d = st.branch_mean_direct[a], s = st.branch_mean_swept[a];
    per_branch.push_back({{"axis", a}, {"direct", std::isfinite(d) ? nlohmann::json(d) : nlohmann::json()},
                          {"swept", std::isfinite(s) ? nlohmann::json(s) : nlohmann::json()}});
  }
  report.set("fit/residual/per_branch", per_branch);
  // The slice table by verdict (median direct / swept residual, count): where the tree's ratio
  // comes from (issue #15; docs/fit.md, Residuals). Unsampled and inside-branch slices are not
  // in the table.
  nlohmann::json by_verdict = nlohmann::json::object();
  for (std::size_t v = 0; v < kVerdicts; ++v) {
    const SweepVerdict verdict = static_cast<SweepVerdict>(v);
    if (verdict == SweepVerdict::Unsampled || verdict == SweepVerdict::InsideBranch) continue;
    std::vector<double> d, s;
    for (const FitSlice& sl : fit.slices) {
      if (sl.sampled && sl.verdict == verdict && std::isfinite(sl.swept_residual)) {
        d.push_back(sl.direct_residual);
        s.push_back(sl.swept_residual);
      }
    }
    if (d.empty()) continue;
    by_verdict[sweep_verdict_name(verdict)] = {{"count", d.size()}, {"direct", median_of(d)}, {"swept", median_of(s)}};
  }
  report.set("fit/residual/slice_by_verdict", by_verdict);
}

CylinderModel fit_cylinder_model(const FitResult& fit) {
  const Skeleton& sk = fit.skeleton;
  CylinderModel model = CylinderModel::from_skeleton(sk);
  // The same walk as from_skeleton, to know each cylinder's two nodes.
  std::vector<std::pair<int, int>> ends;
  for (const Branch& axis : sk.axes()) {
    for (std::size_t k = 1; k < axis.nodes.size(); ++k) {
      const double len = (sk.node(axis.nodes[k]).position - sk.node(axis.nodes[k - 1]).position).norm();
      if (len > 0.0) ends.emplace_back(axis.nodes[k - 1], axis.nodes[k]);
    }
  }
  if (ends.size() != model.size()) throw InternalError("fit", "cylinder walk does not match the model");
  for (std::size_t c = 0; c < model.size(); ++c) {
    QsmCylinder& cyl = model.cylinders()[c];
    const auto [p, q] = ends[c];
    const FitSlice& a = fit.slices[static_cast<std::size_t>(p)];
    const FitSlice& b = fit.slices[static_cast<std::size_t>(q)];
    const bool first_of_lateral = cyl.position_in_branch == 0 && cyl.branch_order > 0;
    cyl.radius = first_of_lateral ? b.swept_radius : 0.5 * (a.swept_radius + b.swept_radius);
    // Slice statistics: the end node's (a junction's slice belongs to the parent).
    std::vector<const FitSlice*> own{&b};
    if (!first_of_lateral) own.push_back(&a);
    double mad = 0, cov = 0, unmod = 0;
    int n = 0;
    for (const FitSlice* s : own) {
      if (!s->sampled) continue;
      mad += s->swept_residual;
      cov += s->coverage;
      unmod += s->direct_radius;
      ++n;
    }
    cyl.added = b.added || n == 0;
    cyl.mad = n > 0 ? mad / n : kNaN;
    cyl.surface_coverage = n > 0 ? cov / n : 0.0;
    cyl.unmodified_radius = n > 0 ? unmod / n : cyl.radius;
  }
  return model;
}

LengthUnit parse_length_unit(const std::string& text, const std::string& option) {
  if (text == "m") return LengthUnit::Metre;
  if (text == "cm") return LengthUnit::Centimetre;
  if (text == "mm") return LengthUnit::Millimetre;
  if (text == "ft") return LengthUnit::Foot;
  if (text == "in") return LengthUnit::Inch;
  throw InputError(option, "'" + text + "' is not a unit (m, cm, mm, ft, in)");
}

double metres_per_unit(LengthUnit u) {
  switch (u) {
    case LengthUnit::Metre: return 1.0;
    case LengthUnit::Centimetre: return 0.01;
    case LengthUnit::Millimetre: return 0.001;
    case LengthUnit::Foot: return 0.3048;
    case LengthUnit::Inch: return 0.0254;
  }
  return 1.0;
}

std::string units_warning(const PointCloud& cloud, const std::string& source) {
  if (cloud.empty()) return "";
  const Aabb3f b = cloud.bounds();
  const double side = (b.max() - b.min()).cast<double>().maxCoeff();
  char buf[512];
  if (side > 1000.0) {
    std::snprintf(buf, sizeof buf,
                  "%s spans %.0f units: as metres that is no tree; if it is in millimetres pass --units mm "
                  "(centimetres: --units cm)",
                  source.c_str(), side);
    return buf;
  }
  if (side > 120.0) {
    std::snprintf(buf, sizeof buf,
                  "%s spans %.0f units: as metres that is taller than any tree; if it is in feet pass --units ft "
                  "(centimetres: --units cm)",
                  source.c_str(), side);
    return buf;
  }
  if (side < 0.1) {
    std::snprintf(buf, sizeof buf, "%s spans only %.3g units: as metres that is smaller than a tree; check the units",
                  source.c_str(), side);
    return buf;
  }
  // Centred on the origin on all three axes (z too, where a scan's ground sits near 0 and its
  // mean well above): the mark of normalised exports (photogrammetry, graphics), whose scale
  // is arbitrary. Nothing to convert by, so the model is built in the file's units.
  constexpr double kCentredShare = 0.01;  // |mean| per axis, as a share of the largest side
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& p : cloud.positions()) sum += p.cast<double>();
  const Eigen::Vector3d mean = cloud.origin() + sum / static_cast<double>(cloud.size());
  if (mean.cwiseAbs().maxCoeff() <= kCentredShare * side) {
    std::snprintf(buf, sizeof buf,
                  "%s is centred on the origin, as normalised (photogrammetry, graphics) clouds are: its scale is "
                  "unknown, so the model is built in the file's units (%.3g across) and every length and volume "
                  "reported as m / m3 is in those units; pass --units if they are known",
                  source.c_str(), side);
    return buf;
  }
  return "";
}

void scale_cloud(PointCloud& cloud, double f) {
  // Rebuilt point by point in double precision, so georeferenced origins keep their digits.
  PointCloud out;
  out.set_origin(cloud.origin() * f);
  out.reserve(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) out.add_world(cloud.world(i) * f);
  out.normals() = std::move(cloud.normals());
  out.colors() = std::move(cloud.colors());
  out.intensity() = std::move(cloud.intensity());
  out.set_up(cloud.up());
  cloud = std::move(out);
}

void scale_skeleton(Skeleton& skeleton, double f) {
  for (std::size_t i = 0; i < skeleton.size(); ++i) {
    SkeletonNode& n = skeleton.node(static_cast<int>(i));
    n.position *= f;
    n.radius *= f;
  }
}

void check_skeleton_matches(const PointCloud& cloud, const Skeleton& skeleton, const std::string& source) {
  if (cloud.empty() || skeleton.empty()) return;
  const Aabb3f cb = cloud.bounds();
  const double ce = (cb.max() - cb.min()).cast<double>().norm();
  const Aabb3d sb = skeleton.bounds();
  const double se = (sb.max() - sb.min()).norm();
  char buf[512];
  if (se > 0 && ce > 0 && (se > 5.0 * ce || se < 0.05 * ce)) {
    std::snprintf(buf, sizeof buf,
                  "the skeleton spans %.3g m but the cloud %.3g m (ratio %.3g): other units? (fit both in metres, "
                  "see --units)",
                  se, ce, se / ce);
    throw InputError(source, buf);
  }
  KdTree tree(cloud.positions());
  std::vector<double> d;
  const std::size_t step = std::max<std::size_t>(1, skeleton.size() / 500);
  for (std::size_t i = 0; i < skeleton.size(); i += step) {
    const Eigen::Vector3f q = (skeleton.node(static_cast<int>(i)).position - cloud.origin()).cast<float>();
    d.push_back(std::sqrt(static_cast<double>(tree.nearest(q).second)));
  }
  const double med = median_of(d);
  const double limit = std::max(0.1 * ce, 0.3);
  if (med > limit) {
    std::snprintf(buf, sizeof buf,
                  "the skeleton does not match the cloud: its median node lies %.3g m from the nearest point "
                  "(limit %.3g m; the cloud spans %.3g m). Is it in the cloud's frame and units?",
                  med, limit, ce);
    throw InputError(source, buf);
  }
}

}  // namespace treerecon

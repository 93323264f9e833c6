#include "debug_optimize.h"  // first: see there
#include "treerecon/cloud/ground.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <unordered_map>
#include <unordered_set>

#include <Eigen/Eigenvalues>

#include "treerecon/core/error.h"
#include "treerecon/core/random.h"

namespace treerecon {

namespace {

// A 2D grid over XY; keys pack two 32-bit cell coordinates.
struct Grid2 {
  double x0 = 0, y0 = 0, cell = 1;
  std::int64_t ix(double x) const { return static_cast<std::int64_t>(std::floor((x - x0) / cell)); }
  std::int64_t iy(double y) const { return static_cast<std::int64_t>(std::floor((y - y0) / cell)); }
  static std::uint64_t pack(std::int64_t a, std::int64_t b) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) | static_cast<std::uint32_t>(b);
  }
  std::uint64_t key(const Eigen::Vector3f& p) const { return pack(ix(p.x()), iy(p.y())); }
};

// Least-squares plane through points (PCA): normal = smallest eigenvector of the covariance.
bool fit_plane(const std::vector<Eigen::Vector3d>& pts, Eigen::Vector3d& normal, double& offset) {
  if (pts.size() < 3) return false;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : pts) c += p;
  c /= static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) cov += (p - c) * (p - c).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  normal = es.eigenvectors().col(0);
  if (normal.z() < 0) normal = -normal;
  offset = -normal.dot(c);
  return normal.allFinite();
}

}  // namespace

GroundResult remove_ground(const std::vector<Eigen::Vector3f>& points, const GroundOptions& options,
                           std::vector<bool>& keep) {
  GroundResult result;
  if (keep.size() != points.size()) throw InternalError("remove_ground", "mask size does not match the points");
  if (!(options.spacing > 0)) throw InternalError("remove_ground", "spacing must be positive");
  const double t = options.distance_threshold > 0 ? options.distance_threshold : 3.0 * options.spacing;
  const double band = options.band > 0 ? options.band : 2.0 * t;
  const double cos_max = std::cos(options.max_slope_deg * std::numbers::pi / 180.0);
  const double tan_max = std::tan(options.max_slope_deg * std::numbers::pi / 180.0);

  Eigen::AlignedBox3f box;
  std::size_t kept = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (keep[i]) {
      box.extend(points[i]);
      ++kept;
    }
  }
  if (kept < 10) {
    result.reason = "too few points";
    return result;
  }
  const Eigen::Vector3f ext = box.sizes();
  const double xy_min_extent = std::min(ext.x(), ext.y());

  // Bottom envelope: per XY cell, the points near the cell's lowest point. A cell of size g on
  // a slope of max_slope rises by g*tan(max_slope), hence the envelope thickness.
  Grid2 grid{box.min().x(), box.min().y(), std::max(10.0 * options.spacing, std::hypot(ext.x(), ext.y()) / 200.0)};
  std::unordered_map<std::uint64_t, float> cell_min;
  cell_min.reserve(kept / 8 + 16);
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!keep[i]) continue;
    auto [it, inserted] = cell_min.try_emplace(grid.key(points[i]), points[i].z());
    if (!inserted) it->second = std::min(it->second, points[i].z());
  }
  const double envelope = 2.0 * t + grid.cell * tan_max;
  std::vector<Eigen::Vector3d> envelope_pts;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (keep[i] && points[i].z() <= cell_min[grid.key(points[i])] + envelope) envelope_pts.push_back(points[i].cast<double>());
  }
  // Bounded RANSAC cost: hypotheses are scored on a seeded subsample of the envelope.
  Rng rng(options.seed);
  constexpr std::size_t kMaxCand = 10000;
  std::vector<Eigen::Vector3d> cand = envelope_pts;
  if (cand.size() > kMaxCand) {
    for (std::size_t i = 0; i < kMaxCand; ++i) std::swap(cand[i], cand[i + rng.below(cand.size() - i)]);
    cand.resize(kMaxCand);
  }
  if (cand.size() < 3) {
    result.reason = "too few points at the bottom";
    return result;
  }
  // A band that is a large part of the tree's height cannot separate ground from trunk.
  if (band > 0.05 * ext.z()) {
    result.reason = "the cloud is too sparse to separate ground (band " + std::to_string(band) + " vs height " +
                    std::to_string(ext.z()) + ")";
    return result;
  }

  // RANSAC (Fischler and Bolles 1981) restricted to near-horizontal planes.
  std::size_t best = 0;
  Eigen::Vector3d best_n = Eigen::Vector3d::UnitZ();
  double best_d = 0;
  // Adaptive stopping (Fischler and Bolles 1981; Hartley and Zisserman 2004, sec. 4.7):
  // enough samples that one is all-inlier with probability 0.999 at the best inlier ratio.
  int needed = options.iterations;
  for (int it = 0; it < std::min(needed, options.iterations); ++it) {
    const auto& a = cand[rng.below(cand.size())];
    const auto& b = cand[rng.below(cand.size())];
    const auto& c = cand[rng.below(cand.size())];
    Eigen::Vector3d n = (b - a).cross(c - a);
    const double len = n.norm();
    if (!(len > 0)) continue;
    n /= len;
    if (n.z() < 0) n = -n;
    if (n.z() < cos_max) continue;
    const double d = -n.dot(a);
    std::size_t count = 0;
    for (const auto& p : cand) count += std::abs(n.dot(p) + d) < t ? 1 : 0;
    if (count > best) {
      best = count;
      best_n = n;
      best_d = d;
      const double w = static_cast<double>(count) / static_cast<double>(cand.size());
      const double fail = 1.0 - w * w * w;
      if (fail <= 0) break;
      needed = std::max(50, static_cast<int>(std::ceil(std::log(1e-3) / std::log(fail))));
    }
  }
  if (best < 3) {
    result.reason = "no near-horizontal plane at the bottom";
    return result;
  }
  // Refine by least squares on the inliers, twice.
  std::vector<Eigen::Vector3d> inl;
  for (int pass = 0; pass < 2; ++pass) {
    inl.clear();
    for (const auto& p : cand) {
      if (std::abs(best_n.dot(p) + best_d) < t) inl.push_back(p);
    }
    Eigen::Vector3d n;
    double d = 0;
    if (!fit_plane(inl, n, d)) break;
    best_n = n;
    best_d = d;
  }
  inl.clear();
  double sq = 0;
  for (const auto& p : envelope_pts) {
    const double s = best_n.dot(p) + best_d;
    if (std::abs(s) < t) {
      inl.push_back(p);
      sq += s * s;
    }
  }
  result.normal = best_n;
  result.offset = best_d;
  result.slope_deg = std::acos(std::clamp(best_n.z(), -1.0, 1.0)) * 180.0 / std::numbers::pi;
  result.plane_inliers = inl.size();
  if (best_n.z() < cos_max) {
    result.reason = "the bottom plane is steeper than " + std::to_string(options.max_slope_deg) + " degrees";
    return result;
  }
  if (inl.size() < 50) {
    result.reason = "the bottom plane holds too few points";
    return result;
  }
  const double sigma = std::sqrt(sq / static_cast<double>(inl.size()));

  // Support test: ground is a sheet spread over the footprint; a horizontal cut through a
  // trunk is a small ring. Robust extents (2nd-98th percentile) along the inliers' principal
  // XY axes and the share of their box they fill.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : inl) mean += p.head<2>();
  mean /= static_cast<double>(inl.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : inl) cov += (p.head<2>() - mean) * (p.head<2>() - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  std::vector<double> u, v;
  for (const auto& p : inl) {
    const Eigen::Vector2d q = p.head<2>() - mean;
    u.push_back(q.dot(es.eigenvectors().col(1)));
    v.push_back(q.dot(es.eigenvectors().col(0)));
  }
  auto pct = [](std::vector<double> x, double f) {
    auto it = x.begin() + static_cast<std::ptrdiff_t>(f * static_cast<double>(x.size() - 1));
    std::nth_element(x.begin(), it, x.end());
    return *it;
  };
  const double u0 = pct(u, 0.02), u1 = pct(u, 0.98), v0 = pct(v, 0.02), v1 = pct(v, 0.98);
  const double minor = std::min(u1 - u0, v1 - v0);
  const double need = std::min(options.min_extent, options.min_extent_fraction * xy_min_extent);
  if (minor < need) {
    result.reason = "the bottom plane spans only " + std::to_string(minor) + " (needs " + std::to_string(need) + ")";
    return result;
  }
  {
    // Cells of 3 spacings: a sampled surface fills most of them, scattered points do not.
    const double fc = 3.0 * options.spacing;
    std::unordered_set<std::uint64_t> cells;
    for (std::size_t i = 0; i < u.size(); ++i) {
      if (u[i] < u0 || u[i] > u1 || v[i] < v0 || v[i] > v1) continue;
      cells.insert(Grid2::pack(static_cast<std::int64_t>((u[i] - u0) / fc), static_cast<std::int64_t>((v[i] - v0) / fc)));
    }
    const double box_cells = std::ceil((u1 - u0) / fc) * std::ceil((v1 - v0) / fc);
    const double fill = static_cast<double>(cells.size()) / std::max(1.0, box_cells);
    if (fill < options.min_fill) {
      result.reason = "the bottom plane fills only " + std::to_string(fill) + " of its extent";
      return result;
    }
  }

  // Ground cells: XY cells holding plane inliers, dilated by one cell. Removal is limited to
  // them so that a plane extrapolated uphill does not cut into the crown.
  std::unordered_set<std::uint64_t> ground_cells;
  for (const auto& p : inl) {
    const std::int64_t cx = grid.ix(p.x()), cy = grid.iy(p.y());
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) ground_cells.insert(Grid2::pack(cx + dx, cy + dy));
    }
  }
  // Trunk footprint: fine XY cells occupied by the slice just above the band.
  const double slice = std::max(3.0 * band, 0.2);
  Grid2 fine{grid.x0, grid.y0, 2.0 * options.spacing};
  std::unordered_set<std::uint64_t> trunk_cells;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!keep[i]) continue;
    const double s = best_n.dot(points[i].cast<double>()) + best_d;
    if (s >= band && s < band + slice) trunk_cells.insert(fine.key(points[i]));
  }
  // Band points above the ground's own noise (3 sigma of the inlier residuals) under the
  // trunk stay: that is the trunk base.
  const double noise = 3.0 * sigma;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!keep[i]) continue;
    const double s = best_n.dot(points[i].cast<double>()) + best_d;
    if (s >= band) continue;
    if (!ground_cells.count(grid.key(points[i]))) continue;
    if (s > noise && trunk_cells.count(fine.key(points[i]))) {
      ++result.trunk_kept;
      continue;
    }
    keep[i] = false;
    ++result.removed;
  }
  result.found = true;
  return result;
}

}  // namespace treerecon

#include "treerecon/fit/circle_fit.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Dense>

#include "treerecon/core/random.h"

namespace treerecon {

namespace {

constexpr int kSectors = 16;

// Capped at 3 x inlier_distance: a relative band alone lets a huge circle (a line) take every
// point as an inlier.
double threshold(const CircleFitOptions& o, double r) {
  return std::min(std::max(o.inlier_distance, o.inlier_ratio * r), 3.0 * o.inlier_distance);
}

struct Score {
  std::size_t inliers = 0, interior = 0;
  double value() const { return static_cast<double>(inliers) - 2.0 * static_cast<double>(interior); }
};

Score score(const std::vector<Eigen::Vector2d>& pts, const Eigen::Vector2d& c, double r, double thr) {
  Score s;
  for (const Eigen::Vector2d& p : pts) {
    const double rho = (p - c).norm();
    s.inliers += std::abs(rho - r) <= thr;
    s.interior += rho < 0.5 * r;
  }
  return s;
}

bool acceptable(const CircleFitOptions& o, const Eigen::Vector2d& c, double r) {
  return r <= o.max_radius && c.norm() <= o.max_center_offset && r >= o.min_radius_over_threshold * o.inlier_distance;
}

// Gauss-Newton on the geometric distance; returns false if the system degenerates.
bool refine(const std::vector<Eigen::Vector2d>& pts, const std::vector<std::size_t>& idx, Eigen::Vector2d& c,
            double& r) {
  for (int it = 0; it < 20; ++it) {
    Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
    Eigen::Vector3d jtr = Eigen::Vector3d::Zero();
    for (std::size_t i : idx) {
      const Eigen::Vector2d d = pts[i] - c;
      const double len = d.norm();
      if (len < 1e-12) continue;
      const Eigen::Vector3d j(-d.x() / len, -d.y() / len, -1.0);
      const double res = len - r;
      jtj += j * j.transpose();
      jtr += j * res;
    }
    const Eigen::Vector3d step = jtj.ldlt().solve(-jtr);
    if (!step.allFinite()) return false;
    c += step.head<2>();
    r += step.z();
    if (step.norm() < 1e-9 * std::max(1.0, r)) break;
  }
  return std::isfinite(r) && r > 0 && c.allFinite();
}

}  // namespace

std::optional<std::pair<Eigen::Vector2d, double>> circle_through(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                                                 const Eigen::Vector2d& c) {
  // Circumcentre from the perpendicular bisectors.
  const Eigen::Vector2d ab = b - a, ac = c - a;
  const double det = 2.0 * (ab.x() * ac.y() - ab.y() * ac.x());
  const double scale = ab.squaredNorm() * ac.squaredNorm();
  if (std::abs(det) <= 1e-9 * std::sqrt(scale) || scale == 0) return std::nullopt;
  const double ab2 = ab.squaredNorm(), ac2 = ac.squaredNorm();
  const Eigen::Vector2d u((ac.y() * ab2 - ab.y() * ac2) / det, (ab.x() * ac2 - ac.x() * ab2) / det);
  return std::make_pair(Eigen::Vector2d(a + u), u.norm());
}

std::optional<CircleFit> fit_circle(const std::vector<Eigen::Vector2d>& pts, const CircleFitOptions& o) {
  const std::size_t n = pts.size();
  if (n < std::max<std::size_t>(3, o.min_points)) return std::nullopt;
  Rng rng(o.seed);
  Eigen::Vector2d best_c = Eigen::Vector2d::Zero();
  double best_r = 0;
  double best_score = 0;
  std::size_t best_count = 0;
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const std::size_t i = rng.below(n), j = rng.below(n), k = rng.below(n);
    if (i == j || j == k || i == k) continue;
    const auto circle = circle_through(pts[i], pts[j], pts[k]);
    if (!circle) continue;
    const auto& [c, r] = *circle;
    if (!acceptable(o, c, r)) continue;
    const Score sc = score(pts, c, r, threshold(o, r));
    if (sc.value() > best_score) {
      best_score = sc.value();
      best_count = sc.inliers;
      best_c = c;
      best_r = r;
    }
  }
  if (best_count < o.min_points) return std::nullopt;
  // Two rounds of inliers -> least squares, so the final inlier set matches the final circle.
  std::vector<std::size_t> idx;
  Eigen::Vector2d c = best_c;
  double r = best_r;
  for (int round = 0; round < 2; ++round) {
    idx.clear();
    const double thr = threshold(o, r);
    for (std::size_t i = 0; i < n; ++i) {
      if (std::abs((pts[i] - c).norm() - r) <= thr) idx.push_back(i);
    }
    if (idx.size() < o.min_points) return std::nullopt;
    Eigen::Vector2d c2 = c;
    double r2 = r;
    if (!refine(pts, idx, c2, r2)) break;
    c = c2;
    r = r2;
  }
  if (!(r > 0) || !acceptable(o, c, r)) return std::nullopt;
  CircleFit f;
  f.center = c;
  f.radius = r;
  const double thr = threshold(o, r);
  unsigned sectors = 0;
  double sum = 0;
  std::size_t interior = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d d = pts[i] - c;
    const double rho = d.norm();
    interior += rho < 0.5 * r;
    if (std::abs(rho - r) > thr) continue;
    sum += std::abs(rho - r);
    f.inlier_distances.push_back(static_cast<float>(rho));
    f.inlier_indices.push_back(static_cast<std::uint32_t>(i));
    const double a = std::atan2(d.y(), d.x()) + std::numbers::pi;
    const int s = std::clamp(static_cast<int>(a / (2 * std::numbers::pi) * kSectors), 0, kSectors - 1);
    sectors |= 1u << s;
  }
  f.inliers = f.inlier_distances.size();
  if (f.inliers < o.min_points) return std::nullopt;
  if (static_cast<double>(interior) > o.max_interior_share * static_cast<double>(f.inliers)) return std::nullopt;
  f.residual = sum / static_cast<double>(f.inliers);
  f.coverage = static_cast<double>(__builtin_popcount(sectors)) / kSectors;
  if (f.coverage < o.min_coverage) return std::nullopt;
  return f;
}

namespace {

double mean_abs_residual(const std::vector<Eigen::Vector2d>& pts, const Eigen::Vector2d& c, double r) {
  double sum = 0;
  for (const Eigen::Vector2d& p : pts) sum += std::abs((p - c).norm() - r);
  return sum / static_cast<double>(pts.size());
}

// Iteratively reweighted Gauss-Newton for the centre alone (Huber weights), with a small
// Levenberg term: on a very short arc the centre is poorly fixed along the arc's tangent.
Eigen::Vector2d refine_centre(const std::vector<Eigen::Vector2d>& pts, double r, Eigen::Vector2d c, double huber) {
  constexpr int kIterations = 30;
  constexpr double kDamping = 1e-6;
  for (int it = 0; it < kIterations; ++it) {
    Eigen::Matrix2d a = Eigen::Matrix2d::Zero();
    Eigen::Vector2d g = Eigen::Vector2d::Zero();
    for (const Eigen::Vector2d& p : pts) {
      const Eigen::Vector2d d = p - c;
      const double len = d.norm();
      if (len < 1e-12) continue;
      const Eigen::Vector2d u = d / len;
      const double e = len - r;
      const double w = std::abs(e) <= huber ? 1.0 : huber / std::abs(e);
      a += w * u * u.transpose();
      g += w * e * u;
    }
    a += kDamping * std::max(a.trace(), 1e-12) * Eigen::Matrix2d::Identity();
    const Eigen::Vector2d step = a.ldlt().solve(g);
    if (!step.allFinite()) break;
    c += step;
    if (step.norm() < 1e-7 * std::max(r, 1e-3)) break;
  }
  return c;
}

}  // namespace

std::optional<CentreFit> fit_circle_centre(const std::vector<Eigen::Vector2d>& pts, double r, const Eigen::Vector2d& start,
                                           const Eigen::Vector2d& arc_centre, double huber) {
  if (pts.size() < 3 || !(r > 0) || !(huber > 0)) return std::nullopt;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  std::vector<Eigen::Vector2d> starts{start};
  const Eigen::Vector2d towards = mean - arc_centre;
  if (towards.norm() > 1e-12) {
    // The arc's middle lies beyond its points' mean as seen from the free fit's centre; the
    // circle of radius r touching it there from inside.
    double arc_r = 0;
    for (const Eigen::Vector2d& p : pts) arc_r += (p - arc_centre).norm();
    arc_r /= static_cast<double>(pts.size());
    starts.push_back(arc_centre + towards.normalized() * (arc_r - r));
  }
  std::optional<CentreFit> best;
  for (const Eigen::Vector2d& s : starts) {
    const Eigen::Vector2d c = refine_centre(pts, r, s, huber);
    if (!c.allFinite()) continue;
    const double res = mean_abs_residual(pts, c, r);
    if (!best || res < best->residual) best = CentreFit{c, res};
  }
  return best;
}

}  // namespace treerecon

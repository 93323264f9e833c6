#include "debug_optimize.h"  // first: see there
#include "treerecon/cloud/registration.h"

#include <algorithm>
#include <array>
#include <limits>
#include <cmath>
#include <numbers>
#include <numeric>

#include <Eigen/Cholesky>
#include <tbb/parallel_for.h>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/cloud/normals.h"
#include "treerecon/core/error.h"
#include "treerecon/core/random.h"

namespace treerecon {

namespace {

// Source points in the target's relative frame, double precision.
std::vector<Eigen::Vector3d> source_in_target_frame(const PointCloud& source, const PointCloud& target,
                                                    const std::vector<std::uint32_t>& picks) {
  const Eigen::Vector3d shift = source.origin() - target.origin();
  std::vector<Eigen::Vector3d> out;
  out.reserve(picks.size());
  for (std::uint32_t i : picks) out.push_back(source.positions()[i].cast<double>() + shift);
  return out;
}

std::vector<std::uint32_t> sample_indices(std::size_t n, std::size_t count, Rng& rng) {
  std::vector<std::uint32_t> idx(n);
  std::iota(idx.begin(), idx.end(), 0u);
  if (count >= n) return idx;
  for (std::size_t i = 0; i < count; ++i) std::swap(idx[i], idx[i + rng.below(n - i)]);
  idx.resize(count);
  std::sort(idx.begin(), idx.end());  // memory order for the queries
  return idx;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

struct Problem {
  const KdTree& tree;
  const std::vector<Eigen::Vector3f>& normals;
};

// Nearest-neighbour distances of transformed points (parallel, per-point slots).
std::vector<double> nn_distances(const Problem& pb, const std::vector<Eigen::Vector3d>& pts,
                                 const Eigen::Isometry3d& T) {
  std::vector<double> d(pts.size());
  tbb::parallel_for(std::size_t{0}, pts.size(), [&](std::size_t i) {
    d[i] = std::sqrt(static_cast<double>(pb.tree.nearest((T * pts[i]).cast<float>()).second));
  });
  return d;
}

struct IcpRun {
  Eigen::Isometry3d T;
  int iterations = 0;
  bool converged = false;
  double gate = 0;
};

// Robust point-to-plane ICP (Chen and Medioni 1992), linearised for small rotations (Low 2004,
// "Linear least-squares optimization for point-to-plane ICP surface registration"), with
// Tukey's biweight on the residuals (scale by the median absolute deviation; Holland and
// Welsch 1977) and a correspondence gate shrinking from `gate` to `floor_gate`.
IcpRun run_icp(const Problem& pb, const std::vector<Eigen::Vector3d>& pts, Eigen::Isometry3d T, double gate,
               double floor_gate, int max_iterations, double spacing) {
  IcpRun run{T, 0, false, gate};
  const std::size_t n = pts.size();
  constexpr std::size_t kChunk = 512;
  const std::size_t chunks = (n + kChunk - 1) / kChunk;
  std::vector<double> residual(n);
  std::vector<Eigen::Vector3d> moved(n);
  std::vector<std::uint32_t> match(n);
  std::vector<std::uint8_t> valid(n);
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  std::vector<Mat6> part_a(chunks);
  std::vector<Vec6> part_b(chunks);
  for (int it = 0; it < max_iterations; ++it) {
    run.iterations = it + 1;
    const double g2 = gate * gate;
    tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
      moved[i] = run.T * pts[i];
      const auto [j, d2] = pb.tree.nearest(moved[i].cast<float>());
      match[i] = j;
      valid[i] = d2 < g2 ? 1 : 0;
      residual[i] = valid[i] ? pb.normals[j].cast<double>().dot(moved[i] - pb.tree.points()[j].cast<double>()) : 0.0;
    });
    std::vector<double> abs_r;
    for (std::size_t i = 0; i < n; ++i) {
      if (valid[i]) abs_r.push_back(std::abs(residual[i]));
    }
    if (abs_r.size() < 6) break;
    const double sigma = std::max(1.4826 * median(abs_r), 1e-3 * spacing);
    const double c = 4.685 * sigma;  // 95 % efficiency under Gaussian noise
    tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t ch) {
      Mat6 a = Mat6::Zero();
      Vec6 b = Vec6::Zero();
      for (std::size_t i = ch * kChunk; i < std::min(n, (ch + 1) * kChunk); ++i) {
        if (!valid[i]) continue;
        const double r = residual[i];
        if (std::abs(r) >= c) continue;
        const double u = r / c;
        const double w = (1 - u * u) * (1 - u * u);
        const Eigen::Vector3d nrm = pb.normals[match[i]].cast<double>();
        Vec6 J;
        J.head<3>() = moved[i].cross(nrm);
        J.tail<3>() = nrm;
        a += w * J * J.transpose();
        b -= w * r * J;
      }
      part_a[ch] = a;
      part_b[ch] = b;
    });
    Mat6 A = Mat6::Zero();
    Vec6 B = Vec6::Zero();
    for (std::size_t ch = 0; ch < chunks; ++ch) {  // fixed order: deterministic
      A += part_a[ch];
      B += part_b[ch];
    }
    // Tiny damping keeps directions the geometry does not constrain (a lone cylinder's
    // spin) from drifting.
    A += Mat6::Identity() * (1e-9 * A.trace() + 1e-12);
    const Vec6 x = A.ldlt().solve(B);
    if (!x.allFinite()) break;
    const Eigen::Vector3d w = x.head<3>();
    Eigen::Isometry3d inc = Eigen::Isometry3d::Identity();
    const double angle = w.norm();
    if (angle > 0) inc.linear() = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
    inc.translation() = x.tail<3>();
    run.T = inc * run.T;
    // Converged: the step is below 1e-5 rad (0.0006 deg) and 0.1 % of the spacing.
    const bool small = angle < 1e-5 && x.tail<3>().norm() < 1e-3 * spacing;
    if (small && gate <= floor_gate * 1.0001) {
      run.converged = true;
      break;
    }
    gate = std::max(floor_gate, gate * 0.8);
  }
  run.gate = gate;
  return run;
}

}  // namespace

PointCloud transform_into(const PointCloud& source, const PointCloud& target, const Eigen::Isometry3d& transform) {
  PointCloud out = source;
  const Eigen::Vector3d shift = source.origin() - target.origin();
  out.set_origin(target.origin());  // positions relative to the target origin from here on
  for (std::size_t i = 0; i < source.size(); ++i) {
    out.positions()[i] = (transform * (source.positions()[i].cast<double>() + shift)).cast<float>();
  }
  const Eigen::Matrix3d R = transform.linear();
  for (auto& nrm : out.normals()) nrm = (R * nrm.cast<double>()).cast<float>();
  return out;
}

IcpResult register_icp(const PointCloud& target, const PointCloud& source, const IcpOptions& options) {
  if (target.size() < 20 || source.size() < 20) throw InternalError("register_icp", "fewer than 20 points");
  if (!(options.spacing > 0)) throw InternalError("register_icp", "spacing must be positive");
  const double spacing = options.spacing;
  const double overlap_d = options.overlap_distance > 0 ? options.overlap_distance : 3.0 * spacing;
  KdTree tree(target.positions());
  const std::vector<Eigen::Vector3f> normals = pca_normals(tree, 16);
  const Problem pb{tree, normals};
  Rng rng(options.seed);
  const auto picks = sample_indices(source.size(), options.max_source_points, rng);
  const std::vector<Eigen::Vector3d> pts = source_in_target_frame(source, target, picks);
  // Small subsets for the coarse search and the short trial runs.
  std::vector<Eigen::Vector3d> coarse_pts, trial_pts;
  {
    Rng r2 = rng.split();
    for (std::uint32_t i : sample_indices(pts.size(), 1000, r2)) coarse_pts.push_back(pts[i]);
    for (std::uint32_t i : sample_indices(pts.size(), 5000, r2)) trial_pts.push_back(pts[i]);
  }

  IcpResult result;
  // Candidate starts: identity, and (coarse) centroid alignment with rotations about the
  // vertical through the source centroid, scored by the median nearest-neighbour distance.
  struct Start {
    Eigen::Isometry3d T;
    double yaw_deg;
    double score;
  };
  std::vector<Start> starts;
  starts.push_back({Eigen::Isometry3d::Identity(), 0.0, median(nn_distances(pb, coarse_pts, Eigen::Isometry3d::Identity()))});
  if (options.coarse && options.yaw_steps > 0) {
    // Two anchors per scan: the centroid, and the centroid of the lowest 10 % of the height
    // (the trunk base, which both sides of a tree share more closely than the crown).
    auto anchors = [](const std::vector<Eigen::Vector3d>& p) {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      double zmin = std::numeric_limits<double>::infinity(), zmax = -zmin;
      for (const auto& v : p) {
        c += v;
        zmin = std::min(zmin, v.z());
        zmax = std::max(zmax, v.z());
      }
      c /= static_cast<double>(p.size());
      Eigen::Vector3d b = Eigen::Vector3d::Zero();
      std::size_t nb = 0;
      for (const auto& v : p) {
        if (v.z() <= zmin + 0.1 * (zmax - zmin)) {
          b += v;
          ++nb;
        }
      }
      b /= static_cast<double>(std::max<std::size_t>(1, nb));
      return std::array<Eigen::Vector3d, 2>{c, b};
    };
    std::vector<Eigen::Vector3d> tp;
    tp.reserve(target.size());
    for (const auto& p : target.positions()) tp.push_back(p.cast<double>());
    const auto as = anchors(pts), at = anchors(tp);
    std::vector<Start> yaws;
    for (std::size_t k = 0; k < 2; ++k) {
      for (int s = 0; s < options.yaw_steps; ++s) {
        const double yaw = 2.0 * std::numbers::pi * s / options.yaw_steps;
        Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
        T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
        T.translation() = at[k] - T.linear() * as[k];
        yaws.push_back({T, yaw * 180.0 / std::numbers::pi, median(nn_distances(pb, coarse_pts, T))});
      }
    }
    std::stable_sort(yaws.begin(), yaws.end(), [](const Start& a, const Start& b) { return a.score < b.score; });
    for (std::size_t i = 0; i < std::min<std::size_t>(4, yaws.size()); ++i) starts.push_back(yaws[i]);
  }
  // Short robust runs from each start; keep the one with the most overlap (then lowest
  // median distance).
  double best_overlap = -1, best_med = 0;
  Eigen::Isometry3d best_T = Eigen::Isometry3d::Identity();
  double best_gate = 0;
  for (std::size_t si = 0; si < starts.size(); ++si) {
    const Start& s = starts[si];
    // The scans' own frames are tried first; when they already agree (median distance
    // within the overlap distance before any ICP) the rotation search is skipped.
    if (si > 0 && starts[0].score <= overlap_d) break;
    const double gate0 = options.initial_gate > 0 ? options.initial_gate : std::max(3.0 * s.score, 10.0 * spacing);
    const IcpRun run = run_icp(pb, trial_pts, s.T, gate0, overlap_d, 20, spacing);
    const auto d = nn_distances(pb, trial_pts, run.T);
    const double ov = static_cast<double>(std::count_if(d.begin(), d.end(), [&](double x) { return x <= overlap_d; })) /
                      static_cast<double>(d.size());
    const double med = median(d);
    if (ov > best_overlap + 1e-9 || (std::abs(ov - best_overlap) <= 1e-9 && med < best_med)) {
      best_overlap = ov;
      best_med = med;
      best_T = run.T;
      best_gate = run.gate;
      result.coarse_yaw_deg = s.yaw_deg;
    }
  }
  const IcpRun fin = run_icp(pb, pts, best_T, std::max(best_gate, overlap_d), overlap_d, options.max_iterations, spacing);
  result.transform = fin.T;
  result.converged = fin.converged;
  result.iterations = fin.iterations;
  // Final metrics over the whole source sample. A source point overlaps when a target point
  // lies within overlap_distance with a normal within 30 degrees of its own (unoriented), so
  // a different surface merely passing through the target does not count.
  std::vector<Eigen::Vector3f> moved(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) moved[i] = (fin.T * pts[i]).cast<float>();
  KdTree source_tree(moved);
  const std::vector<Eigen::Vector3f> source_normals = pca_normals(source_tree, 16);
  std::vector<double> sq(pts.size(), -1.0);
  tbb::parallel_for(std::size_t{0}, pts.size(), [&](std::size_t i) {
    const Eigen::Vector3d p = moved[i].cast<double>();
    const auto [j, d2] = tree.nearest(moved[i]);
    if (std::sqrt(static_cast<double>(d2)) <= overlap_d && std::abs(source_normals[i].dot(normals[j])) >= 0.866f) {
      const double r = normals[j].cast<double>().dot(p - tree.points()[j].cast<double>());
      sq[i] = r * r;
    }
  });
  double sum = 0;
  std::size_t cnt = 0;
  for (double v : sq) {
    if (v >= 0) {
      sum += v;
      ++cnt;
    }
  }
  result.overlap = static_cast<double>(cnt) / static_cast<double>(pts.size());
  result.rms = cnt ? std::sqrt(sum / static_cast<double>(cnt)) : 0.0;
  return result;
}

}  // namespace treerecon

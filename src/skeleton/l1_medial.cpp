#include "treerecon/skeleton/l1_medial.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/Eigenvalues>
#include <tbb/parallel_for.h>

#include "treerecon/cloud/downsample.h"
#include "treerecon/cloud/filters.h"
#include "treerecon/core/error.h"
#include "treerecon/core/random.h"
#include "treerecon/core/union_find.h"

namespace treerecon {

namespace {

enum State : std::uint8_t { Free, Frozen, Removed };

// Medial projection of the samples by shrinking balls (Ma, Bondarev, Oosterom 2012, "3D
// medial axis point approximation using nearest neighbors and the normal field"):
constexpr std::size_t kNormalNeighbours = 40;  // PCA normal (fewer: 3 mm noise tilts it)
constexpr int kBallIterations = 30;
// Separation angle (p, centre, q) below which the point q that would shrink the ball is taken
// for noise beside p, and the previous ball is kept.
constexpr double kMinSeparationDeg = 60.0;
constexpr std::size_t kBallCandidates = 8;  // nearest points to the centre tried per step
constexpr double kNoiseSigmas = 3.0;  // points within this many sigmas of the tangent plane are scatter
constexpr double kLinearRatio = 0.03;  // lambda_mid / lambda_max below this: a line thinner than the PCA
constexpr double kConvexT = 2.0;       // |t| of the convexity fit that decides the inner side
// Robust radius: the median over the kBallNeighbours nearest samples on the surface; a sample
// off it by more than kBallOutlier x is dropped.
constexpr std::size_t kBallNeighbours = 16;
constexpr double kBallOutlier = 2.0;
// Agreement and thinning (see below): radius kThinRadii x local radius, at least
// kMinAgreeing projections and kAgreeRatio x the surface count.
constexpr double kThinRadii = 0.7;
constexpr std::size_t kMinAgreeing = 5;
constexpr double kAgreeRatio = 1.0;
// Density weights: support in attraction-point spacings (sec. 4.1, local density).
constexpr double kDensitySpacings = 4.0;
// Convergence of one h step: mean move below this share of the samples' supports.
constexpr double kConverged = 0.01;
// Branch tracing (sec. 4.2): the next sample lies within this cone of the branch direction.
constexpr double kTraceConeDeg = 35.0;
constexpr std::size_t kMinBranchSamples = 5;
// Free samples within this share of h of a frozen branch's interior are its redundant copies.
constexpr double kRedundantShare = 0.25;
// Smart bridging (sec. 4.3): a branch end links to the nearest sample of another branch or a
// free sample within this many supports, ahead of the end (cone half-angle below).
constexpr double kBridgeSupports = 2.0;
constexpr double kBridgeConeDeg = 60.0;
// Stray groups: linked to the rest only by edges longer than kMaxLinkSupports x the support,
// fewer than kMinGroupSamples samples.
constexpr double kMaxLinkSupports = 1.0;
constexpr std::size_t kMinGroupSamples = 5;
// Neighbour edges per sample for the connecting graph.
constexpr std::size_t kGraphNeighbours = 6;

// Directionality needs a few neighbours: with one or two, any sample looks linear.
constexpr std::size_t kMinSigmaSamples = 4;


// theta(r) = exp(-r^2 / (h/2)^2), from squared distances.
inline double theta(double r2, double h) { return std::exp(-4.0 * r2 / (h * h)); }

struct SampleTree {
  std::vector<Eigen::Vector3f> pts;
  std::vector<int> ids;  // sample id of each point
  KdTree tree;
  void build(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& state) {
    pts.clear();
    ids.clear();
    for (std::size_t i = 0; i < x.size(); ++i) {
      if (state[i] == Removed) continue;
      pts.push_back(x[i].cast<float>());
      ids.push_back(static_cast<int>(i));
    }
    tree.build(pts);
  }
};

struct MedialBall {
  Eigen::Vector3d centre;
  double radius = 0.0;
};

// The largest ball touching p on the side `m` (unit) that holds no cloud point, by shrinking
// from radius r_max: each step the ball through p and the nearest point q to its centre.
MedialBall shrink_ball(const Eigen::Vector3d& p, const Eigen::Vector3d& m, double r_max, double tau, const KdTree& tree) {
  const double cos_sep = std::cos(kMinSeparationDeg * M_PI / 180.0);
  double r = r_max;
  Eigen::Vector3d c = p + r * m;
  std::uint32_t idx[kBallCandidates];
  float d2[kBallCandidates];
  for (int it = 0; it < kBallIterations; ++it) {
    const std::size_t found = tree.knn(c.cast<float>(), kBallCandidates, idx, d2);
    // The nearest point to the centre that is not noise beside p (within tau of its tangent
    // plane: measured scatter, not the far side of the branch).
    int pick = -1;
    for (std::size_t k = 0; k < found; ++k) {
      if (std::sqrt(static_cast<double>(d2[k])) >= r * (1.0 - 1e-6)) break;
      if ((tree.points()[idx[k]].cast<double>() - p).dot(m) > tau) {
        pick = static_cast<int>(k);
        break;
      }
    }
    if (pick < 0) break;  // empty (up to noise): done
    const Eigen::Vector3d qj = tree.points()[idx[pick]].cast<double>();
    const Eigen::Vector3d pq = qj - p;
    const double r_new = pq.squaredNorm() / (2.0 * pq.dot(m));
    if (!(r_new < r)) break;
    const Eigen::Vector3d c_new = p + r_new * m;
    const Eigen::Vector3d u = (p - c_new).normalized(), v = (qj - c_new).normalized();
    if (u.dot(v) > cos_sep) break;  // q is noise beside p
    r = r_new;
    c = c_new;
  }
  return {c, r};
}

// The medial point behind surface point p: shrinking balls on both sides of the local normal
// (PCA of its nearest points); the smaller one is the inside (the outside ball reaches empty
// space or the next branch).
MedialBall medial_ball(const Eigen::Vector3d& p, const KdTree& tree, double r_max) {
  std::vector<std::uint32_t> idx;
  std::vector<float> d2;
  const std::size_t found = tree.knn(p.cast<float>(), kNormalNeighbours, idx, d2);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < found; ++k) mean += tree.points()[idx[k]].cast<double>();
  mean /= static_cast<double>(std::max<std::size_t>(found, 1));
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (std::size_t k = 0; k < found; ++k) {
    const Eigen::Vector3d d = tree.points()[idx[k]].cast<double>() - mean;
    cov += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  const Eigen::Vector3d lambda = eig.eigenvalues().cwiseMax(0.0);
  // A branch thinner than the neighbourhood: the points lie along a line, the normal means
  // nothing; the medial point is their centroid, the radius their spread across the line
  // (a ring of radius r: variance r^2 / 2 in each of the two cross directions).
  if (lambda(1) < kLinearRatio * lambda(2)) {
    return {mean, std::sqrt((lambda(0) + lambda(1)) / static_cast<double>(std::max<std::size_t>(found, 1)))};
  }
  const Eigen::Vector3d n = eig.eigenvectors().col(0);
  // Scatter across the tangent plane (noise, and curvature over the neighbourhood).
  const double tau = kNoiseSigmas * std::sqrt(std::max(eig.eigenvalues()(0), 0.0) / static_cast<double>(std::max<std::size_t>(found, 1)));
  const Eigen::Vector3d pc = p + n * n.dot(mean - p);  // p on the fitted plane
  const MedialBall a = shrink_ball(pc, n, r_max, tau, tree), b = shrink_ball(pc, -n, r_max, tau, tree);
  // Convexity: a branch's surface bends towards its inside, so the depth along n grows with the
  // squared distance from p on the inner side (the fit depth = alpha + beta rho^2). Where that
  // is significant (|t| > kConvexT) it picks the side; else the smaller ball (the gap between
  // two branches also has a medial axis, of the empty space).
  double sr = 0, sd = 0;
  std::vector<double> rho2(found), depth(found);
  for (std::size_t k = 0; k < found; ++k) {
    const Eigen::Vector3d d = tree.points()[idx[k]].cast<double>() - mean;
    depth[k] = d.dot(n);
    rho2[k] = (d - depth[k] * n).squaredNorm();
    sr += rho2[k];
    sd += depth[k];
  }
  const double nf = static_cast<double>(std::max<std::size_t>(found, 1));
  sr /= nf;
  sd /= nf;
  double sxy = 0, sxx = 0;
  for (std::size_t k = 0; k < found; ++k) {
    sxy += (rho2[k] - sr) * (depth[k] - sd);
    sxx += (rho2[k] - sr) * (rho2[k] - sr);
  }
  if (sxx > 0 && found > 3) {
    const double beta = sxy / sxx;
    double res = 0;
    for (std::size_t k = 0; k < found; ++k) {
      const double e = depth[k] - sd - beta * (rho2[k] - sr);
      res += e * e;
    }
    const double se = std::sqrt(res / (nf - 2) / sxx);
    if (se > 0 && std::abs(beta) > kConvexT * se) return beta > 0 ? a : b;
  }
  return a.radius <= b.radius ? a : b;
}

}  // namespace

SkeletonGraph l1_medial_skeleton(const std::vector<Eigen::Vector3f>& points, const KdTree& cloud_tree,
                                 const L1MedialOptions& o, Progress& progress, L1MedialStats* stats) {
  if (points.size() < 10) throw InternalError("l1_medial_skeleton", "too few points");
  // Q: the attraction points, voxel-downsampled for speed; the density weights below make up
  // for the remaining non-uniformity (the method's sec. 4.1).
  std::vector<Eigen::Vector3f> q;
  {
    PointCloud tmp;
    tmp.positions() = points;
    const double spacing = estimate_spacing(cloud_tree);
    const double voxel = points.size() > o.attraction_points ? voxel_size_for_count(tmp, spacing, o.attraction_points) : 0.0;
    q = voxel > 0 ? voxel_downsample(tmp, voxel, VoxelMode::Average).positions() : points;
  }
  const KdTree qtree(q);
  const double q_spacing = estimate_spacing(qtree);
  Eigen::AlignedBox3f box;
  for (const auto& p : q) box.extend(p);
  const double diag = static_cast<double>(box.diagonal().norm());
  const double J = static_cast<double>(o.input_points > 0 ? o.input_points : q.size());
  // The paper's global support h0 = 2 d_bb / cbrt(|J|); with adaptive support it bounds h_i.
  const double h0 = o.h0 > 0 ? o.h0 : 2.0 * diag / std::cbrt(J);
  const double h_min = std::max(o.h_min_spacings * q_spacing, 1e-6);
  const double h_max = std::max(o.h_max_factor * h0, h_min);

  // Density weights v_j = 1 + sum_j' theta(|q_j - q_j'|), over a local support (the paper uses
  // h0; a twig next to a trunk would then count the trunk's points).
  const double h_density = kDensitySpacings * q_spacing;
  std::vector<double> inv_v(q.size());
  tbb::parallel_for(std::size_t{0}, q.size(), [&](std::size_t j) {
    std::vector<KdTree::Match> nb;
    qtree.radius(q[j], static_cast<float>(h_density), nb, false);
    double v = 1.0;
    for (const auto& [id, d2] : nb) {
      if (id != j) v += theta(d2, h_density);
    }
    inv_v[j] = 1.0 / v;
  });

  // Initial samples: a random subset of Q (partial Fisher-Yates, seeded), in a canonical order.
  const std::size_t n0 = std::min(o.adaptive ? q.size() : o.samples, q.size());
  std::vector<std::uint32_t> perm(q.size());
  std::iota(perm.begin(), perm.end(), 0u);
  Rng rng(o.seed);
  for (std::size_t i = 0; i < n0; ++i) std::swap(perm[i], perm[i + rng.below(q.size() - i)]);
  std::vector<Eigen::Vector3d> x(n0);
  for (std::size_t i = 0; i < n0; ++i) x[i] = q[perm[i]].cast<double>();
  std::sort(x.begin(), x.end(), [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  });

  // Per-sample support h_i: each sample starts at the medial point behind it (shrinking ball)
  // with h_i = o.support_factor x the ball's radius (the local branch radius), so a 1 cm twig
  // contracts with a few cm and a 15 cm trunk with ~0.5 m; the centre of a branch is a stable
  // fixed point of the localized median only for h > 2 sqrt(2) r. Without adaptive support
  // every sample starts on the surface at h0 (the paper).
  std::vector<double> h(n0, h0);
  if (o.adaptive) {
    std::vector<Eigen::Vector3f> surface(n0);
    for (std::size_t i = 0; i < n0; ++i) surface[i] = x[i].cast<float>();
    std::vector<double> radius(n0);
    tbb::parallel_for(std::size_t{0}, n0, [&](std::size_t i) {
      const MedialBall ball = medial_ball(x[i], cloud_tree, h_max);
      x[i] = ball.centre;
      radius[i] = ball.radius;
    });
    // Balls shrunk by noise (or grown through a gap) disagree with their neighbours on the
    // surface: samples whose radius is off the local median by more than kBallOutlier x are dropped.
    const KdTree stree(surface);
    std::vector<char> outlier(n0, 0);
    std::vector<double> local_r(n0, 0.0), score(n0, 0.0);
    tbb::parallel_for(std::size_t{0}, n0, [&](std::size_t i) {
      std::vector<std::uint32_t> idx;
      std::vector<float> d2;
      const std::size_t found = stree.knn(surface[i], kBallNeighbours, idx, d2);
      std::vector<double> r(found);
      for (std::size_t k = 0; k < found; ++k) r[k] = radius[idx[k]];
      std::nth_element(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(found / 2), r.end());
      const double med = r[found / 2];
      outlier[i] = radius[i] * kBallOutlier < med || radius[i] > kBallOutlier * med;
      local_r[i] = med;
      h[i] = std::clamp(o.support_factor * med, h_min, h_max);
    });
    // Thinning: a sample within kThinRadii x its local radius of a kept sample is dropped (a
    // trunk needs far fewer samples per m^2 of surface than a twig).
    std::vector<std::uint32_t> order(n0);
    std::iota(order.begin(), order.end(), 0u);
    std::vector<Eigen::Vector3f> xf(n0);
    for (std::size_t i = 0; i < n0; ++i) xf[i] = x[i].cast<float>();
    const KdTree xtree(xf);
    std::vector<char> gone(n0, 0);
    std::vector<KdTree::Match> nb;
    std::vector<Eigen::Vector3d> kept_x;
    std::vector<double> kept_h;
    // Medial points agree: the projections of one branch's surface gather on its axis (within
    // rho of an axis point: 2 pi r 2 rho of surface, ~4 r / rho times the surface within rho of
    // its source), while a ball gone wrong lands among few. A sample needs kAgreeRatio x as many
    // projections within rho = kThinRadii x r_i as surface candidates within rho of its source.
    tbb::parallel_for(std::size_t{0}, n0, [&](std::size_t i) {
      if (outlier[i]) return;
      std::vector<KdTree::Match> local;
      const float rho = static_cast<float>(std::max(kThinRadii * local_r[i], h_min / 2));
      const std::size_t gathered = xtree.radius(xf[i], rho, local, false);
      const std::size_t around = stree.radius(surface[i], rho, local, false);
      score[i] = static_cast<double>(gathered) / static_cast<double>(std::max<std::size_t>(around, 1));
      if (gathered < kMinAgreeing || score[i] < kAgreeRatio) outlier[i] = 1;
    });
    // Best-agreeing first: a good medial point then takes the stray ones around it out.
    std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return score[a] != score[b] ? score[a] > score[b] : a < b; });
    // No sample agreeing (a cloud without surfaces, e.g. all scatter): thin them all.
    const bool any = std::find(outlier.begin(), outlier.end(), 0) != outlier.end();
    for (const std::uint32_t i : order) {
      if (gone[i] || (any && outlier[i])) continue;
      kept_x.push_back(x[i]);
      kept_h.push_back(h[i]);
      xtree.radius(xf[i], static_cast<float>(std::max(kThinRadii * local_r[i], h_min / 2)), nb, false);
      for (const auto& m : nb) gone[m.first] = 1;
    }
    // Canonical order again (position), independent of the thinning order.
    std::vector<std::uint32_t> idx(kept_x.size());
    std::iota(idx.begin(), idx.end(), 0u);
    std::sort(idx.begin(), idx.end(), [&](std::uint32_t a, std::uint32_t b) {
      return std::lexicographical_compare(kept_x[a].data(), kept_x[a].data() + 3, kept_x[b].data(), kept_x[b].data() + 3);
    });
    x.resize(idx.size());
    h.resize(idx.size());
    for (std::size_t k = 0; k < idx.size(); ++k) {
      x[k] = kept_x[idx[k]];
      h[k] = kept_h[idx[k]];
    }
  }
  const std::size_t ns = x.size();
  const std::vector<double> h_start = h;
  std::vector<std::uint8_t> state(ns, Free);
  std::vector<double> sigma(ns, 0.0);
  std::vector<Eigen::Vector3d> dir(ns, Eigen::Vector3d::UnitZ());
  std::vector<std::vector<int>> chains;

  int steps = 0, iterations = 0;
  SampleTree st;
  std::vector<KdTree::Match> nb;
  progress.begin("skeleton: L1-medial contraction", static_cast<std::size_t>(o.max_steps));
  for (int step = 0; step < o.max_steps; ++step) {
    ++steps;
    for (int it = 0; it < o.iterations_per_step; ++it) {
      ++iterations;
      st.build(x, state);
      std::vector<Eigen::Vector3d> next = x;
      std::vector<double> moved(ns, 0.0);
      tbb::parallel_for(std::size_t{0}, ns, [&](std::size_t i) {
        if (state[i] != Free) return;
        std::vector<KdTree::Match> local;
        const Eigen::Vector3f xf = x[i].cast<float>();
        const double hi = h[i];
        // Attraction: density-weighted L1-median of the attraction points within h_i (eq. 5).
        qtree.radius(xf, static_cast<float>(hi), local, false);
        Eigen::Vector3d num = Eigen::Vector3d::Zero();
        double den = 0;
        for (const auto& [j, d2] : local) {
          const Eigen::Vector3d qj = q[j].cast<double>();
          const double r = std::max((x[i] - qj).norm(), 1e-4 * hi);
          const double a = theta(r * r, hi) / r * inv_v[j];
          num += a * qj;
          den += a;
        }
        // Repulsion (b_ii' = theta / r^2) and directionality sigma_i from the samples within h_i.
        st.tree.radius(xf, static_cast<float>(hi), local, false);
        Eigen::Vector3d rep = Eigen::Vector3d::Zero();
        double bsum = 0;
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        for (const auto& [k, d2] : local) {
          const auto other = static_cast<std::size_t>(st.ids[k]);
          if (other == i) continue;
          const Eigen::Vector3d diff = x[i] - x[other];
          const double r2 = std::max(diff.squaredNorm(), 1e-8 * hi * hi);
          const double t = theta(r2, hi);
          const double b = t / r2;
          rep += b * diff;
          bsum += b;
          cov += t * diff * diff.transpose();
        }
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
        const double total = eig.eigenvalues().sum();
        const double s = total > 0 && local.size() > kMinSigmaSamples ? eig.eigenvalues()(2) / total : 0.0;
        sigma[i] = s;
        dir[i] = eig.eigenvectors().col(2);
        Eigen::Vector3d nx = den > 0 ? Eigen::Vector3d(num / den) : x[i];
        if (bsum > 0) nx += o.mu * s * rep / bsum;
        next[i] = x[i] + o.step * (nx - x[i]);
        moved[i] = (next[i] - x[i]).norm() / hi;
      });
      x = std::move(next);
      double sum = 0;
      std::size_t cnt = 0;
      for (std::size_t i = 0; i < ns; ++i) {
        if (state[i] == Free) {
          sum += moved[i];
          ++cnt;
        }
      }
      if (cnt == 0 || sum / static_cast<double>(cnt) < kConverged) break;
    }

    // Branch tracing from the most directional candidates (sec. 4.2).
    st.build(x, state);
    std::vector<int> cand;
    for (std::size_t i = 0; i < ns; ++i) {
      if (state[i] == Free && sigma[i] > o.sigma_branch) cand.push_back(static_cast<int>(i));
    }
    std::sort(cand.begin(), cand.end(), [&](int a, int b) {
      return sigma[static_cast<std::size_t>(a)] != sigma[static_cast<std::size_t>(b)]
                 ? sigma[static_cast<std::size_t>(a)] > sigma[static_cast<std::size_t>(b)]
                 : a < b;
    });
    const double cos_max = std::cos(kTraceConeDeg * M_PI / 180.0);
    std::vector<char> in_chain(ns, 0);
    for (int seed : cand) {
      if (state[static_cast<std::size_t>(seed)] != Free || in_chain[static_cast<std::size_t>(seed)]) continue;
      std::vector<int> chain{seed};
      in_chain[static_cast<std::size_t>(seed)] = 1;
      for (int side = 0; side < 2; ++side) {
        int head = seed;
        Eigen::Vector3d d = (side == 0 ? 1.0 : -1.0) * dir[static_cast<std::size_t>(seed)];
        for (;;) {
          const auto uh = static_cast<std::size_t>(head);
          st.tree.radius(x[uh].cast<float>(), static_cast<float>(h[uh]), nb, true);
          int best = -1;
          for (const auto& [k, d2] : nb) {
            const int j = st.ids[k];
            const auto uj = static_cast<std::size_t>(j);
            if (in_chain[uj] || state[uj] != Free || sigma[uj] <= o.sigma_branch) continue;
            const Eigen::Vector3d step_dir = x[uj] - x[uh];
            if (step_dir.norm() <= 0 || step_dir.normalized().dot(d) < cos_max) continue;
            best = j;
            break;  // nearest first
          }
          if (best < 0) break;
          d = (x[static_cast<std::size_t>(best)] - x[uh]).normalized();
          in_chain[static_cast<std::size_t>(best)] = 1;
          if (side == 0) chain.push_back(best);
          else chain.insert(chain.begin(), best);
          head = best;
        }
      }
      if (chain.size() < kMinBranchSamples) {
        for (int c : chain) in_chain[static_cast<std::size_t>(c)] = 0;
        continue;
      }
      // Branch recentring: Laplacian smoothing of the new branch (ends fixed), then freeze it.
      for (int pass = 0; pass < 3; ++pass) {
        std::vector<Eigen::Vector3d> sm(chain.size());
        for (std::size_t k = 0; k < chain.size(); ++k) {
          const auto c = static_cast<std::size_t>(chain[k]);
          sm[k] = (k == 0 || k + 1 == chain.size())
                      ? x[c]
                      : Eigen::Vector3d(0.5 * x[c] + 0.25 * (x[static_cast<std::size_t>(chain[k - 1])] + x[static_cast<std::size_t>(chain[k + 1])]));
        }
        for (std::size_t k = 0; k < chain.size(); ++k) x[static_cast<std::size_t>(chain[k])] = sm[k];
      }
      for (int c : chain) state[static_cast<std::size_t>(c)] = Frozen;
      // Free samples hugging the branch's interior are redundant copies of it.
      for (std::size_t k = 1; k + 1 < chain.size(); ++k) {
        const auto c = static_cast<std::size_t>(chain[k]);
        st.tree.radius(x[c].cast<float>(), static_cast<float>(kRedundantShare * h[c]), nb, false);
        for (const auto& [m, d2] : nb) {
          const auto j = static_cast<std::size_t>(st.ids[m]);
          if (state[j] == Free && !in_chain[j]) state[j] = Removed;
        }
      }
      chains.push_back(std::move(chain));
    }
    progress.update(static_cast<std::size_t>(step + 1));
    const auto free_count = static_cast<std::size_t>(std::count(state.begin(), state.end(), Free));
    if (free_count == 0 || free_count * 50 < ns) break;
    // h grows per step (the paper: h += h0 / 2), for the free samples only; geometric here, so the
    // samples left at a junction with a small h_i reach their parent's scale in a few steps.
    if (step + 1 < o.max_steps) {
      for (std::size_t i = 0; i < ns; ++i) {
        if (state[i] == Free) h[i] = std::min(h[i] * o.h_growth, std::max(h_max, h[i]));
      }
    }
  }
  progress.end();

  // Stray groups: samples linked to the rest only by an edge longer than kMaxLinkSupports x
  // their supports, in groups under kMinGroupSamples, are outliers of the scan (a bird, a
  // far return); the finishing step would join them across empty space.
  std::size_t stray = 0;
  {
    st.build(x, state);
    UnionFind uf(st.pts.size());
    std::vector<std::uint32_t> idx;
    std::vector<float> d2;
    for (std::size_t k = 0; k < st.pts.size(); ++k) {
      const std::size_t found = st.tree.knn(st.pts[k], kGraphNeighbours + 1, idx, d2);
      const double hk = h[static_cast<std::size_t>(st.ids[k])];
      for (std::size_t m = 0; m < found; ++m) {
        const double hm = h[static_cast<std::size_t>(st.ids[idx[m]])];
        if (std::sqrt(static_cast<double>(d2[m])) <= kMaxLinkSupports * std::max(hk, hm)) uf.unite(static_cast<std::uint32_t>(k), idx[m]);
      }
    }
    std::vector<std::size_t> size(st.pts.size(), 0);
    for (std::size_t k = 0; k < st.pts.size(); ++k) ++size[uf.find(static_cast<std::uint32_t>(k))];
    for (std::size_t k = 0; k < st.pts.size(); ++k) {
      if (size[uf.find(static_cast<std::uint32_t>(k))] < kMinGroupSamples) {
        state[static_cast<std::size_t>(st.ids[k])] = Removed;
        ++stray;
      }
    }
  }

  // The graph: chain edges (half weight), bridges from branch ends, and each sample's nearest
  // other samples.
  SkeletonGraph g;
  std::vector<int> node_of(ns, -1);
  for (std::size_t i = 0; i < ns; ++i) {
    if (state[i] == Removed) continue;
    node_of[i] = static_cast<int>(g.nodes.size());
    g.nodes.push_back(x[i]);
  }
  auto add_edge = [&](std::size_t a, std::size_t b, double factor) {
    const int na = node_of[a], nb2 = node_of[b];
    g.edges.push_back({na, nb2, factor * (x[a] - x[b]).norm()});
  };
  std::vector<int> chain_of(ns, -1);
  for (std::size_t c = 0; c < chains.size(); ++c) {
    for (std::size_t k = 0; k < chains[c].size(); ++k) chain_of[static_cast<std::size_t>(chains[c][k])] = static_cast<int>(c);
    for (std::size_t k = 1; k < chains[c].size(); ++k) {
      add_edge(static_cast<std::size_t>(chains[c][k - 1]), static_cast<std::size_t>(chains[c][k]), 0.5);
    }
  }
  st.build(x, state);
  // Smart bridging (sec. 4.3): each branch end links ahead (along its end direction) to the
  // nearest sample not in its own branch; the link is preferred by the spanning tree.
  const double cos_bridge = std::cos(kBridgeConeDeg * M_PI / 180.0);
  std::size_t bridges = 0;
  for (std::size_t c = 0; c < chains.size(); ++c) {
    const auto& ch = chains[c];
    for (int end = 0; end < 2; ++end) {
      const auto e = static_cast<std::size_t>(end == 0 ? ch.front() : ch.back());
      const auto e2 = static_cast<std::size_t>(end == 0 ? ch[1] : ch[ch.size() - 2]);
      const Eigen::Vector3d d = (x[e] - x[e2]).normalized();
      st.tree.radius(x[e].cast<float>(), static_cast<float>(kBridgeSupports * h[e]), nb, true);
      for (const auto& [k, d2] : nb) {
        const auto j = static_cast<std::size_t>(st.ids[k]);
        if (chain_of[j] == static_cast<int>(c)) continue;
        const Eigen::Vector3d v = x[j] - x[e];
        if (v.norm() <= 0 || v.normalized().dot(d) < cos_bridge) continue;
        add_edge(e, j, 0.5);
        ++bridges;
        break;
      }
    }
  }
  std::vector<std::uint32_t> idx;
  std::vector<float> d2;
  for (std::size_t k = 0; k < st.pts.size(); ++k) {
    const std::size_t found = st.tree.knn(st.pts[k], kGraphNeighbours + 1, idx, d2);
    for (std::size_t m = 0; m < found; ++m) {
      if (idx[m] == k) continue;
      add_edge(static_cast<std::size_t>(st.ids[k]), static_cast<std::size_t>(st.ids[idx[m]]), 1.0);
    }
  }
  if (stats) {
    stats->h0 = h0;
    stats->h_final = *std::max_element(h.begin(), h.end());
    std::vector<double> hs = h_start;
    std::nth_element(hs.begin(), hs.begin() + static_cast<std::ptrdiff_t>(hs.size() / 2), hs.end());
    stats->h_median_start = hs[hs.size() / 2];
    stats->h_min_start = *std::min_element(h_start.begin(), h_start.end());
    stats->steps = steps;
    stats->iterations = iterations;
    stats->branches = chains.size();
    stats->bridges = bridges;
    stats->stray = stray;
    stats->frozen = static_cast<std::size_t>(std::count(state.begin(), state.end(), Frozen));
    stats->samples = ns;
    stats->attraction_points = q.size();
  }
  return g;
}

}  // namespace treerecon

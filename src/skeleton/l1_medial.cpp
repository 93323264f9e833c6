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

namespace treerecon {

namespace {

enum State : std::uint8_t { Free, Frozen, Removed };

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
  Eigen::AlignedBox3f box;
  for (const auto& p : q) box.extend(p);
  const double diag = static_cast<double>(box.diagonal().norm());
  const double J = static_cast<double>(o.input_points > 0 ? o.input_points : q.size());
  const double h0 = o.h0 > 0 ? o.h0 : 2.0 * diag / std::cbrt(J);

  // Density weights v_j = 1 + sum_j' theta(|q_j - q_j'|) at h0.
  std::vector<double> inv_v(q.size());
  tbb::parallel_for(std::size_t{0}, q.size(), [&](std::size_t j) {
    std::vector<KdTree::Match> nb;
    qtree.radius(q[j], static_cast<float>(h0), nb, false);
    double v = 1.0;
    for (const auto& [id, d2] : nb) {
      if (id != j) v += theta(d2, h0);
    }
    inv_v[j] = 1.0 / v;
  });

  // Initial samples: a random subset of Q (partial Fisher-Yates, seeded).
  const std::size_t ns = std::min(o.samples, q.size());
  std::vector<std::uint32_t> perm(q.size());
  std::iota(perm.begin(), perm.end(), 0u);
  Rng rng(o.seed);
  for (std::size_t i = 0; i < ns; ++i) std::swap(perm[i], perm[i + rng.below(q.size() - i)]);
  std::vector<Eigen::Vector3d> x(ns);
  for (std::size_t i = 0; i < ns; ++i) x[i] = q[perm[i]].cast<double>();
  std::sort(x.begin(), x.end(), [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  });
  std::vector<std::uint8_t> state(ns, Free);
  std::vector<double> sigma(ns, 0.0);
  std::vector<Eigen::Vector3d> dir(ns, Eigen::Vector3d::UnitZ());
  std::vector<std::vector<int>> chains;

  double h = h0;
  int steps = 0, iterations = 0;
  SampleTree st;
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
        std::vector<KdTree::Match> nb;
        const Eigen::Vector3f xf = x[i].cast<float>();
        // Attraction: weighted L1-median of the cloud points within h.
        qtree.radius(xf, static_cast<float>(h), nb, false);
        Eigen::Vector3d num = Eigen::Vector3d::Zero();
        double den = 0;
        for (const auto& [j, d2] : nb) {
          const Eigen::Vector3d qj = q[j].cast<double>();
          const double r = std::max((x[i] - qj).norm(), 1e-4 * h);
          const double a = theta(r * r, h) / r * inv_v[j];
          num += a * qj;
          den += a;
        }
        // Repulsion and directionality from the other samples within h.
        st.tree.radius(xf, static_cast<float>(h), nb, false);
        Eigen::Vector3d rep = Eigen::Vector3d::Zero();
        double bsum = 0;
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        for (const auto& [k, d2] : nb) {
          const auto other = static_cast<std::size_t>(st.ids[k]);
          if (other == i) continue;
          const Eigen::Vector3d diff = x[i] - x[other];
          const double r2 = std::max(diff.squaredNorm(), 1e-8 * h * h);
          const double t = theta(r2, h);
          const double b = t / r2;
          rep += b * diff;
          bsum += b;
          cov += t * diff * diff.transpose();
        }
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
        const double total = eig.eigenvalues().sum();
        const double s = total > 0 ? eig.eigenvalues()(2) / total : 0.0;
        sigma[i] = s;
        dir[i] = eig.eigenvectors().col(2);
        Eigen::Vector3d nx = den > 0 ? Eigen::Vector3d(num / den) : x[i];
        if (bsum > 0) nx += o.mu * s * rep / bsum;
        next[i] = nx;
        moved[i] = (nx - x[i]).norm();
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
      if (cnt == 0 || sum / static_cast<double>(cnt) < 0.002 * h) break;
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
    const double cos_max = std::cos(35.0 * 3.14159265358979 / 180.0);
    std::vector<char> in_chain(ns, 0);
    std::vector<KdTree::Match> nb;
    for (int seed : cand) {
      if (state[static_cast<std::size_t>(seed)] != Free || in_chain[static_cast<std::size_t>(seed)]) continue;
      std::vector<int> chain{seed};
      in_chain[static_cast<std::size_t>(seed)] = 1;
      for (int side = 0; side < 2; ++side) {
        int head = seed;
        Eigen::Vector3d d = (side == 0 ? 1.0 : -1.0) * dir[static_cast<std::size_t>(seed)];
        for (;;) {
          st.tree.radius(x[static_cast<std::size_t>(head)].cast<float>(), static_cast<float>(h), nb, true);
          int best = -1;
          for (const auto& [k, d2] : nb) {
            const int j = st.ids[k];
            const auto uj = static_cast<std::size_t>(j);
            if (in_chain[uj] || state[uj] != Free || sigma[uj] <= o.sigma_branch) continue;
            const Eigen::Vector3d step_dir = x[uj] - x[static_cast<std::size_t>(head)];
            if (step_dir.norm() <= 0 || step_dir.normalized().dot(d) < cos_max) continue;
            best = j;
            break;  // nearest first
          }
          if (best < 0) break;
          d = (x[static_cast<std::size_t>(best)] - x[static_cast<std::size_t>(head)]).normalized();
          in_chain[static_cast<std::size_t>(best)] = 1;
          if (side == 0) chain.push_back(best);
          else chain.insert(chain.begin(), best);
          head = best;
        }
      }
      if (chain.size() < 5) {
        for (int c : chain) in_chain[static_cast<std::size_t>(c)] = 0;
        continue;
      }
      // Smooth the new branch (Laplacian, ends fixed), then freeze it.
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
        st.tree.radius(x[static_cast<std::size_t>(chain[k])].cast<float>(), static_cast<float>(0.25 * h), nb, false);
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
    if (step + 1 < o.max_steps) h += 0.5 * h0;
  }
  progress.end();

  // The graph: chain edges (half weight) and each sample's 6 nearest other samples.
  SkeletonGraph g;
  std::vector<int> node_of(ns, -1);
  for (std::size_t i = 0; i < ns; ++i) {
    if (state[i] == Removed) continue;
    node_of[i] = static_cast<int>(g.nodes.size());
    g.nodes.push_back(x[i]);
  }
  for (const auto& c : chains) {
    for (std::size_t k = 1; k < c.size(); ++k) {
      const int a = node_of[static_cast<std::size_t>(c[k - 1])], b = node_of[static_cast<std::size_t>(c[k])];
      g.edges.push_back({a, b, 0.5 * (g.nodes[static_cast<std::size_t>(a)] - g.nodes[static_cast<std::size_t>(b)]).norm()});
    }
  }
  st.build(x, state);
  std::vector<std::uint32_t> idx;
  std::vector<float> d2;
  for (std::size_t k = 0; k < st.pts.size(); ++k) {
    const std::size_t found = st.tree.knn(st.pts[k], 7, idx, d2);
    for (std::size_t m = 0; m < found; ++m) {
      if (idx[m] == k) continue;
      const int a = node_of[static_cast<std::size_t>(st.ids[k])], b = node_of[static_cast<std::size_t>(st.ids[idx[m]])];
      g.edges.push_back({a, b, std::sqrt(static_cast<double>(d2[m]))});
    }
  }
  if (stats) {
    stats->h0 = h0;
    stats->h_final = h;
    stats->steps = steps;
    stats->iterations = iterations;
    stats->branches = chains.size();
    stats->frozen = static_cast<std::size_t>(std::count(state.begin(), state.end(), Frozen));
    stats->samples = ns;
    stats->attraction_points = q.size();
  }
  return g;
}

}  // namespace treerecon

#pragma once
// L1-medial skeleton (Huang, Wu, Cohen-Or, Gong, Zhang, Li, Chen 2013, "L1-medial skeleton of
// point cloud", ACM TOG 32(4) 65). Samples X of the cloud Q contract by the fixed-point
// iteration (their eq. 5 with the density weights of sec. 4.1)
//   x_i <- sum_j q_j a_ij / sum_j a_ij + mu sigma_i sum_i' (x_i - x_i') b_ii' / sum_i' b_ii',
//   a_ij = theta(|x_i - q_j|) / (|x_i - q_j| v_j),  b_ii' = theta(|x_i - x_i'|) / |x_i - x_i'|^2,
//   theta(r) = exp(-r^2 / (h/2)^2),  v_j = 1 + sum_j' theta(|q_j - q_j'|),
// sigma_i = lambda_max / sum(lambda) of the theta-weighted covariance of the samples near x_i.
// The support h starts at h0 = 2 d_bb / cbrt(|J|) and grows by h0 / 2 per step; after each
// step, samples with sigma > 0.9 seed branches traced along their principal direction
// (sec. 4.2), which are smoothed and frozen. Bridge points: branch ends are joined to the
// nearest sample of another branch or of the unfrozen junction samples ahead of the end
// (sec. 4.3); with the samples' neighbour edges, the minimum spanning tree in finish_skeleton
// connects the rest.
// Adaptive support (not in the paper, #17): one h misses 1-2 cm twigs next to a 15 cm trunk.
// Here every attraction point is a candidate sample and is first projected to the medial point
// behind it by a shrinking ball (Ma et al. 2012) on the inner side of its PCA normal (the
// convex side; the centroid where the points lie along a line), which gives its local radius
// r_i; h_i = support_factor x the median r of its surface neighbours, clamped to
// [h_min_spacings x attraction spacing, h_max_factor x h0]. Candidates whose projection is not
// shared by others (a ball shrunk by noise or grown into a gap) are dropped, the rest thinned at
// 0.7 r_i, best-agreeing first. The contraction, tracing, freezing and bridging then run with
// the per-sample h_i.
// Measured (bench/results/skeleton-accuracy.md, #17): after the medial projection, every
// contraction setting tried lost accuracy on the synthetic trees (the samples already sit on
// the axes; the localized median pulls them off where h_i < 2.8 r), so the default runs no
// fixed-point iteration (iterations_per_step = 0) and the graph comes from the projected
// samples' neighbour edges. The paper's setting: adaptive = false, iterations_per_step = 8,
// max_steps = 4, h_growth = 1.5.
#include <cstdint>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/progress.h"
#include "treerecon/skeleton/skeleton_graph.h"

namespace treerecon {

struct L1MedialOptions {
  std::size_t samples = 1000;       // |I| without adaptive support (adaptive: every point of Q, thinned)
  std::size_t attraction_points = 30000;  // Q is voxel-downsampled to about this many
  double mu = 0.35;                  // repulsion weight, in [0, 1/2)
  double sigma_branch = 0.9;         // directionality above which a sample is a branch candidate
  int max_steps = 1;                 // h steps (contraction, then branch tracing)
  double h_growth = 1.0;             // h_i x h_growth per step (free samples)
  int iterations_per_step = 0;       // fixed-point iterations per h (stops earlier on convergence)
  std::size_t input_points = 0;      // |J| for h0 (the full cloud's size); 0 = size of Q
  double h0 = 0.0;                   // 0 = 2 d_bb / cbrt(|J|)
  double step = 1.0;                 // share of each fixed-point move taken (1 = the paper)
  bool adaptive = true;              // per-sample support (above); false = the paper's global h
  double support_factor = 3.5;       // adaptive: h_i = support_factor x medial-ball radius
  double h_min_spacings = 2.5;       // smallest h_i, in attraction-point spacings
  double h_max_factor = 2.0;         // largest h_i, x h0
  std::uint64_t seed = 1;
};

struct L1MedialStats {
  double h0 = 0.0;
  double h_final = 0.0;      // largest h_i at the end
  double h_median_start = 0.0;
  double h_min_start = 0.0;
  std::size_t bridges = 0;
  std::size_t stray = 0;     // samples dropped in small groups far from the rest
  int steps = 0;
  int iterations = 0;
  std::size_t branches = 0;
  std::size_t frozen = 0;   // samples in traced branches
  std::size_t samples = 0;
  std::size_t attraction_points = 0;
};

// `points` are the cloud (relative frame); `tree` indexes them. Returns the graph of the final
// samples: branch chains plus neighbour edges (chain edges weigh half, so the spanning tree
// keeps the traced branches).
SkeletonGraph l1_medial_skeleton(const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                                 const L1MedialOptions& options, Progress& progress, L1MedialStats* stats = nullptr);

}  // namespace treerecon

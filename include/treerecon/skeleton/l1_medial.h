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
// nearest sample of another branch or of the unfrozen junction samples (sec. 4.3, done here
// by a neighbour graph and the minimum spanning tree in finish_skeleton).
#include <cstdint>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/progress.h"
#include "treerecon/skeleton/skeleton_graph.h"

namespace treerecon {

struct L1MedialOptions {
  std::size_t samples = 1000;       // |I|
  std::size_t attraction_points = 10000;  // Q is voxel-downsampled to about this many
  double mu = 0.35;                  // repulsion weight, in [0, 1/2)
  double sigma_branch = 0.9;         // directionality above which a sample is a branch candidate
  int max_steps = 4;                 // h steps (h0, 1.5 h0, ...)
  int iterations_per_step = 8;       // fixed-point iterations per h (stops earlier on convergence)
  std::size_t input_points = 0;      // |J| for h0 (the full cloud's size); 0 = size of Q
  double h0 = 0.0;                   // 0 = 2 d_bb / cbrt(|J|)
  std::uint64_t seed = 1;
};

struct L1MedialStats {
  double h0 = 0.0;
  double h_final = 0.0;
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

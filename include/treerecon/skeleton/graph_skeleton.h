#pragma once
// Graph-based skeleton in the spirit of Xu, Gossett and Chen 2007, "Knowledge and
// heuristic-based modeling of laser-scanned trees" (ACM TOG 26(4), sec. 3): a k-nearest-
// neighbour graph over the points, Dijkstra shortest-path lengths from a root region, points
// binned by path length, connected components inside each bin as clusters, each cluster linked
// to the cluster of a lower bin it touches most.
#include <optional>

#include <Eigen/Core>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/skeleton/skeleton_graph.h"

namespace treerecon {

struct GraphSkeletonOptions {
  std::size_t k = 10;      // neighbours per point in the graph
  double bin_width = 0.0;  // path-length bin (m), > 0
  // Graph edges longer than max(max_edge_factor x spacing, 2 x the point's nearest-neighbour
  // distance) are dropped, so neighbouring branches do not short-cut each other.
  double max_edge_factor = 5.0;
  std::optional<Eigen::Vector3d> root;  // relative frame; unset = the lowest point
};

struct GraphSkeletonStats {
  std::size_t components = 0;       // components of the point graph with a skeleton part
  std::size_t noise_points = 0;     // points in components too small to matter
  std::size_t clusters = 0;
};

// `tree` indexes `points`; `spacing` is the typical point spacing. Components of the point
// graph are skeletonised separately (each from its point nearest the main component) and
// joined by finish_skeleton.
SkeletonGraph graph_skeleton(const std::vector<Eigen::Vector3f>& points, const KdTree& tree, double spacing,
                             const GraphSkeletonOptions& options, GraphSkeletonStats* stats = nullptr);

}  // namespace treerecon

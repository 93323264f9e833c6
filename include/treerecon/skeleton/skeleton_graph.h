#pragma once
// The step shared by both skeleton methods: from an undirected graph of skeleton points (the
// contracted L1-medial samples, or the centroids of the graph method's clusters) to a rooted
// Skeleton. See docs/skeleton.md, "Post-processing".
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/point_cloud.h"
#include "treerecon/core/report.h"
#include "treerecon/core/skeleton.h"

namespace treerecon {

struct SkeletonGraph {
  struct Edge {
    int a = 0;
    int b = 0;
    double weight = 0.0;  // the minimum spanning tree prefers light edges
  };
  std::vector<Eigen::Vector3d> nodes;  // relative to the cloud origin
  std::vector<Edge> edges;
};

struct FinishOptions {
  // Root in the cloud's relative frame; unset = the lowest node, extended down to the bottom
  // of the cloud.
  std::optional<Eigen::Vector3d> root;
  double node_spacing = 0.05;  // resampling step along branches (m), > 0
  // A tip branch shorter than spur_factor x (radius at its junction) + spur_steps x
  // node_spacing is a spur and is removed.
  double spur_factor = 1.0;
  double spur_steps = 2.5;
  // A tip branch whose farthest node lies within spur_factor x (radius at its junction) +
  // spur_reach_steps x node_spacing of its parent's axis is a spur too, whatever its length.
  double spur_reach_steps = 1.0;
  int smooth_iterations = 3;
  // Rounds moving chain nodes across their tangent to their points' trimmed centroid; off by
  // default (measured: 0 rounds 0.886 / 0.894 recall / precision on the 80k synthetic tree,
  // 1 round 0.876 / 0.891).
  int recentre_iterations = 0;
  bool straighten = true;    // restart lateral branches on their parent's axis
  double zone_factor = 3.0;  // branch-base zone: zone_factor x parent radius + step / 2
  // Parent-side junction zone, rebuilt by a Hermite bridge: parent_zone_factor x parent radius
  // + lateral radius + step on either side of a junction (0: off).
  double parent_zone_factor = 1.0;
  // Only junctions whose parent radius is at least this many node spacings are rebuilt.
  double junction_min_radius_steps = 1.5;
  bool extend = true;        // move ends out to the end of their points
};

// Connects the graph's components by their shortest gaps (Boruvka rounds), takes the minimum
// spanning tree from the root (which breaks cycles), prunes spurs, extends the ends to the end
// of the points they stand for, smooths chains (Laplacian), resamples them at node_spacing,
// and estimates each node's radius as the median distance of its nearest cloud points to the
// local axis. `cloud_tree` indexes cloud.positions(). The Skeleton is in world coordinates.
// Throws InputError(source, ...) if the graph is empty.
Skeleton finish_skeleton(const SkeletonGraph& graph, const PointCloud& cloud, const KdTree& cloud_tree,
                         const FinishOptions& options, const std::string& source);

}  // namespace treerecon

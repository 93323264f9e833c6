#pragma once
// `treerecon skeleton`: a cleaned tree point cloud -> a rooted branch skeleton, by the
// L1-medial skeleton (Huang et al. 2013, l1_medial.h) or the graph method (Xu et al. 2007,
// graph_skeleton.h), followed by the shared post-processing (skeleton_graph.h).
// Parameters left at 0 / unset derive from the data (docs/skeleton.md).
#include <cstdint>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "treerecon/core/point_cloud.h"
#include "treerecon/core/progress.h"
#include "treerecon/core/report.h"
#include "treerecon/core/skeleton.h"

namespace treerecon {

enum class SkeletonMethod : std::uint8_t { L1, Graph };

// "l1" / "graph"; throws InputError(option, ...) for anything else.
SkeletonMethod parse_skeleton_method(const std::string& text, const std::string& option = "--method");
const char* skeleton_method_name(SkeletonMethod m);

struct SkeletonOptions {
  SkeletonMethod method = SkeletonMethod::Graph;  // the default measured better (docs/skeleton.md)
  std::size_t samples = 0;              // L1: initial sample count; 0 = 2 % of the points, 300..2500
  std::optional<Eigen::Vector3d> root;  // world coordinates; unset = lowest trunk point
  double root_tolerance = 0.0;          // --root may lie this far from the cloud; 0 = auto
  double node_spacing = 0.0;            // output node spacing; 0 = max(4 x spacing, diagonal / 150)
  double bin_width = 0.0;               // graph: path-length bin; 0 = node spacing
  std::uint64_t seed = 1;
};

// Throws InputError(source, ...) for clouds that are no tree: too few points, all points
// identical, a line, a plane; and for a root too far from the cloud.
Skeleton skeletonize(const PointCloud& cloud, const std::string& source, const SkeletonOptions& options,
                     Progress& progress, Report& report);

// Writes node, branch, tip and junction counts and the total length under "skeleton/".
void report_skeleton(const Skeleton& skeleton, Report& report);

}  // namespace treerecon

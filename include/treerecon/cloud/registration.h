#pragma once
// Rigid registration of two scans of one tree (e.g. front and back): a coarse search over
// rotations about the vertical axis, then robust point-to-plane ICP.
#include <cstdint>

#include <Eigen/Geometry>

#include "treerecon/core/point_cloud.h"

namespace treerecon {

struct IcpOptions {
  double spacing = 0.0;                 // target point spacing (required, > 0)
  std::size_t max_source_points = 20000;// seeded random subsample of the source used by ICP
  int max_iterations = 60;
  double overlap_distance = 0.0;        // a source point overlaps within this; 0 = 3 x spacing
  double initial_gate = 0.0;            // first correspondence cut-off; 0 = from the coarse stage
  bool coarse = true;                   // search rotations about Z (else start from identity)
  int yaw_steps = 36;                   // coarse search: 360 / yaw_steps degrees apart
  std::uint64_t seed = 1;
};

struct IcpResult {
  // Maps source points, expressed in the target's frame (world - target.origin()), onto the
  // target. Apply with transform_into().
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  bool converged = false;
  int iterations = 0;
  double rms = 0.0;      // point-to-plane RMS over overlapping source points (metres)
  double overlap = 0.0;  // share of source sample points with a target point within overlap_distance
  double coarse_yaw_deg = 0.0;  // yaw of the chosen coarse start
};

// Registers `source` onto `target`. Both must be free of non-finite points and hold at
// least 20 points; otherwise throws InternalError (callers check input first).
IcpResult register_icp(const PointCloud& target, const PointCloud& source, const IcpOptions& options);

// `source` moved into `target`'s frame (same origin) by `transform`; normals rotated.
PointCloud transform_into(const PointCloud& source, const PointCloud& target, const Eigen::Isometry3d& transform);

}  // namespace treerecon

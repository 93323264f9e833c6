#pragma once
// Distances between a model surface (triangle mesh) and a point set, both ways, measured from
// the outside: how well the model explains the points, and how much of the model surface no
// point supports ("invented" surface). Point -> surface distances are exact: to the closest
// point of the closest triangle (a triangle BVH). Surface -> points distances are from area
// samples on the mesh (stochastically rounded per triangle, equal weights; deterministic for a
// seed) to their nearest point, so their statistics carry a sampling error: for a share p
// (e.g. the invented share) about sqrt(p (1 - p) / samples), below 0.5 % at 1 cm spacing on
// 1 m^2 or more.
#include <cstdint>
#include <vector>

#include "treerecon/core/mesh.h"
#include "treerecon/core/point_cloud.h"

namespace treerecon {

struct SurfaceDistanceOptions {
  double far_threshold = 0.05;    // m: surface farther than this from every point is "invented"
  double near_threshold = 0.02;   // m: points nearer than this to the surface are "explained"
  double sample_spacing = 0.005;  // m: mean spacing of the area samples on the mesh
  std::size_t max_samples = 4'000'000;  // spacing grows when the surface needs more than this
  // Points -> surface over a seeded random subset of this many points (0: all). The standard
  // error of the mean is then sd / sqrt(max_points), of a share p sqrt(p (1 - p) / max_points).
  std::size_t max_points = 0;
  std::uint64_t seed = 1;
};

struct SurfaceDistances {
  // points -> surface (m)
  double points_mean = 0.0, points_median = 0.0, points_p95 = 0.0, points_max = 0.0;
  double points_near_share = 0.0;  // share of the points nearer than near_threshold
  // surface -> points (m), area weighted
  double surface_mean = 0.0, surface_median = 0.0, surface_p95 = 0.0, surface_max = 0.0;
  double surface_far_share = 0.0;  // share of the mesh area farther than far_threshold
  double surface_area = 0.0;       // m^2
  std::size_t samples = 0;
  double spacing = 0.0;            // the spacing actually used
  std::size_t points = 0;
  std::size_t points_measured = 0;  // points measured (all, or max_points of them)
};

// Meshes and the cloud may have different origins; distances are computed in world
// coordinates shifted to the cloud's origin (float precision near the data). Empty mesh or
// cloud: returns zeros with samples == 0 or points == 0.
SurfaceDistances surface_distances(const std::vector<Mesh>& meshes, const PointCloud& cloud,
                                   const SurfaceDistanceOptions& options = {});

class KdTree;
// The same, with a k-d tree over the cloud's positions already built (e.g. by the caller for
// another stage), so it is not built again; null or empty: built here. Its points must be the
// cloud's (finite) positions: only distances to them are read.
SurfaceDistances surface_distances(const std::vector<Mesh>& meshes, const PointCloud& cloud, const KdTree* cloud_tree,
                                   const SurfaceDistanceOptions& options);

// Per-point distance to the surface (m), same method, for colouring points by error.
std::vector<float> point_to_surface_distances(const std::vector<Mesh>& meshes, const PointCloud& cloud,
                                              const SurfaceDistanceOptions& options = {});

}  // namespace treerecon

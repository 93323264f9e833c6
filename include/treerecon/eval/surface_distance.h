#pragma once
// Distances between a model surface (triangle mesh) and a point set, both ways, measured from
// the outside: how well the model explains the points, and how much of the model surface no
// point supports ("invented" surface). The mesh surface is sampled by area (deterministic for
// a seed); point -> surface distances are exact point-triangle distances to the triangles of
// the nearest samples; surface -> points distances are from each sample to its nearest point.
#include <cstdint>
#include <vector>

#include "treerecon/core/mesh.h"
#include "treerecon/core/point_cloud.h"

namespace treerecon {

struct SurfaceDistanceOptions {
  double far_threshold = 0.05;    // m: surface farther than this from every point is "invented"
  double sample_spacing = 0.005;  // m: mean spacing of the area samples on the mesh
  std::size_t max_samples = 4'000'000;  // spacing grows when the surface needs more than this
  std::uint64_t seed = 1;
};

struct SurfaceDistances {
  // points -> surface (m)
  double points_mean = 0.0, points_median = 0.0, points_p95 = 0.0, points_max = 0.0;
  // surface -> points (m), area weighted
  double surface_mean = 0.0, surface_median = 0.0, surface_p95 = 0.0, surface_max = 0.0;
  double surface_far_share = 0.0;  // share of the mesh area farther than far_threshold
  double surface_area = 0.0;       // m^2
  std::size_t samples = 0;
  double spacing = 0.0;            // the spacing actually used
  std::size_t points = 0;
};

// Meshes and the cloud may have different origins; distances are computed in world
// coordinates shifted to the cloud's origin (float precision near the data). Empty mesh or
// cloud: returns zeros with samples == 0 or points == 0.
SurfaceDistances surface_distances(const std::vector<Mesh>& meshes, const PointCloud& cloud,
                                   const SurfaceDistanceOptions& options = {});

// Per-point distance to the surface (m), same method, for colouring points by error.
std::vector<float> point_to_surface_distances(const std::vector<Mesh>& meshes, const PointCloud& cloud,
                                              const SurfaceDistanceOptions& options = {});

}  // namespace treerecon

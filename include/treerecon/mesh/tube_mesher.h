#pragma once
// Generalized cylinders along every axis of a Skeleton (see Skeleton::axes()).
// Frames by parallel transport along each axis (Hanson and Ma 1995, "Parallel transport
// approach to curve framing"), so sections do not twist where curvature vanishes.
#include <vector>

#include "treerecon/core/mesh.h"
#include "treerecon/core/skeleton.h"

namespace treerecon {

struct TubeOptions {
  // Radial segments grow with the radius: round(radius / reference_radius * max) clamped to
  // [min_radial_segments, max_radial_segments]. A fixed count: set min == max.
  int min_radial_segments = 4;
  int max_radial_segments = 16;
  double reference_radius = 0.1;  // metres: radius at and above which max segments are used
  bool caps = true;               // close tips and the root
  // Bark texture repeats: u once around, v once per this many circumferences along the branch.
  double bark_v_per_circumference = 1.0;
  // Tubes thinner than this are skipped (0 keeps all).
  double min_radius = 0.0;
};

// One mesh, material "bark", smooth normals, UVs (u around, v by arc length along each axis).
// Lateral axes start inside the parent's surface, so junctions show no gap.
Mesh mesh_skeleton(const Skeleton& skeleton, const TubeOptions& options = {});

struct LodResult {
  std::vector<Mesh> meshes;  // LOD0 (full), LOD1 (~40 % of LOD0's triangles), LOD2 (~15 %)
};
// Three levels of detail, each built from the skeleton (fewer rings by curve simplification,
// fewer radial segments, thin twigs dropped), named "<name>_LOD0".."<name>_LOD2".
LodResult mesh_skeleton_lods(const Skeleton& skeleton, const TubeOptions& options = {},
                             const std::string& name = "tree");

}  // namespace treerecon

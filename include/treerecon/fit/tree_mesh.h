#pragma once
// The mesh of a fitted tree: the tube mesher's generalized cylinders (mesh/tube_mesher.h) with
// every junction closed - the open base of each lateral, which the tube mesher leaves inside
// its parent, is capped, so every part is a closed 2-manifold and their union has no hole at
// any junction, whatever the number of children - and optional Catmull-Clark subdivision
// (OpenSubdiv, Pixar; Catmull and Clark 1978). See docs/fit.md for the choice and its measure.
#include <vector>

#include "treerecon/core/mesh.h"
#include "treerecon/core/skeleton.h"
#include "treerecon/fit/fit.h"
#include "treerecon/mesh/tube_mesher.h"

namespace treerecon {

// Topology after welding vertices with identical positions.
struct MeshTopology {
  std::size_t vertices = 0;            // welded
  std::size_t boundary_edges = 0;      // edges with one triangle
  std::size_t non_manifold_edges = 0;  // edges with more than two triangles
  std::size_t inconsistent_edges = 0;  // edges whose two triangles run the same way (flipped)
  std::size_t components = 0;          // connected parts
  bool closed() const { return boundary_edges == 0 && non_manifold_edges == 0 && inconsistent_edges == 0; }
};
MeshTopology mesh_topology(const Mesh& mesh);

// Caps every boundary loop with a fan around its centroid (new vertices, flat normals), wound
// to match the loop's triangles. Returns the number of loops closed.
std::size_t close_boundaries(Mesh& mesh);

// Catmull-Clark subdivision, `levels` times, of a mesh (welded by position first, UVs as
// face-varying data). Quads are split into two triangles; normals are smooth (across UV seams).
// Throws InputError if OpenSubdiv rejects the topology.
Mesh subdivide_catmull_clark(const Mesh& mesh, int levels);

struct TreeMeshOptions {
  TubeOptions tubes;
  int subdivide = 0;  // Catmull-Clark levels (0 = none, at most 4)
};

// mesh_skeleton + close_boundaries (+ subdivision, with ring radii enlarged beforehand by the
// shrinkage of a cubic B-spline on a regular S-gon, 6 / (4 + 2 cos(2 pi / S)), so the limit
// surface keeps the fitted radii).
Mesh tree_mesh(const Skeleton& skeleton, const TreeMeshOptions& options);

// The swept mesh coloured per vertex by |direct - swept| radius of its slice (the nearest
// node surface): blue for none, red for the largest difference, white where the slice had too
// few points. Returns the largest difference (m) in max_difference.
Mesh error_map_mesh(const FitResult& fit, const TubeOptions& tubes, double* max_difference = nullptr);

}  // namespace treerecon

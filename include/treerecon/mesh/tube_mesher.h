#pragma once
// Generalized cylinders along every axis of a Skeleton (see Skeleton::axes()).
// Frames by parallel transport along each axis (Hanson and Ma 1995, "Parallel transport
// approach to curve framing"), so sections do not twist where curvature vanishes.
// See docs/tube-meshing.md.
#include <cstddef>
#include <cstdint>
#include <string>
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
  // Tubes thinner than this are skipped (0 keeps all): an axis whose thickest node is thinner
  // is left out together with every axis that grows from it.
  double min_radius = 0.0;

  // Tip caps. Round: a half spheroid of height tip_dome_height * tip radius, with
  // tip_dome_rings rings when the tip radius is at least 0.25 * reference_radius (thinner tips
  // get a single cone point of the same height). Flat: a disc.
  enum class TipCap : std::uint8_t { Flat, Round };
  TipCap tip_cap = TipCap::Round;
  double tip_dome_height = 0.5;
  int tip_dome_rings = 2;
  // Radii below this (metres; zero radii at tips are common) are raised to it, so every ring
  // has a defined normal and no triangle degenerates to a point.
  double tiny_radius = 1e-4;
  // Embed a procedural bark texture (256 x 512 PNG, deterministic) in the "bark" material.
  bool bark_texture = true;
  // Mesh the axes on several threads (TBB). The result is byte-identical either way.
  bool parallel = true;
};

// Throws InputError("tube options", ...) on unusable options (segments < 3, min > max,
// non-positive or non-finite scales).
void validate_tube_options(const TubeOptions& options);

// One mesh named "tree", material "bark", smooth normals, UVs (u around, v by arc length
// along each axis).
// Lateral axes start inside the parent's surface, so junctions show no gap.
// An empty skeleton, a single node, or nodes that all coincide give an empty mesh (no branch
// to mesh). Throws InputError if the skeleton is invalid (non-finite, negative radius, cycle).
Mesh mesh_skeleton(const Skeleton& skeleton, const TubeOptions& options = {});

struct LodResult {
  std::vector<Mesh> meshes;  // LOD0 (full), LOD1 (~40 % of LOD0's triangles), LOD2 (~15 %)
  std::vector<std::size_t> triangles;  // achieved triangle count per level
  std::vector<double> ratios;          // triangles / LOD0 triangles
  std::vector<double> detail;          // the detail parameter found per level (LOD0: 1)
};
// Three levels of detail, each built from the skeleton (fewer rings by curve simplification,
// fewer radial segments, thin twigs dropped), named "<name>_LOD0".."<name>_LOD2".
LodResult mesh_skeleton_lods(const Skeleton& skeleton, const TubeOptions& options = {},
                             const std::string& name = "tree");

// --- Building blocks, public for tests and for other meshers (e.g. scan reconstructions) ---

// Radial segment count for a tube whose thickest ring has this radius.
int radial_segments(double radius, const TubeOptions& options);

struct TubeFrame {
  Eigen::Vector3d tangent;  // unit
  Eigen::Vector3d normal;   // unit, perpendicular to tangent; binormal = tangent x normal
};
// Tangents by central differences of the unit chords (the bisector at each interior point),
// normals by parallel transport: rotate the previous normal about t_i x t_{i+1} by the angle
// between the tangents (Hanson and Ma 1995), so a normal never turns by more than the tangent.
// initial_normal is projected onto the plane of the first tangent (any perpendicular when it
// is parallel). Coincident consecutive points reuse the previous tangent (never NaN).
std::vector<TubeFrame> parallel_transport_frames(const std::vector<Eigen::Vector3d>& points,
                                                 const Eigen::Vector3d& initial_normal);

// The procedural bark texture as PNG bytes (value noise, deterministic, tiles in u and v): the
// bytes of make_bark_texture_png() embedded at build time (data/textures/bark.png), so no run
// pays the ~45 ms of CPU of making them. The same object on every call.
const std::vector<std::uint8_t>& bark_texture_png();
// Makes the texture from scratch (noise + PNG encoding); data/textures/bark.png holds its
// bytes (tests/mesh: TubeMesher.EmbeddedBarkTextureIsTheGeneratedOne).
std::vector<std::uint8_t> make_bark_texture_png();
// Kept for callers that started the texture early: it is embedded now, so this only touches it.
void prefetch_bark_texture();

}  // namespace treerecon

#pragma once
// Growing a tree inside a bounding volume (the single-view method after Stava et al. 2014,
// "Inverse procedural modelling of trees", and its use of a bounding volume for growth):
// buds, shoots and internodes grown cycle by cycle under apical control and dominance, bud
// death, tropisms and pruning; every new node is tested against the volume's SDF and the
// height limit, and a bud whose next internode would leave the volume goes stale (never grows
// again). Radii by the pipe model, scaled to the trunk width; gravity bending at the end.
// Frame: metres, Y up, root at the origin (glTF convention).
#include <cstdint>
#include <functional>
#include <vector>

#include "treerecon/core/mesh.h"
#include "treerecon/core/progress.h"
#include "treerecon/core/skeleton.h"
#include "treerecon/core/types.h"
#include "treerecon/growth/foliage.h"
#include "treerecon/growth/parameters.h"

namespace treerecon {

// What the growth needs from a bounding volume.
struct GrowthVolume {
  std::function<double(const Eigen::Vector3d&)> distance;  // SDF: < 0 inside, Lipschitz <= 1
  Aabb3d bounds;              // Y-up metres, root at the origin
  double height = 0.0;        // crown top (m): no node grows above it
  double trunk_radius = 0.0;  // half the root width in the mask (m); <= 0: use tip_radius
};

struct GrowthStats {
  int cycles = 0;            // cycles run (stops early when no bud can grow)
  int internodes = 0;        // in the final skeleton (after pruning)
  int shoots = 0;            // shoots (apical axes) created
  int stale_buds = 0;        // buds stopped by the volume or the height limit
  int dead_buds = 0;         // buds killed by chance, age or pruning
  int crowded_buds = 0;      // shoots stopped by space competition (a full grid cell)
  int pruned_internodes = 0; // removed by low-branch pruning
  int bent_branches = 0;     // axes rotated by gravity bending
  int fill_points = 0;       // attraction points left in unfilled parts of the volume after the cycles
  int fill_internodes = 0;   // internodes grown by the space-colonization fill
  int fill_steps = 0;        // fill steps run
  bool internode_cap_reached = false;
  double internode_length = 0.0;  // metres, at cycle 0 after scaling
};

struct GrowthResult {
  Skeleton skeleton;  // Y-up, radii by the pipe model
  GrowthStats stats;
  // Skeleton nodes holding a stale bud (tips whose next internode would have left the volume).
  std::vector<int> stale_nodes;
};

// Throws InputError("volume", ...) when the volume is unusable: no distance function, a crown
// lower than 0.1 m, narrower than 0.05 m, or so thin no internode fits.
void check_growth_volume(const GrowthVolume& volume);

// Grows the skeleton. Deterministic for a given seed. Throws InputError("volume", ...) when the
// volume is too small or thin (see check_growth_volume, and fewer than 3 internodes grown).
GrowthResult grow_skeleton(const GrowthVolume& volume, const GrowthParameters& params, std::uint64_t seed,
                           Progress& progress = Progress::silent());

// Pipe model (Shinozaki et al. 1964; r^n = sum r_i^n at every junction, as used by Stava et
// al.): tips get radius 1, parents accumulate, then everything is scaled so the root radius is
// `root_radius` (or tips are `tip_radius` when root_radius <= 0). Single-child nodes take their
// child's radius.
void assign_pipe_radii(Skeleton& skeleton, double exponent, double root_radius, double tip_radius);

// Front orthographic silhouette coverage of a grown tree against the volume (report metrics).
struct CrownFill {
  double covered_fraction = 0.0;  // |tree ∩ volume| / |volume| in the front view
  double iou = 0.0;               // |tree ∩ volume| / |tree ∪ volume|
  int width = 0, height = 0;      // raster size used
};
CrownFill crown_fill(const GrowthVolume& volume, const Skeleton& skeleton, const Mesh& foliage, int max_side = 256);

// Everything the `image` and `grow` commands need from this module.
struct GrownTree {
  Skeleton skeleton;
  Mesh foliage;        // material "leaves"; empty in winter
  GrowthStats stats;
  std::vector<int> stale_nodes;
  CrownFill fill;      // branches + leaves vs. the volume, front view
  int leaf_cards = 0;
};
GrownTree grow_tree(const GrowthVolume& volume, const GrowthParameters& params, const FoliageOptions& foliage,
                    Season season, std::uint64_t seed, Progress& progress = Progress::silent());

}  // namespace treerecon

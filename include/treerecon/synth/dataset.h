#pragma once
// Synthetic ground truth: a tree grown by the growth module inside a seeded crown volume,
// its exact geometry (skeleton, cylinders, mesh, volume, DBH), simulated scans from several
// viewpoints, a silhouette mask and a shaded photo from one camera. Frame: metres, Z up, the
// root at the origin (the scans' frame; the .glb writer turns it Y-up for glTF viewers).
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "treerecon/core/cylinder_model.h"
#include "treerecon/core/mesh.h"
#include "treerecon/core/progress.h"
#include "treerecon/core/skeleton.h"
#include "treerecon/eval/camera.h"
#include "treerecon/growth/growth.h"
#include "treerecon/synth/scanner.h"

namespace treerecon::synth {

struct TreeSpec {
  std::string species = "oak";  // preset name or PARAMS.json
  std::uint64_t seed = 1;
  double height = 0.0;          // m; <= 0: drawn in [4, 7] m from the seed
  int max_cycles = 12;          // growth cycles at most (the species' own count when lower)
  bool leaves = false;          // summer foliage (else a bare, winter tree)
};

struct SynthTree {
  TreeSpec spec;
  double height = 0.0;      // the crown volume's height (m)
  Skeleton skeleton;        // Z-up
  Mesh bark;                // material "bark", Z-up
  Mesh foliage;             // material "leaves"; empty without leaves
  CylinderModel cylinders;  // from the skeleton
  TreeSummary summary;
  GrowthStats stats;
  std::vector<Mesh> meshes() const;  // bark, then foliage when present
};

// Grows one tree. Deterministic in spec. Throws InputError for an unknown species or a
// parameter file the growth cannot use.
SynthTree make_tree(const TreeSpec& spec, Progress& progress = Progress::silent());

struct SensorSetup {
  int views = 4;
  NoiseModel noise = tls_noise();
  int columns = 320, rows = 320;  // rays per view
  bool ground = true;             // a ground square under the tree occludes and returns points
  int photo_width = 512, photo_height = 512;
};

// The camera of the mask and photo: level, in front of the tree (at -Y, looking +Y), the
// whole tree in a 30 degree vertical field of view with a 5 % margin.
PinholeCamera front_camera(const Aabb3d& tree, int width, int height);

// Shaded photo (sky, ground, sun with shadows, bark and leaf colours) by ray casting.
RgbImage render_photo(const RayCaster& caster, const PinholeCamera& camera, std::uint64_t seed);

// Writes one tree's folder (layout in docs/synth.md) and returns its entry for dataset.json.
// `seed` selects the scan noise. Files are written atomically; the folder is created.
nlohmann::json write_tree_folder(const std::string& dir, const SynthTree& tree, const SensorSetup& sensors,
                                 std::uint64_t seed);

}  // namespace treerecon::synth

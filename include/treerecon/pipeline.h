#pragma once
// One call per pipeline (issue #18, docs/embedding.md): in-memory inputs and an options struct
// in, every product out. `treerecon image|volume|grow|cloud|fit`, the viewer and the Python
// module are thin callers (parse, call, write), so no step is written twice.
//
// Conventions: `progress` gets stage progress and every warning (Progress::Output::None prints
// nothing; set a warning listener) and is polled for cancellation between stages and in long
// loops (Progress::cancel -> throws Cancelled). `report` is optional: when given, stages and
// metrics go there; when null, to the result's own `report`. Bad input throws InputError naming
// `source`; nothing is written to disk.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "treerecon/cloud/up_axis.h"
#include "treerecon/cloud/wood_leaf.h"
#include "treerecon/core/cylinder_model.h"
#include "treerecon/core/mesh.h"
#include "treerecon/core/point_cloud.h"
#include "treerecon/core/progress.h"
#include "treerecon/core/report.h"
#include "treerecon/core/skeleton.h"
#include "treerecon/fit/fit.h"
#include "treerecon/fit/tree_mesh.h"
#include "treerecon/growth/foliage.h"
#include "treerecon/growth/growth.h"
#include "treerecon/growth/silhouette_tree.h"
#include "treerecon/image/image.h"
#include "treerecon/image/mask.h"
#include "treerecon/mesh/tube_mesher.h"
#include "treerecon/sdf/volume.h"
#include "treerecon/skeleton/skeletonize.h"

namespace treerecon {

// ---------------------------------------------------------------- photo / mask / volume -> tree

// With a silhouette: Silhouette builds the tree from the mask's medial axis (its front view is
// the mask, growth/silhouette_tree.h); Volume grows the species' growth model inside the
// bounding volume (growth/growth.h). Without a silhouette (a volume alone) always Volume.
enum class TreeModel : std::uint8_t { Silhouette, Volume };

struct GrowOptions {
  std::string species = "oak";  // preset name (oak maple birch pine willow apple acacia) or PARAMS.json
  Season season = Season::Summer;
  std::uint64_t seed = 1;       // same input and seed, same bytes
  bool lod = false;             // three levels of detail (~100 %, 40 %, 15 % of the bark triangles)
  double leaf_density = 1.0;    // multiplies the season's leaf count
  double leaf_size = 1.0;       // multiplies the season's leaf size
  TreeModel model = TreeModel::Silhouette;
  // The finished tree's front silhouette against the mask (iou_mask): rasterising costs about
  // as much as the growth on a 1024^2 photo, so only on request.
  bool measure = false;
};

struct PhotoOptions {
  MaskOptions mask;
  VolumeOptions volume;  // height_m: the tree's height in metres
  GrowOptions grow;
  // A drawn mask with several trees standing on the same ground: grow each from its own
  // silhouette (Silhouette model only; other_trees_in_mask).
  bool other_trees = true;
};

// The silhouette and the bounding volume made from it (stages 1-3 of the single-view method).
struct PhotoVolume {
  MaskResult mask;
  Volume volume;
  SilhouetteAnalysis analysis;
};

struct PhotoTree {
  std::optional<MaskResult> mask;        // set by tree_from_photo / tree_from_mask
  Volume volume;
  GrownTree tree;                        // skeleton (Y up, metres), leaves, growth statistics, crown fill
  std::vector<SilhouetteTree> others;    // further trees of a drawn mask, same frame
  std::vector<Mesh> lods;                // bark + leaves of every tree; LOD 0 first, one without `lod`
  std::optional<double> iou_mask;        // GrowOptions::measure with a mask
  Report report;                         // when no Report* was given
};

// Photo or mask file -> cleaned silhouette -> volume (the sequence shared by `image`, `volume`
// and the viewer). Mask warnings and a low automatic-mask confidence go to `progress`;
// `step` names the progress steps ("image: silhouette").
PhotoVolume volume_from_photo(const std::string& path, const MaskOptions& mask, const VolumeOptions& volume,
                              Progress& progress = Progress::silent(), Report* report = nullptr,
                              const std::string& step = "image");
// The same from a silhouette in memory (white = tree), cleaned as a drawn mask is.
PhotoVolume volume_from_mask(const Mask& mask, const VolumeOptions& volume, const std::string& source,
                             Progress& progress = Progress::silent(), Report* report = nullptr);

// Grows a tree in `volume` and meshes it (LODs with thinned leaves). `mask`: the silhouette the
// volume was built from, when there is one; `other_trees`: further silhouettes of a drawn mask.
PhotoTree tree_from_volume(const Volume& volume, const GrowOptions& options, const std::string& source,
                           Progress& progress = Progress::silent(), Report* report = nullptr,
                           const Mask* mask = nullptr, const std::vector<Mask>& other_trees = {});
// Photo (or mask) file -> tree: volume_from_photo then tree_from_volume.
PhotoTree tree_from_photo(const std::string& path, const PhotoOptions& options,
                          Progress& progress = Progress::silent(), Report* report = nullptr);
// Silhouette in memory -> tree.
PhotoTree tree_from_mask(const Mask& mask, const PhotoOptions& options, const std::string& source = "mask",
                         Progress& progress = Progress::silent(), Report* report = nullptr);

// The other trees of a drawn mask: components of `raw` (the mask before clean_mask kept one
// tree) that are not part of `kept`, cover at least 1 % of the drawing, stand on the same ground
// (their lowest row within 2 % of the height of the kept tree's) and are at least 40 px tall.
// One mask per tree, largest first.
std::vector<Mask> other_trees_in_mask(const Mask& raw, const Mask& kept);
// Every `step`-th leaf card (4 vertices, 2 triangles each), scaled up by sqrt(step) about its
// centre so the crown keeps roughly the same coverage: fewer, larger leaves for distant LODs.
Mesh thin_foliage(const Mesh& leaves, std::size_t step);

// ---------------------------------------------------------------- scan -> tree

struct CloudOptions {
  // Metres per input unit (metres_per_unit(parse_length_unit("mm"))); unset: metres, with a
  // warning when the extent does not look like metres.
  std::optional<double> metres_per_unit;
  UpChoice up = UpChoice::Auto;          // the input's up axis; outputs stay in the input's frame
  SkeletonMethod method = SkeletonMethod::Graph;
  std::optional<Eigen::Vector3d> root;   // root point, input units and frame (default: lowest trunk point)
  bool leaves = true;                    // leaf cards where the scan has leaves
  Season season = Season::Summer;        // of the leaf cards
  // Fit (fit/fit.h): tip_radius, slice_half_width, sample_distance, min_points, recenter. Its
  // seed is replaced by `seed`.
  FitOptions fit;
  int subdivide = 0;                     // Catmull-Clark levels 0..4
  int segments = 16;                     // radial segments of the thickest tubes, 3..256
  bool error_map = false;                // the mesh coloured by |direct - swept| radius
  // Accuracy figures (skeleton support, surface distances): a fifth of the reconstruction's
  // time, so only on request.
  bool measure = false;
  std::uint64_t seed = 1;                // every random choice (RANSAC, samples, leaf cards)
};

struct CloudTree {
  UpFrame frame;                  // the input's up axis
  PointCloud cleaned;             // cleaned (merged) cloud, input frame and units metres
  WoodLeafResult classes;         // one class per point of `cleaned` (tree_from_cloud)
  FitResult fit;                  // fitted skeleton, residuals and statistics (Z up)
  Skeleton skeleton;              // the fitted skeleton, input frame
  Mesh mesh;                      // bark (+ leaf cards), input frame
  MeshTopology topology;          // of the bark
  CylinderModel cylinders;        // TreeQSM-style cylinder table, input frame
  TreeSummary summary;            // volumes, height, DBH, branches, crown
  std::optional<Mesh> error_map;  // CloudOptions::error_map, input frame
  double error_map_max = 0.0;     // largest |direct - swept| radius difference, m
  Report report;                  // when no Report* was given
};

// The input's up axis: `choice`, or detected for Auto (a warning when it is not Z). Turns
// `cloud` Z-up (the scan pipelines work Z-up) and records input/up_axis in `report`.
UpFrame turn_to_z_up(PointCloud& cloud, UpChoice choice, const std::string& source,
                     Progress& progress = Progress::silent(), Report* report = nullptr);

// A tree scan -> units -> Z up -> one tree (a scan of several keeps the one nearest the centre
// or the root) -> clean -> wood/leaf -> skeleton -> fit -> mesh -> cylinders and summary.
CloudTree tree_from_cloud(PointCloud points, const CloudOptions& options, const std::string& source = "cloud",
                          Progress& progress = Progress::silent(), Report* report = nullptr);
// Two scans of one tree, the second registered onto the first and merged.
CloudTree tree_from_scans(PointCloud first, PointCloud second, const CloudOptions& options,
                          const std::string& source = "cloud", const std::string& second_source = "second",
                          Progress& progress = Progress::silent(), Report* report = nullptr);
// An existing (for example edited) skeleton of `points`, in the same units and frame, fitted
// (`treerecon fit`): no cleaning, no classification.
CloudTree fit_tree(PointCloud points, Skeleton skeleton, const CloudOptions& options,
                   const std::string& source = "cloud", const std::string& skeleton_source = "skeleton",
                   Progress& progress = Progress::silent(), Report* report = nullptr);

}  // namespace treerecon

#pragma once
// Shared by `treerecon image` and `treerecon grow`: the growth options and the outputs of a
// grown tree (the growth and meshing are tree_from_volume, pipeline.h).
#include <string>

#include "command.h"
#include "treerecon/pipeline.h"

namespace treerecon::cli {

struct GrowArgs {
  std::string output;
  std::string species = "oak";
  std::string season = "summer";
  std::uint64_t seed = 1;
  std::string preview, splines, volume_out;
  bool lod = false;
  double leaf_density = 1.0, leaf_size = 1.0;
  // With a silhouette: "silhouette" builds the tree from the mask's medial axis (its front view
  // is the mask); "volume" grows the species' growth model inside the bounding volume.
  std::string tree = "silhouette";
};

// Adds the options both commands share to `sub`.
void add_grow_options(CLI::App& sub, GrowArgs& args);
// Checks the output names before any work, so a bad name fails fast and writes nothing.
void check_grow_outputs(const GrowArgs& args);
// The library's options; the silhouette IoU is measured only for --report.
GrowOptions grow_options(const GrowArgs& args, const Context& ctx);
// Writes every requested output of `tree` (volume, splines, preview, meshes) and the summary line.
void write_grown_tree(const PhotoTree& tree, const GrowArgs& args, Context& ctx);

}  // namespace treerecon::cli

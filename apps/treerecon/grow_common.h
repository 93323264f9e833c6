#pragma once
// Shared by `treerecon image` and `treerecon grow`: grow a tree in a bounding volume, mesh it
// (bark by the tube mesher, leaf cards), measure it and write every requested output.
#include <optional>
#include <string>
#include <vector>

#include "command.h"
#include "treerecon/image/image.h"
#include "treerecon/sdf/volume.h"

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
// `mask`: the input silhouette when there is one (the IoU target is measured against it).
// `other_trees`: further trees of a drawn mask (other_trees_in_mask), each grown from its own
// silhouette in the same frame and written with the main one (silhouette trees only).
void grow_and_write(const Volume& volume, const std::optional<Mask>& mask, const std::string& source,
                    const GrowArgs& args, Context& ctx, const std::vector<Mask>& other_trees = {});

// The other trees of a drawn mask: components of `raw` (the mask before clean_mask kept one
// tree) that are not part of `kept`, cover at least 1 % of the drawing, stand on the same ground
// (their lowest row within 2 % of the height of the kept tree's) and are at least 40 px tall.
// One mask per tree, largest first.
std::vector<Mask> other_trees_in_mask(const Mask& raw, const Mask& kept);

}  // namespace treerecon::cli

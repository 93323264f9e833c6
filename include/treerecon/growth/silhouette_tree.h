#pragma once
// A tree whose front silhouette is a given mask, from the 2D medial axis of the silhouette
// (Blum 1967): the mask is thinned (Zhang and Suen 1984) to a one-pixel skeleton, which is traced
// from the root into a rooted tree graph (spurs shorter than their radius pruned) and lifted into
// 3D in the front plane, with seeded depth offsets per branch. Tube radii come from the Euclidean
// distance transform (Felzenszwalb and Huttenlocher 2012).
//
// Thin parts of the silhouette (the mask minus its opening by a disk of the crown scale) are wood
// seen directly: trunk(s), limbs, twigs keep the radius the distance transform gives, so leaning
// and curved trunks, several stems, forks and leafless drawings come out where they are drawn.
// The blob parts (foliage masses) are the crown: their medial axis becomes the main limbs (radii
// by the pipe model from the wood they grow from), twigs grow from the nearest limb to seeded
// points spread over the blob (a one-step space colonisation, Runions et al. 2007), and leaf
// cards on the twigs are clipped to the silhouette lifted into a rounded solid (|z| <= the
// in-plane distance to the edge), so the front view ends where the mask does.
// A mask with no trunk (a crown only) gets a trunk under the crown's centre, its width and
// visible height from the crown's size, with a warning.
//
// Frame: metres, Y up, the root at the origin; image column px maps to x = (px + 0.5 - axis_px) *
// scale, image row py to y = (root_row_px - py - 0.5) * scale.
#include <cstdint>
#include <string>
#include <vector>

#include "treerecon/core/mesh.h"
#include "treerecon/core/skeleton.h"
#include "treerecon/growth/foliage.h"
#include "treerecon/growth/parameters.h"

namespace treerecon {

// A binary raster: width * height bytes, non-zero = tree (the image module's Mask layout).
struct SilhouetteRaster {
  int width = 0, height = 0;
  const std::vector<std::uint8_t>* pixels = nullptr;
};

struct SilhouetteFrame {
  double scale_m_per_px = 0;  // metres per pixel
  double axis_px = 0;         // image column of x = 0 (continuous, pixel edges at integers)
  double root_row_px = 0;     // image row edge of y = 0
};

struct SilhouetteTreeOptions {
  std::uint64_t seed = 1;
  Season season = Season::Summer;
  double twig_spacing = 0.6;  // crown points per leaf length: spacing of the twig ends, in leaf lengths
};

// Measurements of the silhouette's wood, in pixels (for reports and tests).
struct SilhouetteWood {
  double trunk_width_px = 0;  // just above the root, from the trunk's medial axis
  double trunk_lean = 0;      // horizontal over vertical run of the trunk's lowest part; > 0 leans right
  int stems = 0;              // branches of the medial axis leaving the trunk below the crown
  bool crown_only = false;    // no trunk in the mask: one was added
  double root_px = 0;         // column of the root
  int crown_pixels = 0;       // pixels in the blob (crown) part
  int wood_pixels = 0;        // pixels in the thin (wood) part
};

struct SilhouetteTree {
  Skeleton skeleton;  // Y up, metres
  Mesh foliage;       // material "leaves"; empty in winter
  SilhouetteWood wood;
  int twigs = 0;
  int leaf_cards = 0;
  std::vector<std::string> warnings;
};

// Builds the tree. Throws InputError(source, ...) when the silhouette is empty or smaller than
// 8 pixels high.
SilhouetteTree grow_silhouette_tree(const SilhouetteRaster& mask, const SilhouetteFrame& frame,
                                    const GrowthParameters& params, const FoliageOptions& foliage,
                                    const SilhouetteTreeOptions& options, const std::string& source);

// Exact squared Euclidean distance transform (Felzenszwalb and Huttenlocher 2012): per pixel the
// squared distance to the nearest pixel where `site` is non-zero (a large value if none).
std::vector<float> squared_distance_transform(const std::vector<std::uint8_t>& site, int width, int height);

// Zhang-Suen thinning in place (non-zero = foreground); the border row and column must be 0.
void thin_zhang_suen(std::vector<std::uint8_t>& image, int width, int height);

}  // namespace treerecon

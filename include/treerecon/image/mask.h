#pragma once
// Stage 1 and 2 of the single-view method: a tree silhouette from a photo (or a given mask),
// cleaned so holes and ragged edges do not distort the radii measured from it.
#include <string>
#include <vector>

#include "treerecon/core/progress.h"
#include "treerecon/core/report.h"
#include "treerecon/image/image.h"

namespace treerecon {

struct MaskOptions {
  bool force_mask = false;  // treat the input as a mask even if it has grey levels (> 50 % = tree)
  int work_size = 480;      // photos are segmented at most this many pixels on the longer side
  int grabcut_iterations = 2;
};

struct MaskResult {
  Mask mask;                // cleaned silhouette of the kept component, input resolution
  Mask raw;                 // before clean-up (photo: the segmentation, mask: the binarised input)
  bool from_photo = false;  // false: the input was a mask
  std::string mode;         // "photo", "mask", "alpha"
  int components = 0;       // significant components found before keeping the grounded one
  std::vector<std::string> warnings;
};

// Reads `path` and returns the cleaned silhouette. Photos are segmented automatically (sky
// model in CIE Lab + Otsu, ground line, GrabCut); black-and-white PNGs, or any input with
// `force_mask`, are used as masks; PNGs with transparency use alpha as the mask.
// Throws InputError for inputs with nothing tree-like (all black or white, tiny, no tree).
MaskResult extract_mask(const std::string& path, const MaskOptions& options = {}, Report* report = nullptr);

// The segmentation of a decoded photo (exposed for tests). `source` names the input in errors.
Mask segment_photo(const RgbImage& photo, const std::string& source, const MaskOptions& options,
                   std::vector<std::string>& warnings);

// Morphological closing then opening and a median blur with kernels scaled to the silhouette
// (`strength` 0 keeps drawn masks pixel-exact, 1 is for photos), then keeps the grounded
// component. Throws InputError (naming `source`) when nothing of usable size remains.
Mask clean_mask(const Mask& mask, double strength, const std::string& source, std::vector<std::string>& warnings,
                int* components = nullptr);

// Keeps the largest component whose lowest row reaches the ground (the lowest foreground row of
// the mask, within `tolerance_px`); warns when other large components are dropped.
Mask keep_grounded_component(const Mask& mask, int tolerance_px, std::vector<std::string>& warnings,
                             int* components = nullptr);

}  // namespace treerecon

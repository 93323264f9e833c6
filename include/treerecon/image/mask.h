#pragma once
// Stage 1 and 2 of the single-view method: a tree silhouette from a photo (or a given mask),
// cleaned so holes and ragged edges do not distort the radii measured from it.
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "treerecon/core/progress.h"
#include "treerecon/core/report.h"
#include "treerecon/image/grabcut.h"
#include "treerecon/image/image.h"

namespace treerecon {

struct MaskOptions {
  bool force_mask = false;  // treat the input as a mask even if it has grey levels (> 50 % = tree)
  int work_size = 480;      // photos are segmented at most this many pixels on the longer side
  int grabcut_iterations = 2;
  std::optional<PixelBox> box;              // photos: GrabCut from this box (photo pixels) instead of the automatic mask
  std::optional<std::array<int, 2>> pick;   // photos: take the candidate tree at or nearest this pixel (x, y)
};

// Below this confidence the automatic mask is reported as uncertain and the commands say how to
// give a better one (--box, --pick, the mask tool of `treerecon view`).
inline constexpr double kLowMaskConfidence = 0.5;

struct MaskResult {
  Mask mask;                // cleaned silhouette of the kept component, input resolution
  Mask raw;                 // before clean-up (photo: the segmentation, mask: the binarised input)
  bool from_photo = false;  // false: the input was a mask
  std::string mode;         // "photo", "mask", "alpha"
  int components = 0;       // significant components found before keeping the grounded one
  // How much to trust an automatic photo mask, in [0, 1] (1 for masks, alpha and --box): the
  // product of GrabCut's agreement with the colour/texture candidate, the share of the tree far
  // from every sky colour, whether it reaches the ground, frame contact and rival trees.
  double confidence = 1.0;
  std::vector<std::string> warnings;
};

// Reads `path` and returns the cleaned silhouette. Photos are segmented automatically (sky
// model in CIE Lab + Otsu, ground line, GrabCut); black-and-white PNGs, or any input with
// `force_mask`, are used as masks; PNGs with transparency use alpha as the mask.
// Throws InputError for inputs with nothing tree-like (all black or white, tiny, no tree).
MaskResult extract_mask(const std::string& path, const MaskOptions& options = {}, Report* report = nullptr);

// An automatic photo mask and how much to trust it (see MaskResult::confidence).
struct PhotoSegmentation {
  Mask mask;               // input resolution
  double confidence = 0;   // in [0, 1]
  int candidates = 0;      // candidate trees found
};

// The segmentation of a decoded photo: sky seeds (smooth regions at the top and upper sides) and a
// clustered sky colour model, the horizon, candidate trees above it (the one nearest the centre, or
// at `options.pick`), the trunk continued below the horizon, then GrabCut. With `options.box`,
// GrabCut from the box (mask_from_box). Throws InputError (naming `source`, saying what to do) when
// no sky or no tree is found.
PhotoSegmentation segment_photo_scored(const RgbImage& photo, const std::string& source, const MaskOptions& options,
                                       std::vector<std::string>& warnings);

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

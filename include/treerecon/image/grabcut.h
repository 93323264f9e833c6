#pragma once
// Interactive masks: GrabCut (Rother, Kolmogorov and Blake 2004, "GrabCut: interactive foreground
// extraction using iterated graph cuts") from a box around the tree, or refining a mask with
// strokes that add or remove pixels. Used by `--box` and by the mask tool in `treerecon view`.
#include <string>

#include "treerecon/image/image.h"

namespace treerecon {

// A pixel rectangle [x0, x1) x [y0, y1) in photo coordinates.
struct PixelBox {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width() const noexcept { return x1 - x0; }
  int height() const noexcept { return y1 - y0; }
};

struct GrabCutOptions {
  int iterations = 3;    // GrabCut's EM iterations (colour models and graph cut)
  int work_size = 640;   // the photo is cut at most this many pixels on its longer side, then upsampled
};

// Everything outside `box` is background, everything inside is probably tree. Throws InputError
// (naming `source`) when the box is outside the photo or smaller than 8 x 8 pixels.
Mask mask_from_box(const RgbImage& photo, const PixelBox& box, const std::string& source,
                   const GrabCutOptions& options = {});

// Refines `current` (same size as the photo, may be empty = nothing yet): pixels set in `add` are
// tree for sure, in `remove` background for sure (both may be empty, i.e. 0 x 0); the rest starts
// from `current` (probably tree / probably background) and is decided by GrabCut inside the box
// around the mask and the strokes. Throws InputError when the sizes differ.
Mask refine_mask(const RgbImage& photo, const Mask& current, const Mask& add, const Mask& remove,
                 const std::string& source, const GrabCutOptions& options = {});

// Parses "X0,Y0,X1,Y1" (pixels); throws InputError(`what`, ...) on anything else.
PixelBox parse_pixel_box(const std::string& text, const std::string& what = "--box");

}  // namespace treerecon

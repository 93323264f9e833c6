#include "mask_common.h"

#include <charconv>

#include "treerecon/core/error.h"
#include "treerecon/image/grabcut.h"

namespace treerecon::cli {

void add_mask_options(CLI::App& sub, MaskArgs& args) {
  sub.add_option("--box", args.box, "Photo: GrabCut from this box around the tree, X0,Y0,X1,Y1 in pixels");
  sub.add_option("--pick", args.pick, "Photo: take the tree at (or nearest) pixel X,Y when there are several");
}

void apply_mask_options(const MaskArgs& args, MaskOptions& options) {
  if (!args.box.empty()) options.box = parse_pixel_box(args.box, "--box");
  if (!args.pick.empty()) {
    int v[2];
    const char* p = args.pick.data();
    const char* end = p + args.pick.size();
    bool ok = true;
    for (int i = 0; i < 2 && ok; ++i) {
      const auto r = std::from_chars(p, end, v[i]);
      ok = r.ec == std::errc() && (i == 1 ? r.ptr == end : (r.ptr < end && *r.ptr == ','));
      p = r.ptr + 1;
    }
    if (!ok || v[0] < 0 || v[1] < 0) throw InputError("--pick", "expected X,Y in pixels (>= 0), got '" + args.pick + "'");
    options.pick = std::array<int, 2>{v[0], v[1]};
  }
  if (options.box && options.pick) throw InputError("--pick", "give either --box or --pick, not both");
}

}  // namespace treerecon::cli

// treerecon image INPUT -o TREE.glb: one photo (or mask) -> volume -> growth -> tree mesh.
#include "grow_common.h"
#include "mask_common.h"
#include "treerecon/pipeline.h"

namespace treerecon::cli {
namespace {

const bool registered = register_command(
    "image", "One photo or silhouette mask -> a grown, textured 3D tree (glTF/OBJ)", [](CLI::App& sub) -> CommandBody {
      auto a = std::make_shared<GrowArgs>();
      auto input = std::make_shared<std::string>();
      auto height = std::make_shared<double>(10.0);
      auto force_mask = std::make_shared<bool>(false);
      auto mask_args = std::make_shared<MaskArgs>();
      auto mask_out = std::make_shared<std::string>();
      sub.add_option("input", *input, "Photo (JPEG/PNG) or black-and-white mask PNG (white = tree)")->required();
      add_grow_options(sub, *a);
      sub.add_option("--height", *height, "Tree height in metres")->check(CLI::PositiveNumber)->default_val(10.0);
      sub.add_option("--volume-out", a->volume_out, "Also write the bounding volume (VOLUME.json)");
      sub.add_flag("--mask", *force_mask, "Treat INPUT as a mask (grey levels >= 50 % are tree)");
      add_mask_options(sub, *mask_args);
      sub.add_option("--mask-out", *mask_out, "Write the cleaned silhouette mask (PNG)");
      sub.add_option("--tree", a->tree,
                     "silhouette: limbs, trunk(s) and crown from the mask's medial axis, so the tree's front view is the "
                     "mask; volume: the species' growth model grown inside the bounding volume (branching by species)")
          ->check(CLI::IsMember({"silhouette", "volume"}))
          ->default_val("silhouette");
      return [a, input, height, force_mask, mask_args, mask_out](Context& ctx) {
        check_grow_outputs(*a);
        PhotoOptions po;
        po.mask.force_mask = *force_mask;
        apply_mask_options(*mask_args, po.mask);
        po.volume.height_m = *height;
        po.grow = grow_options(*a, ctx);
        const PhotoTree t = tree_from_photo(*input, po, ctx.progress, &ctx.report);
        if (!mask_out->empty()) write_png(*mask_out, t.mask->mask);
        write_grown_tree(t, *a, ctx);
      };
    });

}  // namespace
}  // namespace treerecon::cli

// treerecon image INPUT -o TREE.glb: one photo (or mask) -> volume -> growth -> tree mesh.
#include <filesystem>

#include "grow_common.h"
#include "mask_common.h"
#include "treerecon/image/mask.h"
#include "treerecon/sdf/volume.h"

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
        ctx.progress.begin("image: silhouette");
        MaskOptions mo;
        mo.force_mask = *force_mask;
        apply_mask_options(*mask_args, mo);
        MaskResult mr = extract_mask(*input, mo, &ctx.report);
        for (const auto& w : mr.warnings) ctx.progress.warn(*input + ": " + w);
        report_mask_confidence(mr, *input, ctx);
        if (!mask_out->empty()) write_png(*mask_out, mr.mask);
        ctx.progress.begin("image: volume");
        VolumeOptions vo;
        vo.height_m = *height;
        Volume v = build_volume(mr.mask, vo, *input, &ctx.report);
        v.source.path = std::filesystem::path(*input).filename().string();
        v.source.mode = mr.mode;
        ctx.progress.end();
        ctx.report.set("input/mode", mr.mode);
        ctx.report.set("volume/primitives", v.primitives().size());
        ctx.report.set("volume/silhouette_complete", v.silhouette_complete);
        // A drawn mask with several trees on the same ground: grow each (a photo's segmentation
        // has already picked one tree; --pick chooses another).
        std::vector<Mask> others;
        if (!mr.from_photo && a->tree == "silhouette") others = other_trees_in_mask(mr.raw, mr.mask);
        if (!others.empty())
          ctx.progress.warn(*input + ": the mask shows " + std::to_string(1 + others.size()) +
                            " trees standing on the same ground: grew each from its own silhouette (the volume is "
                            "the largest's)");
        grow_and_write(v, mr.mask, *input, *a, ctx, others);
      };
    });

}  // namespace
}  // namespace treerecon::cli

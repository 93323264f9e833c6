// treerecon grow --volume VOLUME.json -o TREE.glb: grow a tree in a volume made earlier.
#include "grow_common.h"
#include "treerecon/sdf/volume.h"

namespace treerecon::cli {
namespace {

const bool registered = register_command(
    "grow", "Grow a tree (growth model, pipe radii, leaves) inside a bounding volume", [](CLI::App& sub) -> CommandBody {
      auto a = std::make_shared<GrowArgs>();
      auto volume_path = std::make_shared<std::string>();
      sub.add_option("--volume", *volume_path, "VOLUME.json from `treerecon volume`")->required();
      add_grow_options(sub, *a);
      return [a, volume_path](Context& ctx) {
        check_grow_outputs(*a);
        Volume v;
        {
          auto s = ctx.report.stage("read");
          v = load_volume(*volume_path);
        }
        write_grown_tree(tree_from_volume(v, grow_options(*a, ctx), *volume_path, ctx.progress, &ctx.report), *a, ctx);
      };
    });

}  // namespace
}  // namespace treerecon::cli

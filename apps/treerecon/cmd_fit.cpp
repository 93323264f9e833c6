// treerecon fit: fit an existing (for example edited) skeleton to a cloud (docs/fit.md).
#include "command.h"
#include "fit_common.h"
#include "treerecon/core/error.h"
#include "treerecon/io/skeleton_io.h"

namespace treerecon::cli {

namespace {

struct FitCommandArgs {
  std::string cloud, skeleton;
  FitArgs fit;
};

}  // namespace

static const bool registered = register_command(
    "fit", "Fit a skeleton to a cloud: cross-sections, sweeping, mesh, cylinder model (docs/fit.md)",
    [](CLI::App& sub) {
      auto a = std::make_shared<FitCommandArgs>();
      sub.add_option("CLOUD", a->cloud, "Point cloud of the tree (.ply .xyz .las .laz), ideally cleaned")->required();
      sub.add_option("--skeleton", a->skeleton, "Skeleton of that cloud (.ply .json)")->required();
      add_fit_options(sub, a->fit);
      return [a](Context& ctx) {
        check_fit_args(a->fit);
        PointCloud cloud = read_cloud(a->cloud, ctx);
        Skeleton skeleton;
        {
          auto s = ctx.report.stage("read");
          skeleton = read_skeleton(a->skeleton);
        }
        write_tree(fit_tree(std::move(cloud), std::move(skeleton), cloud_options(a->fit, ctx), a->cloud, a->skeleton,
                            ctx.progress, &ctx.report),
                   a->fit, ctx);
      };
    });

}  // namespace treerecon::cli

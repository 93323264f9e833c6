#include "up_common.h"

#include "treerecon/pipeline.h"

namespace treerecon::cli {

void add_up_option(CLI::App& sub, std::string& up) {
  sub.add_option("--up", up,
                 "Up axis of the input cloud: x, y, z or auto (default: detected; Z unless the cloud clearly stands "
                 "on another axis). Outputs stay in the input's frame");
}

void check_up_option(const std::string& up) { (void)parse_up_choice(up); }

UpFrame turn_to_z_up(PointCloud& cloud, const std::string& up, const std::string& path, Context& ctx) {
  return treerecon::turn_to_z_up(cloud, parse_up_choice(up), path, ctx.progress, &ctx.report);
}

}  // namespace treerecon::cli

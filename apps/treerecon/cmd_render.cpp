// treerecon render: sphere-traced image of a VOLUME.json from any direction.
#include <cstdio>

#include "command.h"
#include "treerecon/core/error.h"
#include "treerecon/image/image.h"
#include "treerecon/sdf/render.h"
#include "treerecon/sdf/volume.h"

namespace treerecon::cli {
namespace {

struct RenderArgs {
  std::string input, output, size = "512x512";
  double azimuth = 30, elevation = 10;
};

const bool registered = register_command(
    "render", "Sphere-trace a VOLUME.json to a PNG from any direction", [](CLI::App& sub) -> CommandBody {
      auto a = std::make_shared<RenderArgs>();
      sub.add_option("input", a->input, "VOLUME.json")->required();
      sub.add_option("-o,--output", a->output, "IMAGE.png")->required();
      sub.add_option("--azimuth", a->azimuth, "Degrees around the axis; 0 = the photo's camera, 90 = from +X")->default_val(30);
      sub.add_option("--elevation", a->elevation, "Degrees above the horizon")->check(CLI::Range(-89.0, 89.0))->default_val(10);
      sub.add_option("--size", a->size, "WxH in pixels")->default_val("512x512");
      return [a](Context& ctx) {
        int w = 0, h = 0;
        char extra = 0;
        if (std::sscanf(a->size.c_str(), "%dx%d%c", &w, &h, &extra) != 2 || w < 1 || h < 1 || w > 16384 || h > 16384)
          throw InputError("--size", "must be WxH with 1..16384 pixels each, not '" + a->size + "'");
        Volume v;
        {
          auto s = ctx.report.stage("load");
          v = load_volume(a->input);
        }
        RenderOptions ro;
        ro.width = w;
        ro.height = h;
        ro.azimuth_deg = a->azimuth;
        ro.elevation_deg = a->elevation;
        RenderStats stats;
        RgbImage img;
        {
          auto s = ctx.report.stage("trace");
          ctx.progress.begin("render: sphere tracing");
          img = render_volume(v, ro, &stats);
          ctx.progress.end();
        }
        {
          auto s = ctx.report.stage("write");
          write_png(a->output, img);
        }
        ctx.report.set("rays", stats.rays);
        ctx.report.set("hits", stats.hits);
        ctx.report.set("steps", stats.steps);
        ctx.report.set("rays_per_second", stats.seconds > 0 ? static_cast<double>(stats.rays) / stats.seconds : 0.0);
      };
    });

}  // namespace
}  // namespace treerecon::cli

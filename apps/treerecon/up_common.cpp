#include "up_common.h"

namespace treerecon::cli {

void add_up_option(CLI::App& sub, std::string& up) {
  sub.add_option("--up", up,
                 "Up axis of the input cloud: x, y, z or auto (default: detected; Z unless the cloud clearly stands "
                 "on another axis). Outputs stay in the input's frame");
}

void check_up_option(const std::string& up) { (void)parse_up_choice(up); }

UpFrame turn_to_z_up(PointCloud& cloud, const std::string& up, const std::string& path, Context& ctx) {
  const UpChoice choice = parse_up_choice(up);
  int axis = 2;
  if (choice == UpChoice::Auto) {
    axis = detect_up_axis(cloud).axis;
    if (axis != 2) {
      const char n = "XYZ"[axis];
      // Taller along that axis and narrowest at its low end (a trunk): cloud/up_axis.h.
      ctx.progress.warn(path + " looks " + n + "-up; reading it as " + n + " up (pass --up z to keep Z)");
    }
  } else {
    axis = choice == UpChoice::X ? 0 : choice == UpChoice::Y ? 1 : 2;
  }
  const UpFrame frame(axis);
  ctx.report.set("input/up_axis", std::string(1, frame.name()));
  ctx.report.set("input/up_detected", choice == UpChoice::Auto);
  frame.to_z_up(cloud);
  return frame;
}

}  // namespace treerecon::cli

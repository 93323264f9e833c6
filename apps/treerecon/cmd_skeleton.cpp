// treerecon skeleton: a cleaned point cloud -> a rooted branch skeleton (docs/skeleton.md).
#include <cmath>
#include <cstdio>
#include <sstream>

#include "command.h"
#include "up_common.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/skeleton/skeletonize.h"

namespace treerecon::cli {

namespace {

struct SkeletonArgs {
  std::string input, output, method = "graph", root, up = "auto";
  std::size_t samples = 0;
  double spacing = 0;
  std::uint64_t seed = 1;
};

Eigen::Vector3d parse_point(const std::string& option, const std::string& text) {
  Eigen::Vector3d p;
  std::string t = text;
  for (char& c : t) {
    if (c == ',') c = ' ';
  }
  std::istringstream in(t);
  for (int k = 0; k < 3; ++k) {
    std::string word;
    if (!(in >> word)) throw InputError(option, "'" + text + "' is not X,Y,Z");
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(word, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != word.size() || !std::isfinite(v)) throw InputError(option, "'" + text + "' is not X,Y,Z");
    p[k] = v;
  }
  std::string extra;
  if (in >> extra) throw InputError(option, "'" + text + "' is not X,Y,Z");
  return p;
}

}  // namespace

static const bool registered = register_command(
    "skeleton", "Rooted branch skeleton of a tree point cloud: L1-medial or graph method (docs/skeleton.md)",
    [](CLI::App& sub) {
      auto a = std::make_shared<SkeletonArgs>();
      sub.add_option("CLOUD", a->input, "Cleaned point cloud (.ply .xyz .las)")->required();
      sub.add_option("-o,--output", a->output, "Output skeleton (.json or .ply)")->required();
      sub.add_option("--method", a->method, "graph (default: faster and more accurate, see docs) or l1")
          ->check(CLI::IsMember({"l1", "graph"}));
      sub.add_option("--samples", a->samples, "L1: number of initial samples (default 2 % of the points, 300..2500)");
      sub.add_option("--root", a->root, "Root point X,Y,Z in the cloud's coordinates (default: lowest trunk point)");
      sub.add_option("--spacing", a->spacing, "Node spacing along branches in metres (default from the data)");
      sub.add_option("--seed", a->seed, "Seed for the random choices (L1 samples)");
      add_up_option(sub, a->up);
      return [a](Context& ctx) {
        const std::string ext = file_extension(a->output);
        if (ext != "json" && ext != "ply") throw InputError(a->output, "output must be .json or .ply");
        SkeletonOptions o;
        o.method = parse_skeleton_method(a->method);
        o.samples = a->samples;
        o.seed = a->seed;
        if (a->spacing < 0 || !std::isfinite(a->spacing)) throw InputError("--spacing", "must be positive");
        o.node_spacing = a->spacing;
        if (!a->root.empty()) o.root = parse_point("--root", a->root);
        check_up_option(a->up);
        PointCloud cloud;
        UpFrame frame;
        {
          auto s = ctx.report.stage("read");
          cloud = read_point_cloud(a->input);
          frame = turn_to_z_up(cloud, a->up, a->input, ctx);
        }
        if (o.root) o.root = frame.to_z_up(*o.root);
        Skeleton skeleton = skeletonize(cloud, a->input, o, ctx.progress, ctx.report);
        {
          auto s = ctx.report.stage("write");
          frame.from_z_up(skeleton);  // in the input's frame
          write_skeleton(a->output, skeleton);
        }
        if (!ctx.global.quiet) {
          std::printf("skeleton (%s): %zu points -> %zu nodes, %d tips, %.2f m -> %s\n", a->method.c_str(), cloud.size(),
                      skeleton.size(), skeleton.tip_count(), skeleton.total_length(), a->output.c_str());
        }
      };
    });

}  // namespace treerecon::cli

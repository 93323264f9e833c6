// treerecon cloud: a tree scan -> clean -> skeleton -> fit -> mesh, with defaults derived from
// the data (docs/fit.md).
#include <cmath>
#include <cstdio>
#include <optional>
#include <sstream>

#include "command.h"
#include "fit_common.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/classified_cloud_io.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/pipeline.h"

namespace treerecon::cli {

namespace {

struct CloudArgs {
  std::string input, second, method = "graph", root, classes_out, leaves = "scan", season = "summer";
  FitArgs fit;
};

Eigen::Vector3d parse_root(const std::string& text) {
  std::string t = text;
  for (char& c : t) {
    if (c == ',') c = ' ';
  }
  std::istringstream in(t);
  Eigen::Vector3d p;
  for (int k = 0; k < 3; ++k) {
    std::string word;
    std::size_t used = 0;
    double v = 0;
    if (in >> word) {
      try {
        v = std::stod(word, &used);
      } catch (const std::exception&) {
        used = 0;
      }
    }
    if (word.empty() || used != word.size() || !std::isfinite(v)) throw InputError("--root", "'" + text + "' is not X,Y,Z");
    p[k] = v;
  }
  std::string extra;
  if (in >> extra) throw InputError("--root", "'" + text + "' is not X,Y,Z");
  return p;
}

}  // namespace

static const bool registered = register_command(
    "cloud", "Tree scan to mesh, cylinder model and error report: clean, skeleton, fit, mesh (docs/fit.md)",
    [](CLI::App& sub) {
      auto a = std::make_shared<CloudArgs>();
      sub.add_option("INPUT", a->input, "Point cloud of one tree (.ply .xyz .las .laz)")->required();
      sub.add_option("SECOND_SCAN", a->second, "A second scan of the same tree, registered onto INPUT and merged");
      sub.add_option("--method", a->method, "Skeleton method: graph (default) or l1 (docs/skeleton.md)")
          ->check(CLI::IsMember({"l1", "graph"}));
      sub.add_option("--root", a->root, "Root point X,Y,Z in the cloud's coordinates (default: lowest trunk point)");
      sub.add_option("--classes-out", a->classes_out,
                     "Write the cleaned cloud with a per-point class (0 wood, 1 leaf) as .ply (docs/wood-leaf.md)");
      sub.add_option("--leaves", a->leaves, "Leaf cards where the scan has leaves (scan, default) or none")
          ->check(CLI::IsMember({"scan", "none"}));
      sub.add_option("--season", a->season, "Season of the leaf cards: spring, summer (default), autumn, winter (bare)");
      add_fit_options(sub, a->fit);
      return [a](Context& ctx) {
        check_fit_args(a->fit);
        const Season season = parse_season(a->season);
        if (!a->classes_out.empty() && file_extension(a->classes_out) != "ply") {
          throw InputError(a->classes_out, "--classes-out is written as .ply");
        }
        CloudOptions co = cloud_options(a->fit, ctx);
        co.method = parse_skeleton_method(a->method);
        if (!a->root.empty()) co.root = parse_root(a->root);
        co.leaves = a->leaves == "scan";
        co.season = season;
        PointCloud first = read_cloud(a->input, ctx);
        const CloudTree t = a->second.empty()
                                ? tree_from_cloud(std::move(first), co, a->input, ctx.progress, &ctx.report)
                                : tree_from_scans(std::move(first), read_cloud(a->second, ctx), co, a->input, a->second,
                                                  ctx.progress, &ctx.report);
        write_tree(t, a->fit, ctx);
        if (!a->classes_out.empty()) {
          auto s = ctx.report.stage("write classes");
          write_classified_point_cloud(a->classes_out, t.cleaned, t.classes.classes);  // in the input's frame
        }
      };
    });

}  // namespace treerecon::cli

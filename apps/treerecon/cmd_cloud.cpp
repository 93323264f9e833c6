// treerecon cloud: a tree scan -> clean -> skeleton -> fit -> mesh, with defaults derived from
// the data (docs/fit.md).
#include <cmath>
#include <cstdio>
#include <optional>
#include <sstream>

#include "command.h"
#include "fit_common.h"
#include "treerecon/cloud/clean.h"
#include "treerecon/cloud/wood_leaf.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/classified_cloud_io.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/skeleton/skeletonize.h"

namespace treerecon::cli {

namespace {

// Fewer wood points than this: the classification is not trusted and every point is fitted.
constexpr std::size_t kMinWoodPoints = 200;
// Statistical outlier removal keeps points within mean + 3 sd of the kNN distance (clean's own
// default is 2 sd): the sparse returns at a crown's edge are leaves and twigs, which the leaf
// cards explain; at 2 sd every scan lost 4-7 % of its points (issue #15, docs/real-scans.md).
constexpr double kCloudSorStdRatio = 4.0;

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
        SkeletonOptions so;
        so.method = parse_skeleton_method(a->method);
        so.seed = a->fit.seed;
        if (!a->root.empty()) {
          so.root = parse_root(a->root);
          if (const auto f = units_factor(a->fit)) *so.root *= *f;
        }
        CleanInput first{read_cloud_in_metres(a->input, a->fit, ctx), a->input, 0};
        // Z-up from here on; the second scan shares the first one's frame.
        const UpFrame frame = turn_to_z_up(first.cloud, a->fit.up, a->input, ctx);
        if (so.root) so.root = frame.to_z_up(*so.root);
        if (a->second.empty()) keep_one_tree(first.cloud, a->input, so.root, a->fit.seed, ctx);  // plots: one tree
        std::optional<CleanInput> second;
        if (!a->second.empty()) {
          second = CleanInput{read_cloud_in_metres(a->second, a->fit, ctx), a->second, 0};
          frame.to_z_up(second->cloud);
        }
        CleanOptions co;
        co.seed = a->fit.seed;
        co.sor_std_ratio = kCloudSorStdRatio;
        PointCloud clean = clean_point_cloud(std::move(first), std::move(second), co, ctx.progress, ctx.report);
        // Wood and leaves: the skeleton and the cylinders are fitted to the wood only; the leaf
        // points get leaf cards (--leaves scan); the outside accuracy is measured on both, and
        // the fitted skeleton is pulled onto every point where it crosses a gap of the wood
        // (fit_and_write). A skeleton of every point was measured worse on the shared clouds
        // (issue #15, docs/real-scans.md): its branches into the foliage got pipe-model radii
        // (invented area up on 8-11 of 15 clouds) and circles through leaves (median swept
        // residual above 1.5x the direct one on all 15, was 12 of 15).
        WoodLeafResult classes;
        {
          auto s = ctx.report.stage("classify");
          WoodLeafOptions wo;
          wo.seed = a->fit.seed;
          classes = classify_wood_leaf(clean, wo, ctx.progress);
          ctx.report.set("classes/stem_base_to_wood", stem_base_to_wood(clean, classes));
          ctx.report.set("classes/wood", classes.wood);
          ctx.report.set("classes/leaf", classes.leaf);
        }
        PointCloud wood = clean;
        if (classes.leaf > 0 && classes.wood >= kMinWoodPoints) {
          wood.filter(classes.wood_mask());
        } else if (classes.leaf > 0) {
          ctx.progress.warn(a->input + ": only " + std::to_string(classes.wood) +
                            " points look like wood; fitting branches to every point");
        }
        ScanLeaves leaves;
        leaves.cloud = &clean;
        leaves.season = season;
        if (a->leaves == "scan") {
          leaves.leaf.resize(clean.size());
          for (std::size_t i = 0; i < clean.size(); ++i) leaves.leaf[i] = classes.classes[i] == kLeafClass;
        }
        const bool wood_only = wood.size() < clean.size();
        try {
          const Skeleton skeleton = skeletonize(wood, a->input, so, ctx.progress, ctx.report);
          fit_and_write(wood, skeleton, a->input, a->input + " (skeleton)", a->fit, ctx, frame, &leaves);
        } catch (const InputError& e) {
          // The wood alone may be too little to fit (a few scattered linear bits of a bare,
          // smooth stem): then every point is fitted, as without the classification.
          if (!wood_only) throw;
          ctx.progress.warn(a->input + ": the " + std::to_string(wood.size()) +
                            " wood points could not be fitted alone (" + e.what() + "); fitting every point");
          ctx.report.set("classes/fitted_every_point", true);
          const Skeleton skeleton = skeletonize(clean, a->input, so, ctx.progress, ctx.report);
          fit_and_write(clean, skeleton, a->input, a->input + " (skeleton)", a->fit, ctx, frame, &leaves);
        }
        if (!a->classes_out.empty()) {
          auto s = ctx.report.stage("write classes");
          PointCloud classified = clean;  // in the input's frame
          frame.from_z_up(classified);
          write_classified_point_cloud(a->classes_out, classified, classes.classes);
        }
      };
    });

}  // namespace treerecon::cli

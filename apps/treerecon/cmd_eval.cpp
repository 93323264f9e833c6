// treerecon eval RECONSTRUCTION --truth DIR: accuracy against synthetic ground truth.
#include <cmath>
#include <cstdio>

#include "command.h"
#include "treerecon/core/error.h"
#include "treerecon/eval/accuracy.h"

namespace treerecon::cli {
namespace {

struct EvalArgs {
  std::string input, truth;
  double tolerance = 0.05, min_radius = 0.01, spacing = 0.005;
};

std::string mm(double m) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f mm", m * 1000.0);
  return b;
}
std::string pct(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%+.1f %%", v * 100.0);
  return b;
}

void print_table(const AccuracyResult& r, const std::string& input, const std::string& truth) {
  std::printf("eval: %s (%s) against %s\n", input.c_str(), to_string(r.kind).c_str(), truth.c_str());
  if (!r.radius.empty()) {
    std::printf("  %-16s %8s %8s %11s %11s %10s %10s\n", "radius class", "samples", "matched", "mean |err|", "bias",
                "mean rel", "bias rel");
    for (const auto& c : r.radius) {
      char cls[40];
      if (std::isfinite(c.r_max)) {
        std::snprintf(cls, sizeof cls, "%.0f-%.0f mm", c.r_min * 1000, c.r_max * 1000);
      } else {
        std::snprintf(cls, sizeof cls, ">= %.0f mm", c.r_min * 1000);
      }
      std::printf("  %-16s %8zu %8zu %11s %11s %9.1f%% %+9.1f%%\n", cls, c.samples, c.matched, mm(c.mean_abs).c_str(),
                  mm(c.mean_signed).c_str(), 100 * c.mean_rel, 100 * c.mean_signed_rel);
    }
  }
  if (r.precision) std::printf("  skeleton precision %.3f, recall %.3f\n", *r.precision, *r.recall);
  std::printf("  volume (%s): truth %.5f m3, reconstruction %.5f m3, error %s\n", r.volume_method.c_str(), r.truth_volume,
              r.volume, pct(r.volume_rel_error()).c_str());
  if (r.volume_method == "cylinders") {
    const std::size_t orders = std::max(r.truth_volume_by_order.size(), r.volume_by_order.size());
    for (std::size_t k = 0; k < orders; ++k) {
      const double t = k < r.truth_volume_by_order.size() ? r.truth_volume_by_order[k] : 0.0;
      const double v = k < r.volume_by_order.size() ? r.volume_by_order[k] : 0.0;
      std::printf("    order %zu: truth %.5f m3, reconstruction %.5f m3%s\n", k, t, v,
                  t > 0 ? (", error " + pct((v - t) / t)).c_str() : "");
    }
  }
  if (r.truth_dbh) {
    if (r.dbh) {
      std::printf("  DBH: truth %s, reconstruction %s, error %s\n", mm(*r.truth_dbh).c_str(), mm(*r.dbh).c_str(),
                  pct((*r.dbh - *r.truth_dbh) / *r.truth_dbh).c_str());
    } else {
      std::printf("  DBH: truth %s, reconstruction has no stem section at 1.3 m\n", mm(*r.truth_dbh).c_str());
    }
  }
  std::printf("  surface reconstruction -> truth: mean %s, median %s, p95 %s; invented (> %s) %.1f %%\n",
              mm(r.surface.points_mean).c_str(), mm(r.surface.points_median).c_str(), mm(r.surface.points_p95).c_str(),
              mm(r.far_threshold).c_str(), 100 * r.invented_share);
  std::printf("  surface truth -> reconstruction: mean %s, median %s, p95 %s; missed (> %s) %.1f %%\n",
              mm(r.surface.surface_mean).c_str(), mm(r.surface.surface_median).c_str(), mm(r.surface.surface_p95).c_str(),
              mm(r.far_threshold).c_str(), 100 * r.missed_share);
  if (r.iou) std::printf("  silhouette IoU %.3f\n", *r.iou);
}

const bool registered = register_command(
    "eval", "Accuracy of a reconstruction (mesh, skeleton, cylinder table) against `treerecon synth` ground truth",
    [](CLI::App& sub) -> CommandBody {
      auto a = std::make_shared<EvalArgs>();
      sub.add_option("RECONSTRUCTION", a->input, "Mesh (.glb .obj .ply), skeleton (.json .ply) or cylinder table (.csv)")
          ->required();
      sub.add_option("--truth", a->truth, "A tree folder of a synth dataset (DIR/tree_0000)")->required();
      sub.add_option("--tolerance", a->tolerance, "Skeleton match distance (m)")->check(CLI::Range(1e-4, 10.0))->default_val(0.05);
      sub.add_option("--min-radius", a->min_radius, "Truth axes thinner than this (m) are left out of recall")
          ->check(CLI::Range(0.0, 10.0))
          ->default_val(0.01);
      sub.add_option("--spacing", a->spacing, "Surface sample spacing (m)")->check(CLI::Range(1e-4, 1.0))->default_val(0.005);
      return [a](Context& ctx) {
        GroundTruth truth;
        Reconstruction rec;
        {
          auto s = ctx.report.stage("read");
          truth = load_ground_truth(a->truth);
          rec = load_reconstruction(a->input);
        }
        AccuracyOptions o;
        o.tolerance = a->tolerance;
        o.min_radius = a->min_radius;
        o.surface.sample_spacing = a->spacing;
        AccuracyResult r;
        {
          auto s = ctx.report.stage("evaluate");
          r = evaluate(rec, truth, o);
        }
        ctx.report.set("accuracy", r.to_json());
        ctx.report.set("truth", a->truth);
        ctx.report.set("reconstruction", a->input);
        if (!ctx.global.quiet) print_table(r, a->input, a->truth);
      };
    });

}  // namespace
}  // namespace treerecon::cli

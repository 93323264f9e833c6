#include "fit_common.h"

#include <cmath>
#include <cstdio>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/qsm_io.h"
#include "treerecon/io/skeleton_io.h"

namespace treerecon::cli {

void add_fit_options(CLI::App& sub, FitArgs& a) {
  sub.add_option("-o,--output", a.output, "Output tree mesh (.glb .obj .ply)")->required();
  sub.add_option("--skeleton-out", a.skeleton_out, "Write the fitted skeleton (swept radii) (.ply .json)");
  sub.add_option("--qsm", a.qsm, "Write the cylinder model (TreeQSM columns, .csv) and NAME_tree.csv beside it");
  sub.add_option("--error-map", a.error_map,
                 "Write the mesh coloured by |direct - swept| radius (.ply; blue none, red largest, white unsampled)");
  sub.add_option("--subdivide", a.subdivide, "Catmull-Clark subdivision levels (OpenSubdiv), 0-4 (default 0)");
  sub.add_option("--units", a.units, "Input units: m, cm, mm, ft, in (converted to metres; default m, with a warning "
                                     "when the extent does not look like metres)");
  sub.add_option("--tip-radius", a.tip_radius, "Radius free branch ends taper to, metres (default 0.004)");
  sub.add_option("--slice-width", a.slice_width, "Half thickness of a cross-section slab, metres (default from the data)");
  sub.add_option("--distance", a.distance, "d: points farther than this from a node are ignored, metres "
                                           "(default adaptive per node)");
  sub.add_option("--min-points", a.min_points, "Inliers needed to sample a cross-section (default 10)");
  sub.add_option("--segments", a.segments, "Radial segments of the thickest tubes (default 16)");
  sub.add_flag("--no-recenter", a.no_recenter, "Keep skeleton nodes where they are (default: move to circle centres)");
  sub.add_option("--seed", a.seed, "Seed for the random choices (RANSAC, skeleton samples)");
  add_up_option(sub, a.up);
}

namespace {

void check_ext(const std::string& path, std::initializer_list<const char*> allowed, const std::string& what) {
  if (path.empty()) return;
  const std::string ext = file_extension(path);
  std::string list;
  for (const char* e : allowed) {
    if (ext == e) return;
    list += std::string(list.empty() ? "." : ", .") + e;
  }
  throw InputError(path, what + " must be " + list);
}

}  // namespace

void check_fit_args(const FitArgs& a) {
  check_ext(a.output, {"glb", "obj", "ply"}, "the tree mesh");
  check_ext(a.skeleton_out, {"ply", "json"}, "--skeleton-out");
  check_ext(a.qsm, {"csv"}, "--qsm");
  check_ext(a.error_map, {"ply", "glb", "obj"}, "--error-map");
  if (a.subdivide < 0 || a.subdivide > 4) throw InputError("--subdivide", "must be in 0..4");
  if (!(a.tip_radius > 0) || !std::isfinite(a.tip_radius)) throw InputError("--tip-radius", "must be positive");
  if (a.slice_width < 0 || !std::isfinite(a.slice_width)) throw InputError("--slice-width", "must be positive");
  if (a.distance < 0 || !std::isfinite(a.distance)) throw InputError("--distance", "must be positive");
  if (a.min_points < 3) throw InputError("--min-points", "must be at least 3");
  if (a.segments < 3 || a.segments > 256) throw InputError("--segments", "must be in 3..256");
  if (!a.units.empty()) (void)parse_length_unit(a.units);
  check_up_option(a.up);
  // Two outputs on one path would overwrite each other.
  const std::vector<std::string> outs{a.output, a.skeleton_out, a.qsm, a.qsm.empty() ? "" : tree_summary_path(a.qsm),
                                      a.error_map};
  for (std::size_t i = 0; i < outs.size(); ++i) {
    for (std::size_t j = i + 1; j < outs.size(); ++j) {
      if (!outs[i].empty() && outs[i] == outs[j]) throw InputError(outs[i], "named for two outputs");
    }
  }
}

std::optional<double> units_factor(const FitArgs& a) {
  if (a.units.empty()) return std::nullopt;
  return metres_per_unit(parse_length_unit(a.units));
}

CloudOptions cloud_options(const FitArgs& a, const Context& ctx) {
  CloudOptions o;
  o.metres_per_unit = units_factor(a);
  o.up = parse_up_choice(a.up);
  o.fit.tip_radius = a.tip_radius;
  o.fit.slice_half_width = a.slice_width;
  o.fit.sample_distance = a.distance;
  o.fit.min_points = a.min_points;
  o.fit.recenter = !a.no_recenter;
  o.subdivide = a.subdivide;
  o.segments = a.segments;
  o.error_map = !a.error_map.empty();
  // Skeleton support and surface distances: only for --report (issue #15: a fifth of the time).
  o.measure = !ctx.global.report_path.empty();
  o.seed = a.seed;
  return o;
}

PointCloud read_cloud(const std::string& path, Context& ctx) {
  // The mesh's bark texture does not depend on the input: made on another thread meanwhile.
  prefetch_bark_texture();
  auto s = ctx.report.stage("read");
  ReadStats stats;
  PointCloud cloud = read_point_cloud(path, ReadOptions{.drop_non_finite = true}, &stats);
  if (stats.dropped_non_finite > 0) {
    ctx.progress.warn(path + ": dropped " + std::to_string(stats.dropped_non_finite) + " points with NaN/inf coordinates");
  }
  return cloud;
}

void write_tree(const CloudTree& t, const FitArgs& a, Context& ctx) {
  const TreeSummary& summary = t.summary;
  {
    auto s = ctx.report.stage("write");
    write_mesh(a.output, t.mesh);
    if (!a.skeleton_out.empty()) write_skeleton(a.skeleton_out, t.skeleton);
    if (!a.qsm.empty()) {
      write_qsm(a.qsm, t.cylinders);
      write_tree_summary(tree_summary_path(a.qsm), summary);
    }
    if (!a.error_map.empty() && t.error_map) write_mesh(a.error_map, *t.error_map);
  }
  if (!ctx.global.quiet) {
    const FitStats& st = t.fit.stats;
    std::printf("fit: %zu of %zu cross-sections sampled (%zu consistent), %zu of %zu branches without samples\n",
                st.sampled, st.nodes, st.consistent, st.added_axes, st.axes);
    std::printf("%s", residual_table(st).c_str());
    std::printf("volume %.4f m3 (trunk %.4f, branches %.4f), height %.2f m, DBH %s, %d branches\n",
                summary.total_volume, summary.trunk_volume, summary.branch_volume, summary.height,
                std::isfinite(summary.dbh) ? (std::to_string(std::lround(summary.dbh * 1000)) + " mm").c_str() : "-",
                summary.branch_count);
    if (std::isfinite(summary.crown_base_height)) {
      std::printf("crown: base %.2f m, projection %.1f m2 (concave %.1f), mean diameter %.2f m, volume %.0f m3\n",
                  summary.crown_base_height, summary.crown_projection_area_convex,
                  summary.crown_projection_area_concave, summary.crown_diameter_mean, summary.crown_volume);
    }
    std::printf("mesh: %zu triangles%s -> %s\n", t.mesh.triangle_count(), t.topology.closed() ? ", closed" : "",
                a.output.c_str());
  }
}

}  // namespace treerecon::cli

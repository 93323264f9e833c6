#include "fit_common.h"

#include <cmath>
#include <cstdio>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/cloud/trees.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/eval/crown.h"
#include "treerecon/eval/surface_distance.h"
#include "treerecon/fit/scan_foliage.h"
#include "treerecon/fit/tree_mesh.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/qsm_io.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/mesh/tube_mesher.h"
#include "treerecon/skeleton/compare.h"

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

PointCloud read_cloud_in_metres(const std::string& path, const FitArgs& a, Context& ctx) {
  // The mesh's bark texture does not depend on the input: made on another thread meanwhile.
  prefetch_bark_texture();
  auto s = ctx.report.stage("read");
  ReadStats stats;
  PointCloud cloud = read_point_cloud(path, ReadOptions{.drop_non_finite = true}, &stats);
  if (stats.dropped_non_finite > 0) {
    ctx.progress.warn(path + ": dropped " + std::to_string(stats.dropped_non_finite) + " points with NaN/inf coordinates");
  }
  if (const auto f = units_factor(a)) {
    if (*f != 1.0) scale_cloud(cloud, *f);
    ctx.report.set("units/metres_per_unit", *f);
  } else if (const std::string w = units_warning(cloud, path); !w.empty()) {
    ctx.progress.warn(w);
    ctx.report.set("units/warning", w);
  }
  return cloud;
}

void keep_one_tree(PointCloud& cloud, const std::string& source, const std::optional<Eigen::Vector3d>& root,
                   std::uint64_t seed, Context& ctx) {
  TreeDetection d;
  {
    auto s = ctx.report.stage("trees");
    d = detect_trees(cloud, seed);
  }
  ctx.report.set("trees/count", d.count());
  ctx.report.set("trees/kind", d.kind_name());
  if (!d.several()) return;
  std::size_t pick = d.nearest_centre;
  std::string where = "the centre";
  if (root) {
    const Eigen::Vector3d r = *root - cloud.origin();
    for (std::size_t k = 0; k < d.count(); ++k) {
      if ((d.trees[k] - r.head<2>()).norm() < (d.trees[pick] - r.head<2>()).norm()) pick = k;
    }
    where = "--root";
  }
  const std::vector<bool> keep = tree_points(cloud, d, pick);
  const std::size_t before = cloud.size();
  cloud.filter(keep);
  const Eigen::Vector3d at = cloud.origin() + Eigen::Vector3d(d.trees[pick].x(), d.trees[pick].y(), 0.0);
  char pos[96];
  std::snprintf(pos, sizeof pos, "%.2f, %.2f", at.x(), at.y());
  ctx.progress.warn(source + ": " + std::to_string(d.count()) + " " + d.kind_name() +
                    " found: a scan of several trees; reconstructing the one nearest " + where + " (at " + pos + ", " +
                    std::to_string(cloud.size()) + " of " + std::to_string(before) +
                    " points, the others' nearer points dropped); cut the tree out first (e.g. with CloudCompare's "
                    "segment tool) for a clean result");
  ctx.report.set("trees/kept_points", cloud.size());
  ctx.report.set("trees/kept_x", at.x());
  ctx.report.set("trees/kept_y", at.y());
}

void fit_and_write(const PointCloud& cloud, const Skeleton& skeleton, const std::string& cloud_source,
                   const std::string& skeleton_source, const FitArgs& a, Context& ctx, const UpFrame& frame,
                   const ScanLeaves* leaves) {
  // Wood and leaves: the crown and the outside accuracy are of every point.
  const PointCloud& all_points = leaves && leaves->cloud ? *leaves->cloud : cloud;
  FitOptions fo;
  fo.tip_radius = a.tip_radius;
  fo.slice_half_width = a.slice_width;
  fo.sample_distance = a.distance;
  fo.min_points = a.min_points;
  fo.recenter = !a.no_recenter;
  fo.seed = a.seed;
  FitResult fit;
  {
    auto s = ctx.report.stage("fit");
    fit = fit_skeleton(cloud, skeleton, fo, ctx.progress, ctx.report, cloud_source, skeleton_source);
  }
  report_fit(fit, ctx.report);
  // Every cleaned point, wood and leaf, indexed once for the pull and the support below.
  const std::vector<Eigen::Vector3f> all_finite = finite_positions(all_points);  // the tree's points
  const KdTree all_tree(all_finite);
  {
    // The skeleton onto the scan where it crosses a gap of the wood (fit/fit.h): the wood of a
    // leafy crown is sparse and gappy, and its skeleton's nodes and edges may lie in empty space.
    auto s = ctx.report.stage("pull");
    const PullStats ps = pull_to_points(fit, all_tree, all_points.origin());
    ctx.report.set("fit/pulled_to_points", ps.moved);
    ctx.report.set("fit/inserted_on_points", ps.inserted);
    ctx.report.set("fit/rerouted_edges", ps.rerouted);
    ctx.report.set("fit/rerouted_nodes", ps.rerouted_nodes);
    ctx.report.set("fit/unrouted_edges", ps.unrouted);
  }
  if (!ctx.global.report_path.empty()) {
    // The fitted skeleton's support by every cleaned point (issue #15: no edge across empty
    // space; skeleton/compare.h: max(5 cm, 2 r) with the swept radii), only with --report.
    auto s = ctx.report.stage("fit/support");
    const SkeletonSupport sup = skeleton_support(fit.skeleton, all_tree, all_points.origin());
    ctx.report.set("fit/skeleton_off_points_share", sup.off_points_share);
    ctx.report.set("fit/skeleton_point_coverage", sup.coverage);
    ctx.report.set("fit/skeleton_length_m", sup.length);
  }
  if (!fit.trunk_found) {
    ctx.progress.warn(cloud_source +
                      ": no trunk: no circular cross-section in the lowest fifth of the stem, so the stem radii there "
                      "are extrapolated (is the trunk in the scan?)");
  }
  TreeMeshOptions mo;
  mo.tubes.max_radial_segments = a.segments;
  mo.tubes.min_radial_segments = std::min(mo.tubes.min_radial_segments, a.segments);
  mo.subdivide = a.subdivide;
  Mesh mesh;
  MeshTopology topo;
  {
    auto s = ctx.report.stage("mesh");
    ctx.progress.begin("fit: meshing");
    mesh = tree_mesh(fit.skeleton, mo);
    mesh.name = "tree";
    ctx.progress.end();
    topo = mesh_topology(mesh);
  }
  if (leaves && leaves->cloud) {
    auto s = ctx.report.stage("foliage");
    ScanFoliageOptions fo_leaves;
    fo_leaves.season = leaves->season;
    fo_leaves.seed = a.seed;
    const ScanFoliage foliage = scan_foliage(*leaves->cloud, leaves->leaf, fo_leaves);
    ctx.report.set("foliage/cards", foliage.cards);
    ctx.report.set("foliage/cells", foliage.cells);
    ctx.report.set("foliage/leaf_size_m", foliage.leaf_size);
    ctx.report.set("foliage/season", season_name(leaves->season));
    if (foliage.cards > 0) mesh.append(foliage.mesh);
  }
  ctx.report.set("mesh/triangles", mesh.triangle_count());
  ctx.report.set("mesh/vertices", mesh.vertex_count());
  ctx.report.set("mesh/subdivide", a.subdivide);
  ctx.report.set("mesh/closed", topo.closed());
  ctx.report.set("mesh/boundary_edges", topo.boundary_edges);
  ctx.report.set("mesh/non_manifold_edges", topo.non_manifold_edges);
  ctx.report.set("mesh/components", topo.components);
  const CylinderModel qsm = fit_cylinder_model(fit);
  TreeSummary summary = qsm.summary();
  {
    // The tree's height from every point above the stem's base, as inventories measure it: the
    // wood-only skeleton may stop below a leafy top.
    // The base: the lowest point within kBaseRadius (horizontally) of the stem's root, which the
    // wood-only skeleton may place above the ground.
    constexpr double kBaseRadius = 1.0;  // m
    if (!fit.skeleton.empty() && !all_points.empty()) {
      const Eigen::Vector3d root = fit.skeleton.node(fit.skeleton.root()).position - all_points.origin();
      double base = root.z();
      for (const Eigen::Vector3f& p : all_points.positions()) {
        if (std::hypot(p.x() - root.x(), p.y() - root.y()) < kBaseRadius) base = std::min(base, static_cast<double>(p.z()));
      }
      const double top = static_cast<double>(all_points.bounds().max().z());
      summary.height = std::max(summary.height, top - base);
    }
    // Crown figures from the points (eval/crown.h); the fit gives only a first guess of the stem's place.
    auto s = ctx.report.stage("crown");
    const std::optional<CrownMetrics> crown = crown_metrics(all_points, stem_axis(qsm));
    set_crown(summary, crown);
    if (!crown) {
      ctx.progress.warn(cloud_source +
                        ": no crown base found (the points never spread away from the stem); crown figures are NaN");
    }
  }
  ctx.report.set("qsm/cylinders", qsm.size());
  ctx.report.set("qsm/total_volume_m3", summary.total_volume);
  ctx.report.set("qsm/trunk_volume_m3", summary.trunk_volume);
  ctx.report.set("qsm/branch_volume_m3", summary.branch_volume);
  ctx.report.set("qsm/height_m", summary.height);
  ctx.report.set("qsm/dbh_m", std::isfinite(summary.dbh) ? nlohmann::json(summary.dbh) : nlohmann::json());
  ctx.report.set("qsm/branches", summary.branch_count);
  ctx.report.set("qsm/max_branch_order", summary.max_branch_order);
  ctx.report.set("qsm/branch_length_m", summary.branch_length);
  auto number_or_null = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  ctx.report.set("qsm/crown_base_height_m", number_or_null(summary.crown_base_height));
  ctx.report.set("qsm/crown_projection_area_convex_m2", number_or_null(summary.crown_projection_area_convex));
  ctx.report.set("qsm/crown_projection_area_concave_m2", number_or_null(summary.crown_projection_area_concave));
  ctx.report.set("qsm/crown_diameter_mean_m", number_or_null(summary.crown_diameter_mean));
  ctx.report.set("qsm/crown_volume_m3", number_or_null(summary.crown_volume));
  Mesh error_map;
  if (!a.error_map.empty()) {
    auto s = ctx.report.stage("error_map");
    double dmax = 0;
    TubeOptions t = mo.tubes;
    error_map = error_map_mesh(fit, t, &dmax);
    error_map.name = "error_map";
    ctx.report.set("error_map/max_difference_m", dmax);
  }
  if (!ctx.global.report_path.empty()) {
    // Outside accuracy (eval/surface_distance.h), only with --report. Points -> surface is
    // exact, over a seeded 5 k of the points; the surface is sampled at 2 cm, matched to the
    // 5 cm "invented" threshold, with at most 25 k samples; the two directions run side by side
    // and reuse the pull's k-d tree. Standard errors: shares <= 0.71 % (points) and 0.32 %
    // (surface), means 1.4 % of their sd (docs/fit.md). Kept under a fifth of the
    // reconstruction's time (issue #15), also on small scans whose reconstruction takes 0.1 s.
    auto s = ctx.report.stage("eval");
    ctx.progress.begin("fit: measuring surface distances");
    constexpr double kReportSampleSpacing = 0.02;         // m
    constexpr std::size_t kReportMaxSamples = 25'000;     // spacing grows beyond this
    constexpr std::size_t kReportMaxPoints = 5'000;      // seeded subset beyond this
    const SurfaceDistances d =
        surface_distances({mesh}, all_points, &all_tree,  // the pull's k-d tree of the same points
                          {.sample_spacing = kReportSampleSpacing, .max_samples = kReportMaxSamples,
                           .max_points = kReportMaxPoints, .seed = a.seed});
    ctx.progress.end();
    ctx.report.set("eval/points_to_surface_mean_m", d.points_mean);
    ctx.report.set("eval/points_to_surface_median_m", d.points_median);
    ctx.report.set("eval/points_to_surface_p95_m", d.points_p95);
    ctx.report.set("eval/surface_to_points_mean_m", d.surface_mean);
    ctx.report.set("eval/invented_surface_share", d.surface_far_share);
    ctx.report.set("eval/points_within_2cm", d.points_near_share);
    ctx.report.set("eval/surface_area_m2", d.surface_area);
    ctx.report.set("eval/surface_samples", d.samples);
    ctx.report.set("eval/points_measured", d.points_measured);
  }
  {
    auto s = ctx.report.stage("write");
    // Back into the input's frame (identity for Z-up input).
    frame.from_z_up(mesh);
    write_mesh(a.output, mesh);
    if (!a.skeleton_out.empty()) {
      Skeleton out = fit.skeleton;
      frame.from_z_up(out);
      write_skeleton(a.skeleton_out, out);
    }
    if (!a.qsm.empty()) {
      write_qsm(a.qsm, frame.from_z_up(qsm));
      write_tree_summary(tree_summary_path(a.qsm), summary);
    }
    if (!a.error_map.empty()) {
      frame.from_z_up(error_map);
      write_mesh(a.error_map, error_map);
    }
  }
  if (!ctx.global.quiet) {
    const FitStats& st = fit.stats;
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
    std::printf("mesh: %zu triangles%s -> %s\n", mesh.triangle_count(), topo.closed() ? ", closed" : "",
                a.output.c_str());
  }
}

}  // namespace treerecon::cli

// Scan -> tree (pipeline.h). Moved from apps/treerecon (cmd_cloud.cpp, cmd_fit.cpp,
// fit_common.cpp, up_common.cpp): units, up axis, one tree of a plot, clean, wood/leaf,
// skeleton, fit, mesh, cylinders, summary and the accuracy figures.
#include <cmath>
#include <cstdio>

#include "pipeline_util.h"
#include "treerecon/cloud/clean.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/cloud/trees.h"
#include "treerecon/core/error.h"
#include "treerecon/eval/crown.h"
#include "treerecon/eval/surface_distance.h"
#include "treerecon/fit/scan_foliage.h"
#include "treerecon/pipeline.h"
#include "treerecon/skeleton/compare.h"

namespace treerecon {

namespace {

// Fewer wood points than this: the classification is not trusted and every point is fitted.
constexpr std::size_t kMinWoodPoints = 200;
// Statistical outlier removal keeps points within mean + 4 sd of the kNN distance (clean's own
// default is 2 sd): the sparse returns at a crown's edge are leaves and twigs, which the leaf
// cards explain; at 2 sd every scan lost 4-7 % of its points (issue #15, docs/real-scans.md).
constexpr double kCloudSorStdRatio = 4.0;
// The tree's base: the lowest point within this horizontal distance of the stem's root, m.
constexpr double kBaseRadius = 1.0;
// Outside accuracy (CloudOptions::measure): surface sampled at 2 cm, matched to the 5 cm
// "invented" threshold, at most 25 k samples, over a seeded 5 k of the points (docs/fit.md).
constexpr double kReportSampleSpacing = 0.02;      // m
constexpr std::size_t kReportMaxSamples = 25'000;  // spacing grows beyond this
constexpr std::size_t kReportMaxPoints = 5'000;    // seeded subset beyond this

void check_options(const CloudOptions& o) {
  if (o.subdivide < 0 || o.subdivide > 4) throw InputError("subdivide", "must be in 0..4");
  if (!(o.fit.tip_radius > 0) || !std::isfinite(o.fit.tip_radius)) throw InputError("tip_radius", "must be positive");
  if (o.fit.slice_half_width < 0 || !std::isfinite(o.fit.slice_half_width))
    throw InputError("slice_width", "must be positive");
  if (o.fit.sample_distance < 0 || !std::isfinite(o.fit.sample_distance)) throw InputError("distance", "must be positive");
  if (o.fit.min_points < 3) throw InputError("min_points", "must be at least 3");
  if (o.segments < 3 || o.segments > 256) throw InputError("segments", "must be in 3..256");
  if (o.metres_per_unit && !(*o.metres_per_unit > 0 && std::isfinite(*o.metres_per_unit)))
    throw InputError("units", "metres per unit must be positive");
}

// Metres: the factor when given, else a warning when the extent does not look like metres.
void to_metres(PointCloud& cloud, const CloudOptions& o, const std::string& source, Progress& progress,
               Report& report) {
  if (o.metres_per_unit) {
    if (*o.metres_per_unit != 1.0) scale_cloud(cloud, *o.metres_per_unit);
    report.set("units/metres_per_unit", *o.metres_per_unit);
  } else if (const std::string w = units_warning(cloud, source); !w.empty()) {
    progress.warn(w);
    report.set("units/warning", w);
  }
}

}  // namespace

UpFrame turn_to_z_up(PointCloud& cloud, UpChoice choice, const std::string& source, Progress& progress,
                     Report* report_ptr) {
  Report scratch;
  Report& report = report_ptr ? *report_ptr : scratch;
  int axis = 2;
  if (choice == UpChoice::Auto) {
    axis = detect_up_axis(cloud).axis;
    if (axis != 2) {
      const char n = "XYZ"[axis];
      // Taller along that axis and narrowest at its low end (a trunk): cloud/up_axis.h.
      progress.warn(source + " looks " + n + "-up; reading it as " + n + " up (pass --up z to keep Z)");
    }
  } else {
    axis = choice == UpChoice::X ? 0 : choice == UpChoice::Y ? 1 : 2;
  }
  const UpFrame frame(axis);
  report.set("input/up_axis", std::string(1, frame.name()));
  report.set("input/up_detected", choice == UpChoice::Auto);
  frame.to_z_up(cloud);
  return frame;
}

namespace {

// A scan of several trees (cloud/trees.h): warns, and keeps only the tree nearest the cloud's
// centre (or `root`, when given; world coordinates). A single tree is left as it is.
void keep_one_tree(PointCloud& cloud, const std::string& source, const std::optional<Eigen::Vector3d>& root,
                   std::uint64_t seed, Progress& progress, Report& report) {
  TreeDetection d;
  {
    auto s = report.stage("trees");
    d = detect_trees(cloud, seed);
  }
  report.set("trees/count", d.count());
  report.set("trees/kind", d.kind_name());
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
  progress.warn(source + ": " + std::to_string(d.count()) + " " + d.kind_name() +
                " found: a scan of several trees; reconstructing the one nearest " + where + " (at " + pos + ", " +
                std::to_string(cloud.size()) + " of " + std::to_string(before) +
                " points, the others' nearer points dropped); cut the tree out first (e.g. with CloudCompare's "
                "segment tool) for a clean result");
  report.set("trees/kept_points", cloud.size());
  report.set("trees/kept_x", at.x());
  report.set("trees/kept_y", at.y());
}

// The scan's leaves: every cleaned point, which of them are leaves, and the season of the cards.
struct ScanLeaves {
  const PointCloud* cloud = nullptr;  // all points (wood and leaves), the fit got the wood only
  std::vector<bool> leaf;             // one per point of *cloud
  Season season = Season::Summer;
};

// Fits, meshes and measures. `cloud` and `skeleton` are Z-up; the products are turned back by
// `frame` into the input's frame. With `leaves`, the mesh also carries leaf cards at the leaf
// points (fit/scan_foliage.h) and the crown figures and surface distances are of every point.
void fit_products(CloudTree& out, const PointCloud& cloud, const Skeleton& skeleton, const std::string& cloud_source,
                  const std::string& skeleton_source, const CloudOptions& a, Progress& progress, Report& report,
                  const ScanLeaves* leaves) {
  const UpFrame& frame = out.frame;
  // Wood and leaves: the crown and the outside accuracy are of every point.
  const PointCloud& all_points = leaves && leaves->cloud ? *leaves->cloud : cloud;
  FitOptions fo = a.fit;
  fo.seed = a.seed;
  FitResult& fit = out.fit;
  {
    auto s = report.stage("fit");
    fit = fit_skeleton(cloud, skeleton, fo, progress, report, cloud_source, skeleton_source);
  }
  report_fit(fit, report);
  pipeline_detail::check_cancelled(progress, "fit");
  // Every cleaned point, wood and leaf, indexed once for the pull and the support below.
  const std::vector<Eigen::Vector3f> all_finite = finite_positions(all_points);  // the tree's points
  const KdTree all_tree(all_finite);
  {
    // The skeleton onto the scan where it crosses a gap of the wood (fit/fit.h): the wood of a
    // leafy crown is sparse and gappy, and its skeleton's nodes and edges may lie in empty space.
    auto s = report.stage("pull");
    const PullStats ps = pull_to_points(fit, all_tree, all_points.origin());
    report.set("fit/pulled_to_points", ps.moved);
    report.set("fit/inserted_on_points", ps.inserted);
    report.set("fit/rerouted_edges", ps.rerouted);
    report.set("fit/rerouted_nodes", ps.rerouted_nodes);
    report.set("fit/unrouted_edges", ps.unrouted);
  }
  if (a.measure) {
    // The fitted skeleton's support by every cleaned point (issue #15: no edge across empty
    // space; skeleton/compare.h: max(5 cm, 2 r) with the swept radii).
    auto s = report.stage("fit/support");
    const SkeletonSupport sup = skeleton_support(fit.skeleton, all_tree, all_points.origin());
    report.set("fit/skeleton_off_points_share", sup.off_points_share);
    report.set("fit/skeleton_point_coverage", sup.coverage);
    report.set("fit/skeleton_length_m", sup.length);
  }
  if (!fit.trunk_found) {
    progress.warn(cloud_source +
                  ": no trunk: no circular cross-section in the lowest fifth of the stem, so the stem radii there "
                  "are extrapolated (is the trunk in the scan?)");
  }
  pipeline_detail::check_cancelled(progress, "fit");
  TreeMeshOptions mo;
  mo.tubes.max_radial_segments = a.segments;
  mo.tubes.min_radial_segments = std::min(mo.tubes.min_radial_segments, a.segments);
  mo.subdivide = a.subdivide;
  Mesh& mesh = out.mesh;
  {
    auto s = report.stage("mesh");
    progress.begin("fit: meshing");
    mesh = tree_mesh(fit.skeleton, mo);
    mesh.name = "tree";
    progress.end();
    out.topology = mesh_topology(mesh);
  }
  const MeshTopology& topo = out.topology;
  if (leaves && leaves->cloud) {
    auto s = report.stage("foliage");
    ScanFoliageOptions fo_leaves;
    fo_leaves.season = leaves->season;
    fo_leaves.seed = a.seed;
    const ScanFoliage foliage = scan_foliage(*leaves->cloud, leaves->leaf, fo_leaves);
    report.set("foliage/cards", foliage.cards);
    report.set("foliage/cells", foliage.cells);
    report.set("foliage/leaf_size_m", foliage.leaf_size);
    report.set("foliage/season", season_name(leaves->season));
    if (foliage.cards > 0) mesh.append(foliage.mesh);
  }
  report.set("mesh/triangles", mesh.triangle_count());
  report.set("mesh/vertices", mesh.vertex_count());
  report.set("mesh/subdivide", a.subdivide);
  report.set("mesh/closed", topo.closed());
  report.set("mesh/boundary_edges", topo.boundary_edges);
  report.set("mesh/non_manifold_edges", topo.non_manifold_edges);
  report.set("mesh/components", topo.components);
  const CylinderModel qsm = fit_cylinder_model(fit);
  TreeSummary& summary = out.summary;
  summary = qsm.summary();
  {
    // The tree's height from every point above the stem's base, as inventories measure it: the
    // wood-only skeleton may stop below a leafy top. The base: the lowest point within
    // kBaseRadius (horizontally) of the stem's root, which the wood-only skeleton may place
    // above the ground.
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
    auto s = report.stage("crown");
    const std::optional<CrownMetrics> crown = crown_metrics(all_points, stem_axis(qsm));
    set_crown(summary, crown);
    if (!crown) {
      progress.warn(cloud_source +
                    ": no crown base found (the points never spread away from the stem); crown figures are NaN");
    }
  }
  report.set("qsm/cylinders", qsm.size());
  report.set("qsm/total_volume_m3", summary.total_volume);
  report.set("qsm/trunk_volume_m3", summary.trunk_volume);
  report.set("qsm/branch_volume_m3", summary.branch_volume);
  report.set("qsm/height_m", summary.height);
  report.set("qsm/dbh_m", std::isfinite(summary.dbh) ? nlohmann::json(summary.dbh) : nlohmann::json());
  report.set("qsm/branches", summary.branch_count);
  report.set("qsm/max_branch_order", summary.max_branch_order);
  report.set("qsm/branch_length_m", summary.branch_length);
  auto number_or_null = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  report.set("qsm/crown_base_height_m", number_or_null(summary.crown_base_height));
  report.set("qsm/crown_projection_area_convex_m2", number_or_null(summary.crown_projection_area_convex));
  report.set("qsm/crown_projection_area_concave_m2", number_or_null(summary.crown_projection_area_concave));
  report.set("qsm/crown_diameter_mean_m", number_or_null(summary.crown_diameter_mean));
  report.set("qsm/crown_volume_m3", number_or_null(summary.crown_volume));
  if (a.error_map) {
    auto s = report.stage("error_map");
    double dmax = 0;
    TubeOptions t = mo.tubes;
    Mesh em = error_map_mesh(fit, t, &dmax);
    em.name = "error_map";
    report.set("error_map/max_difference_m", dmax);
    out.error_map_max = dmax;
    out.error_map = std::move(em);
  }
  if (a.measure) {
    // Outside accuracy (eval/surface_distance.h). Points -> surface is exact over a seeded
    // subset; the two directions run side by side and reuse the pull's k-d tree. Standard
    // errors: shares <= 0.71 % (points) and 0.32 % (surface), means 1.4 % of their sd
    // (docs/fit.md). Kept under a fifth of the reconstruction's time (issue #15).
    auto s = report.stage("eval");
    progress.begin("fit: measuring surface distances");
    const SurfaceDistances d =
        surface_distances({mesh}, all_points, &all_tree,  // the pull's k-d tree of the same points
                          {.sample_spacing = kReportSampleSpacing, .max_samples = kReportMaxSamples,
                           .max_points = kReportMaxPoints, .seed = a.seed});
    progress.end();
    report.set("eval/points_to_surface_mean_m", d.points_mean);
    report.set("eval/points_to_surface_median_m", d.points_median);
    report.set("eval/points_to_surface_p95_m", d.points_p95);
    report.set("eval/surface_to_points_mean_m", d.surface_mean);
    report.set("eval/invented_surface_share", d.surface_far_share);
    report.set("eval/points_within_2cm", d.points_near_share);
    report.set("eval/surface_area_m2", d.surface_area);
    report.set("eval/surface_samples", d.samples);
    report.set("eval/points_measured", d.points_measured);
  }
  // Back into the input's frame (identity for Z-up input).
  frame.from_z_up(mesh);
  out.skeleton = fit.skeleton;
  frame.from_z_up(out.skeleton);
  out.cylinders = frame.from_z_up(qsm);
  if (out.error_map) frame.from_z_up(*out.error_map);
}

CloudTree cloud_pipeline(PointCloud first, std::optional<PointCloud> second, const CloudOptions& a,
                         const std::string& source, const std::string& second_source, Progress& progress,
                         Report* report) {
  check_options(a);
  CloudTree out;
  Report& r = report ? *report : out.report;
  prefetch_bark_texture();  // the mesh's bark texture does not depend on the input: made meanwhile
  SkeletonOptions so;
  so.method = a.method;
  so.seed = a.seed;
  if (a.root) {
    so.root = *a.root;
    if (a.metres_per_unit) *so.root *= *a.metres_per_unit;
  }
  to_metres(first, a, source, progress, r);
  // Z-up from here on; the second scan shares the first one's frame.
  out.frame = turn_to_z_up(first, a.up, source, progress, &r);
  const UpFrame& frame = out.frame;
  if (so.root) so.root = frame.to_z_up(*so.root);
  if (!second) keep_one_tree(first, source, so.root, a.seed, progress, r);  // plots: one tree
  std::optional<CleanInput> second_input;
  if (second) {
    to_metres(*second, a, second_source, progress, r);
    frame.to_z_up(*second);
    second_input = CleanInput{std::move(*second), second_source, 0};
  }
  pipeline_detail::check_cancelled(progress, "clean");
  CleanOptions co;
  co.seed = a.seed;
  co.sor_std_ratio = kCloudSorStdRatio;
  PointCloud& clean = out.cleaned;
  clean = clean_point_cloud(CleanInput{std::move(first), source, 0}, std::move(second_input), co, progress, r);
  // Wood and leaves: the skeleton and the cylinders are fitted to the wood only; the leaf
  // points get leaf cards (CloudOptions::leaves); the outside accuracy is measured on both, and
  // the fitted skeleton is pulled onto every point where it crosses a gap of the wood. A
  // skeleton of every point was measured worse on the shared clouds (issue #15,
  // docs/real-scans.md): its branches into the foliage got pipe-model radii (invented area up on
  // 8-11 of 15 clouds) and circles through leaves (median swept residual above 1.5x the direct
  // one on all 15, was 12 of 15).
  WoodLeafResult& classes = out.classes;
  {
    auto s = r.stage("classify");
    WoodLeafOptions wo;
    wo.seed = a.seed;
    classes = classify_wood_leaf(clean, wo, progress);
    r.set("classes/stem_base_to_wood", stem_base_to_wood(clean, classes));
    r.set("classes/wood", classes.wood);
    r.set("classes/leaf", classes.leaf);
  }
  PointCloud wood = clean;
  if (classes.leaf > 0 && classes.wood >= kMinWoodPoints) {
    wood.filter(classes.wood_mask());
  } else if (classes.leaf > 0) {
    progress.warn(source + ": only " + std::to_string(classes.wood) +
                  " points look like wood; fitting branches to every point");
  }
  ScanLeaves leaves;
  leaves.cloud = &clean;
  leaves.season = a.season;
  if (a.leaves) {
    leaves.leaf.resize(clean.size());
    for (std::size_t i = 0; i < clean.size(); ++i) leaves.leaf[i] = classes.classes[i] == kLeafClass;
  }
  const bool wood_only = wood.size() < clean.size();
  pipeline_detail::check_cancelled(progress, "skeleton");
  try {
    const Skeleton skeleton = skeletonize(wood, source, so, progress, r);
    fit_products(out, wood, skeleton, source, source + " (skeleton)", a, progress, r, &leaves);
  } catch (const InputError& e) {
    // The wood alone may be too little to fit (a few scattered linear bits of a bare, smooth
    // stem): then every point is fitted, as without the classification.
    if (!wood_only) throw;
    progress.warn(source + ": the " + std::to_string(wood.size()) + " wood points could not be fitted alone (" +
                  e.what() + "); fitting every point");
    r.set("classes/fitted_every_point", true);
    const Skeleton skeleton = skeletonize(clean, source, so, progress, r);
    fit_products(out, clean, skeleton, source, source + " (skeleton)", a, progress, r, &leaves);
  }
  frame.from_z_up(clean);  // the cleaned cloud in the input's frame
  return out;
}

}  // namespace

CloudTree tree_from_cloud(PointCloud points, const CloudOptions& options, const std::string& source, Progress& progress,
                          Report* report) {
  return cloud_pipeline(std::move(points), std::nullopt, options, source, "", progress, report);
}

CloudTree tree_from_scans(PointCloud first, PointCloud second, const CloudOptions& options, const std::string& source,
                          const std::string& second_source, Progress& progress, Report* report) {
  return cloud_pipeline(std::move(first), std::move(second), options, source, second_source, progress, report);
}

CloudTree fit_tree(PointCloud points, Skeleton skeleton, const CloudOptions& options, const std::string& source,
                   const std::string& skeleton_source, Progress& progress, Report* report) {
  check_options(options);
  CloudTree out;
  Report& r = report ? *report : out.report;
  prefetch_bark_texture();
  to_metres(points, options, source, progress, r);
  out.frame = turn_to_z_up(points, options.up, source, progress, &r);
  if (options.metres_per_unit && *options.metres_per_unit != 1.0) scale_skeleton(skeleton, *options.metres_per_unit);
  out.frame.to_z_up(skeleton);  // the skeleton is in the cloud's frame
  check_skeleton_matches(points, skeleton, skeleton_source);
  fit_products(out, points, skeleton, source, skeleton_source, options, progress, r, nullptr);
  out.cleaned = std::move(points);
  out.frame.from_z_up(out.cleaned);
  return out;
}

}  // namespace treerecon

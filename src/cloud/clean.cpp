#include "debug_optimize.h"  // first: see there
#include "treerecon/cloud/clean.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "treerecon/cloud/filters.h"
#include "treerecon/cloud/ground.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/cloud/normals.h"
#include "treerecon/cloud/registration.h"
#include "treerecon/core/error.h"

namespace treerecon {

namespace {

std::string fmt(double v, int digits = 4) {
  std::ostringstream s;
  s.precision(digits);
  s << v;
  return s.str();
}

// Checks a scan can be cleaned; returns its spacing. `prefix` namespaces report keys.
double check_scan(const CleanInput& in, std::size_t k, const KdTree& tree) {
  const std::size_t n = in.cloud.size();
  if (n < k + 1) {
    throw InputError(in.name, std::to_string(n) + " finite point" + (n == 1 ? "" : "s") +
                                  ": too few to clean (the neighbourhood size is " + std::to_string(k) +
                                  ", so at least " + std::to_string(k + 1) + " points are needed)");
  }
  const Aabb3f box = in.cloud.bounds();
  if (!(box.sizes().norm() > 0)) throw InputError(in.name, "all points are identical");
  double spacing = estimate_spacing(tree, 2000, 1);
  if (!(spacing > 0)) {
    // Almost all points are exact duplicates: fall back to the mean spacing of a sheet.
    spacing = static_cast<double>(box.sizes().norm()) / std::sqrt(static_cast<double>(n));
  }
  return spacing;
}

struct ScanFilterCounts {
  std::size_t non_finite = 0, sor = 0, radius = 0;
};

// Non-finite points, SOR and radius outliers of one scan, applied to the cloud. Returns the
// spacing (of the input, before filtering).
double filter_outliers(CleanInput& in, const CleanOptions& o, std::size_t k, double std_ratio, Progress& progress,
                       Report& report, const std::string& prefix, ScanFilterCounts& counts) {
  counts.non_finite = drop_non_finite(in.cloud) + in.dropped_on_read;
  if (counts.non_finite > 0) {
    progress.warn(in.name + ": dropped " + std::to_string(counts.non_finite) + " point" +
                  (counts.non_finite == 1 ? "" : "s") + " with non-finite coordinates");
  }
  KdTree tree;
  {
    auto s = report.stage("index");
    tree.build(in.cloud.positions());
  }
  // Without SOR only the spacing estimate needs neighbours.
  const double spacing = check_scan(in, o.sor ? k : 2, tree);
  report.set(prefix + "parameters/spacing", spacing);
  std::vector<bool> keep(in.cloud.size(), true);
  if (o.sor) {
    auto s = report.stage("sor");
    progress.begin("clean: statistical outliers" + (prefix.empty() ? std::string() : " (" + in.name + ")"));
    const SorStats st = statistical_outlier_mask(tree, k, std_ratio, keep);
    progress.end();
    counts.sor = st.removed;
    report.set(prefix + "parameters/sor_threshold", st.threshold);
  }
  if (o.radius_outlier) {
    auto s = report.stage("radius");
    const double r = o.radius.value_or(4.0 * spacing);
    const std::size_t m = o.radius_min_neighbours.value_or(4);
    counts.radius = radius_outlier_mask(tree, r, m, keep);
  }
  in.cloud.filter(keep);
  return spacing;
}

// Keeps only attributes both clouds have, then appends b to a (b already in a's frame).
void merge_into(PointCloud& a, PointCloud b) {
  auto unify = [&](auto& va, auto& vb) {
    if (va.empty() != vb.empty()) {
      va.clear();
      vb.clear();
    }
  };
  unify(a.normals(), b.normals());
  unify(a.colors(), b.colors());
  unify(a.intensity(), b.intensity());
  auto append = [](auto& va, const auto& vb) { va.insert(va.end(), vb.begin(), vb.end()); };
  append(a.positions(), b.positions());
  append(a.normals(), b.normals());
  append(a.colors(), b.colors());
  append(a.intensity(), b.intensity());
}

}  // namespace

PointCloud clean_point_cloud(CleanInput first, std::optional<CleanInput> second, const CleanOptions& o,
                             Progress& progress, Report& report) {
  const std::size_t k = o.sor_k.value_or(16);
  const double std_ratio = o.sor_std_ratio.value_or(2.0);
  if (k == 0) throw InputError("--sor", "K must be at least 1");
  if (!(std_ratio > 0)) throw InputError("--sor", "STD must be positive");
  report.set("points/in", first.cloud.size() + first.dropped_on_read);
  report.set("parameters/sor_k", o.sor ? nlohmann::json(k) : nlohmann::json("off"));
  report.set("parameters/sor_std_ratio", std_ratio);

  ScanFilterCounts c1;
  const double spacing = filter_outliers(first, o, k, std_ratio, progress, report, "", c1);
  std::size_t non_finite = c1.non_finite, removed_sor = c1.sor, removed_radius = c1.radius;
  report.set("parameters/radius_outlier",
             o.radius_outlier ? nlohmann::json({{"radius", o.radius.value_or(4.0 * spacing)},
                                                {"min_neighbours", o.radius_min_neighbours.value_or(4)}})
                              : nlohmann::json("off"));

  PointCloud cloud = std::move(first.cloud);
  if (second) {
    report.set("points/in_second", second->cloud.size() + second->dropped_on_read);
    ScanFilterCounts c2;
    filter_outliers(*second, o, k, std_ratio, progress, report, "second/", c2);
    non_finite += c2.non_finite;
    removed_sor += c2.sor;
    removed_radius += c2.radius;
    auto s = report.stage("registration");
    progress.begin("clean: registering " + second->name + " onto " + first.name);
    IcpOptions io;
    io.spacing = spacing;
    io.seed = o.seed;
    const IcpResult r = register_icp(cloud, second->cloud, io);
    progress.end();
    report.set("icp/iterations", r.iterations);
    report.set("icp/rms", r.rms);
    report.set("icp/overlap", r.overlap);
    report.set("icp/converged", r.converged);
    report.set("icp/coarse_yaw_deg", r.coarse_yaw_deg);
    // Reported in world coordinates: maps the second scan's points onto the first's.
    Eigen::Isometry3d world = r.transform;
    world.translation() = r.transform.translation() + cloud.origin() - r.transform.linear() * cloud.origin();
    const Eigen::Matrix4d m = world.matrix();
    nlohmann::json rows = nlohmann::json::array();
    for (int i = 0; i < 4; ++i) rows.push_back({m(i, 0), m(i, 1), m(i, 2), m(i, 3)});
    report.set("icp/transform", rows);
    if (r.overlap < o.min_overlap) {
      throw InputError(second->name, "scans do not overlap (overlap " + fmt(100.0 * r.overlap, 2) +
                                         " %, at least " + fmt(100.0 * o.min_overlap, 2) + " % needed); not merged");
    }
    if (!r.converged) {
      throw InputError(second->name, "registration did not converge in " + std::to_string(r.iterations) +
                                         " iterations (RMS " + fmt(r.rms) + ", overlap " + fmt(100.0 * r.overlap, 2) +
                                         " %); not merged");
    }
    progress.message("clean: registered " + second->name + ": RMS " + fmt(r.rms) + ", overlap " +
                     fmt(100.0 * r.overlap, 3) + " %, " + std::to_string(r.iterations) + " iterations");
    merge_into(cloud, transform_into(second->cloud, cloud, r.transform));
  }
  report.set("points/non_finite_dropped", non_finite);
  report.set("removed/sor", removed_sor);
  report.set("removed/radius", removed_radius);

  // Ground and clusters share one index over the (merged) cloud.
  KdTree tree;
  {
    auto s = report.stage("index");
    tree.build(cloud.positions());
  }
  std::vector<bool> keep(cloud.size(), true);
  std::size_t removed_ground = 0;
  if (o.ground && cloud.size() >= 10) {
    auto s = report.stage("ground");
    progress.begin("clean: ground");
    GroundOptions go;
    go.spacing = spacing;
    go.seed = o.seed;
    const GroundResult g = remove_ground(cloud.positions(), go, keep);
    progress.end();
    removed_ground = g.removed;
    report.set("ground/found", g.found);
    if (g.found) {
      report.set("ground/slope_deg", g.slope_deg);
      report.set("ground/trunk_points_kept", g.trunk_kept);
    } else {
      report.set("ground/reason", g.reason);
    }
  } else {
    report.set("ground/found", nlohmann::json("off"));
  }
  report.set("removed/ground", removed_ground);

  std::size_t removed_clusters = 0;
  const double link = o.cluster_link.value_or(6.0 * spacing);
  if (o.min_cluster.value_or(1) > 0) {
    auto s = report.stage("clusters");
    progress.begin("clean: isolated clusters");
    // Default: components below 0.01 % of the largest (the tree itself), at least 10 points.
    const ClusterStats st = o.min_cluster ? small_cluster_mask(cloud.positions(), link, *o.min_cluster, keep)
                                          : small_cluster_mask(cloud.positions(), link, 10, keep, 1e-4);
    removed_clusters = st.removed;
    const std::size_t min_size = st.min_size;
    report.set("clusters/count", st.clusters);
    report.set("clusters/removed", st.removed_clusters);
    report.set("clusters/largest", st.largest);
    progress.end();
    report.set("parameters/min_cluster", min_size);
    report.set("parameters/cluster_link", link);
  } else {
    report.set("parameters/min_cluster", "off");
  }
  report.set("removed/clusters", removed_clusters);
  tree = KdTree();
  cloud.filter(keep);
  if (cloud.size() < 3) {
    throw InputError(first.name, "no points left after cleaning (" + std::to_string(cloud.size()) + ")");
  }

  double voxel = 0;
  if (o.voxel) {
    voxel = *o.voxel;
    if (voxel < 0 || !std::isfinite(voxel)) throw InputError("--voxel", "SIZE must be positive (or 0 for none)");
  } else if (cloud.size() > o.voxel_above) {
    auto s = report.stage("voxel");
    voxel = voxel_size_for_count(cloud, spacing, o.voxel_target);
  }
  report.set("parameters/voxel", voxel > 0 ? nlohmann::json(voxel) : nlohmann::json("off"));
  report.set("parameters/voxel_mode", o.voxel_mode == VoxelMode::Average ? "average" : "closest");
  if (voxel > 0) {
    auto s = report.stage("voxel");
    progress.begin("clean: voxel downsampling");
    cloud = voxel_downsample(cloud, voxel, o.voxel_mode);
    progress.end();
  }
  report.set("points/after_voxel", cloud.size());

  if (o.normals) {
    auto s = report.stage("normals");
    progress.begin("clean: normals");
    KdTree t(cloud.positions());
    estimate_normals(cloud, t, std::min<std::size_t>(16, cloud.size() - 1));
    const Eigen::Vector2f axis = trunk_axis_xy(cloud);
    orient_normals_outward(cloud, axis, static_cast<float>(spacing));
    progress.end();
  }
  report.set("points/out", cloud.size());
  return cloud;
}

}  // namespace treerecon

#include "treerecon/skeleton/skeletonize.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Eigenvalues>

#include "treerecon/cloud/downsample.h"
#include "treerecon/cloud/filters.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/error.h"
#include "treerecon/skeleton/compare.h"
#include "treerecon/skeleton/graph_skeleton.h"
#include "treerecon/skeleton/l1_medial.h"
#include "treerecon/skeleton/skeleton_graph.h"

namespace treerecon {

SkeletonMethod parse_skeleton_method(const std::string& text, const std::string& option) {
  if (text == "l1") return SkeletonMethod::L1;
  if (text == "graph") return SkeletonMethod::Graph;
  throw InputError(option, "unknown method '" + text + "' (expected l1 or graph)");
}

const char* skeleton_method_name(SkeletonMethod m) { return m == SkeletonMethod::L1 ? "l1" : "graph"; }

namespace {

std::string fmt(const char* f, double a) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), f, a);
  return buf;
}

// Refuses clouds that are no tree, from the principal extents of the whole cloud.
void check_shape(const PointCloud& cloud, const std::string& source) {
  const std::size_t n = cloud.size();
  if (n < 50) throw InputError(source, "too few points: " + std::to_string(n) + " (a skeleton needs at least 50)");
  const Aabb3f box = cloud.bounds();
  if (box.diagonal().norm() < 1e-3f) {
    throw InputError(source, "all " + std::to_string(n) + " points lie within 1 mm of each other (a single cluster), not a tree");
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : cloud.positions()) mean += p.cast<double>();
  mean /= static_cast<double>(n);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : cloud.positions()) {
    const Eigen::Vector3d d = p.cast<double>() - mean;
    cov += d * d.transpose();
  }
  cov /= static_cast<double>(n);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  const Eigen::Vector3d sd = eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();  // ascending
  if (sd(1) < 0.01 * sd(2)) {
    throw InputError(source, "cloud is a line (all points within " + fmt("%.3g", 3 * sd(1)) +
                                 " m of a segment), not a tree");
  }
  if (sd(0) < 0.03 * sd(1)) {
    throw InputError(source, "cloud is flat (a plane: thickness " + fmt("%.3g", 3 * sd(0)) + " m over " +
                                 fmt("%.3g", 3 * sd(1)) + " m), not a tree");
  }
}

}  // namespace

void report_skeleton(const Skeleton& s, Report& report) {
  report.set("skeleton/nodes", s.size());
  report.set("skeleton/branches", s.branches().size());
  report.set("skeleton/tips", s.tip_count());
  report.set("skeleton/junctions", s.junction_count());
  report.set("skeleton/length_m", s.total_length());
  report.set("skeleton/max_order", s.max_order());
}

Skeleton skeletonize(const PointCloud& input, const std::string& source, const SkeletonOptions& o,
                     Progress& progress, Report& report) {
  PointCloud cloud;
  KdTree tree;
  double spacing = 0, diag = 0;
  {
    auto stage = report.stage("skeleton/prepare");
    // Keep only finite points (the readers keep NaN rows for the caller to drop).
    std::vector<bool> keep(input.size(), true);
    std::size_t bad = 0;
    for (std::size_t i = 0; i < input.size(); ++i) {
      if (!input.positions()[i].allFinite()) {
        keep[i] = false;
        ++bad;
      }
    }
    cloud.set_origin(input.origin());
    cloud.positions() = input.positions();
    if (bad > 0) {
      cloud.filter(keep);
      progress.warn(source + ": " + std::to_string(bad) + " points with a non-finite coordinate ignored");
      report.set("points/non_finite", bad);
    }
    check_shape(cloud, source);
    // Very large clouds: clustered downsampling first (the skeleton does not need > 150k).
    if (cloud.size() > 200000) {
      KdTree full(cloud.positions());
      const double s = estimate_spacing(full);
      const double voxel = voxel_size_for_count(cloud, s, 150000);
      if (voxel > 0) cloud = voxel_downsample(cloud, voxel, VoxelMode::Average);
      report.set("skeleton/voxel", voxel);
    }
    tree.build(cloud.positions());
    spacing = estimate_spacing(tree);
    diag = static_cast<double>(cloud.bounds().diagonal().norm());
    if (!(spacing > 0)) throw InputError(source, "all points have identical twins and nothing else near: no spacing");
    report.set("points/in", input.size());
    report.set("points/used", cloud.size());
    report.set("skeleton/spacing", spacing);
  }

  std::optional<Eigen::Vector3d> root;
  if (o.root) {
    if (!o.root->allFinite()) throw InputError(source, "root is not a finite point");
    root = *o.root - cloud.origin();
    const double d = std::sqrt(static_cast<double>(tree.nearest(root->cast<float>()).second));
    const double tol = o.root_tolerance > 0 ? o.root_tolerance : std::max({0.5, 0.05 * diag, 10 * spacing});
    if (d > tol) {
      char buf[200];
      std::snprintf(buf, sizeof(buf), "root (%.3f, %.3f, %.3f) is %.2f m from the nearest point (at most %.2f m allowed)",
                    o.root->x(), o.root->y(), o.root->z(), d, tol);
      throw InputError(source, buf);
    }
  }

  FinishOptions fo;
  fo.root = root;
  fo.node_spacing = o.node_spacing > 0 ? o.node_spacing : std::max(4 * spacing, diag / 150);
  report.set("skeleton/method", skeleton_method_name(o.method));
  report.set("skeleton/node_spacing", fo.node_spacing);

  SkeletonGraph graph;
  if (o.method == SkeletonMethod::Graph) {
    auto stage = report.stage("skeleton/graph");
    progress.begin("skeleton: graph method");
    GraphSkeletonOptions go;
    go.bin_width = o.bin_width > 0 ? o.bin_width : fo.node_spacing;
    go.root = root;
    GraphSkeletonStats st;
    graph = graph_skeleton(cloud.positions(), tree, spacing, go, &st);
    progress.end();
    report.set("skeleton/graph/bin_width", go.bin_width);
    report.set("skeleton/graph/clusters", st.clusters);
    report.set("skeleton/graph/components", st.components);
    report.set("skeleton/graph/noise_points", st.noise_points);
  } else {
    auto stage = report.stage("skeleton/l1");
    L1MedialOptions lo;
    lo.samples = o.samples > 0 ? o.samples : std::clamp<std::size_t>(cloud.size() / 50, 300, 2500);
    lo.input_points = cloud.size();
    lo.seed = o.seed;
    L1MedialStats st;
    graph = l1_medial_skeleton(cloud.positions(), tree, lo, progress, &st);
    report.set("skeleton/l1/samples", st.samples);
    report.set("skeleton/l1/attraction_points", st.attraction_points);
    report.set("skeleton/l1/h0", st.h0);
    report.set("skeleton/l1/h_final", st.h_final);
    report.set("skeleton/l1/h_median_start", st.h_median_start);
    report.set("skeleton/l1/h_min_start", st.h_min_start);
    report.set("skeleton/l1/bridges", st.bridges);
    report.set("skeleton/l1/stray", st.stray);
    report.set("skeleton/l1/steps", st.steps);
    report.set("skeleton/l1/iterations", st.iterations);
    report.set("skeleton/l1/branches", st.branches);
    report.set("skeleton/l1/frozen", st.frozen);
  }
  Skeleton s;
  {
    auto stage = report.stage("skeleton/finish");
    s = finish_skeleton(graph, cloud, tree, fo, source);
  }
  report_skeleton(s, report);
  {
    // Support by the points (#17: no edge across empty space, coverage of the points).
    auto stage = report.stage("skeleton/support");
    const SkeletonSupport sup = skeleton_support(s, tree, cloud.origin());  // cloud: finite points
    report.set("skeleton/off_points_share", sup.off_points_share);
    report.set("skeleton/point_coverage", sup.coverage);
  }
  return s;
}

}  // namespace treerecon

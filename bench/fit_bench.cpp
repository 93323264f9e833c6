// Fit benchmarks (bench/results/fit.md): radius error per branch and total volume on synthetic
// trees with known radii and 3 mm noise (skeletonize + fit, default options), and the time of
// the fit stage. End-to-end timings of `treerecon cloud` on the shared clouds: bench/fit_cloud.sh.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>

#include "treerecon/core/progress.h"
#include "treerecon/core/random.h"
#include "treerecon/fit/circle_fit.h"
#include "treerecon/core/report.h"
#include "treerecon/fit/fit.h"
#include "treerecon/skeleton/compare.h"
#include "treerecon/skeleton/skeletonize.h"
#include "treerecon/skeleton/synthetic_tree.h"

namespace {

using namespace treerecon;

// Median swept radius of the nodes along the middle 80 % of a true cylinder (NaN if < 2 nodes).
double recovered_radius(const Skeleton& s, const AxisSegment& c) {
  std::vector<double> r;
  const Eigen::Vector3d d = c.b - c.a;
  for (const SkeletonNode& n : s.nodes()) {
    const double u = (n.position - c.a).dot(d) / d.squaredNorm();
    if (u < 0.1 || u > 0.9 || point_segment_distance(n.position, c.a, c.b) > 0.5 * c.radius) continue;
    r.push_back(n.radius);
  }
  if (r.size() < 2) return NAN;
  std::nth_element(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(r.size() / 2), r.end());
  return r[r.size() / 2];
}

void BM_SyntheticRadius(benchmark::State& state) {
  SyntheticAxisTreeOptions o;
  o.points = static_cast<std::size_t>(state.range(1));
  o.noise = 0.003;
  o.seed = static_cast<std::uint64_t>(state.range(0));
  const SyntheticAxisTree t = make_synthetic_axis_tree(o);
  Report report;
  const Skeleton sk = skeletonize(t.cloud, "synthetic", SkeletonOptions{}, Progress::silent(), report);
  FitResult fit;
  for (auto _ : state) fit = fit_skeleton(t.cloud, sk, FitOptions{}, Progress::silent(), report);
  double worst = 0, sum = 0, truth_volume = 0;
  int n = 0, missing = 0, within = 0;
  for (const AxisSegment& c : t.axes) {
    truth_volume += std::numbers::pi * c.radius * c.radius * (c.b - c.a).norm();
    if (c.radius < 0.02 - 1e-9) continue;
    const double r = recovered_radius(fit.skeleton, c);
    if (!std::isfinite(r)) {
      ++missing;
      continue;
    }
    const double e = std::abs(r - c.radius) / c.radius;
    const char* verbose = std::getenv("FIT_BENCH_VERBOSE");
    if (verbose && e > (std::atoi(verbose) >= 2 ? 0.1 : 0.2)) {
      std::fprintf(stderr, "seed %d: cylinder r %.3f at (%.2f %.2f %.2f) -> %.3f\n", static_cast<int>(state.range(0)),
                   c.radius, c.a.x(), c.a.y(), c.a.z(), r);
    }
    worst = std::max(worst, e);
    sum += e;
    within += e <= 0.10;
    ++n;
  }
  const CylinderModel model = fit_cylinder_model(fit);
  const double volume = model.summary().total_volume;
  if (const char* v = std::getenv("FIT_BENCH_VERBOSE"); v && std::atoi(v) >= 3) {
    if (std::atoi(v) >= 4) {
      const std::vector<int> stem = sk.axes().front().nodes;
      for (std::size_t k = 0; k < std::min<std::size_t>(16, stem.size()); ++k) {
        const Eigen::Vector3d a = sk.node(stem[k]).position, b = fit.skeleton.node(stem[k]).position;
        std::fprintf(stderr, "  stem %zu: (%.3f %.3f %.3f) -> (%.3f %.3f %.3f) r %.3f\n", k, a.x(), a.y(), a.z(), b.x(), b.y(), b.z(), fit.skeleton.node(stem[k]).radius);
      }
    }
    // Model volume by the nearest true cylinder (of each model cylinder's midpoint).
    std::vector<double> got(t.axes.size(), 0.0);
    for (const QsmCylinder& c : model.cylinders()) {
      const Eigen::Vector3d mid = c.start + 0.5 * c.length * c.axis;
      std::size_t best = 0;
      double bd = INFINITY;
      for (std::size_t i = 0; i < t.axes.size(); ++i) {
        const double d = point_segment_distance(mid, t.axes[i].a, t.axes[i].b) - t.axes[i].radius;
        if (d < bd) bd = d, best = i;
      }
      got[best] += std::numbers::pi * c.radius * c.radius * c.length;
      if (std::atoi(v) >= 4 && best == 0) {
        std::fprintf(stderr, "  -> branch %d order %d r %.3f len %.3f z %.2f added %d\n", c.branch, c.branch_order, c.radius, c.length, mid.z(), int(c.added));
      }
    }
    for (std::size_t i = 0; i < t.axes.size(); ++i) {
      const AxisSegment& c = t.axes[i];
      const double want = std::numbers::pi * c.radius * c.radius * (c.b - c.a).norm();
      std::fprintf(stderr, "seed %d: cylinder %zu r %.3f (%.2f %.2f %.2f)-(%.2f %.2f %.2f) volume %.5f -> %.5f (%+.0f %%)\n", static_cast<int>(state.range(0)), i,
                   c.radius, c.a.x(), c.a.y(), c.a.z(), c.b.x(), c.b.y(), c.b.z(), want, got[i], 100 * (got[i] - want) / want);
    }
  }
  state.counters["branches_r2cm"] = n;
  state.counters["missing"] = missing;
  state.counters["within_10pct"] = within;  // issue #7: every found r >= 2 cm branch within 10 %
  state.counters["radius_err_max"] = worst;
  state.counters["radius_err_mean"] = n ? sum / n : 0;
  state.counters["volume_err"] = (volume - truth_volume) / truth_volume;
  state.counters["sampled_share"] = static_cast<double>(fit.stats.sampled) / static_cast<double>(fit.stats.nodes);
  state.counters["residual_direct_mm"] = fit.stats.slice_direct.mean * 1e3;
  state.counters["residual_swept_mm"] = fit.stats.slice_swept.mean * 1e3;
  state.counters["resampled"] = static_cast<double>(fit.resampled);
}
BENCHMARK(BM_SyntheticRadius)
    ->ArgsProduct({{1, 2, 3, 4, 5}, {20000, 80000}})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->UseRealTime();

// The floor of the residual table (issue #15, docs/fit.md "Residuals"): straight cylinders of
// known radius R along z scanned as real scans are (one-sided arcs, centimetre noise, a doubled
// wall, leaves in the slab, a skeleton off towards the scanned side), fitted with the defaults.
// Per class, over the table's slices (sampled, not inside another branch) and on the table's own
// points (each slice's circle inliers): the median residual of the direct circle, of the swept
// model and of the TRUE cylinder, and the radius bias of the direct circle, of the node's axis
// distances (their median) and of the swept model; and the fixed-radius arc fit of rule 11
// (centre only, radius = the axis median): its residual and its centre's distance from the
// true axis. `--benchmark_filter=BM_SliceFloor --benchmark_counters_tabular=true`.
struct SliceClass {
  const char* name;
  double radius, arc_deg, noise, density, wall_offset, leaves, skeleton_offset;  // offset: x R, towards the scan
};
constexpr SliceClass kSliceClasses[] = {
    {"ring_3mm", 0.12, 360, 0.003, 3000, 0, 0, 0},
    {"arc180_3mm", 0.12, 180, 0.003, 3000, 0, 0, 0},
    {"arc140_3mm_off", 0.12, 140, 0.003, 3000, 0, 0, 0.5},
    {"arc90_3mm_off", 0.12, 90, 0.003, 3000, 0, 0, 0.5},
    {"arc140_10mm_off", 0.12, 140, 0.010, 3000, 0, 0, 0.5},
    {"ring_25mm_sparse", 0.20, 360, 0.025, 400, 0, 0, 0},
    {"arc180_25mm_sparse", 0.20, 180, 0.025, 400, 0, 0, 0},
    {"arc140_25mm_off", 0.20, 140, 0.025, 400, 0, 0, 0.5},
    {"arc90_2mm_off", 0.05, 90, 0.002, 6000, 0, 0, 0.5},
    {"ring_wall2cm", 0.10, 360, 0.003, 3000, 0.02, 0, 0},
    {"arc140_wall2cm_off", 0.10, 140, 0.003, 3000, 0.02, 0, 0.5},
    {"ring_leaves", 0.08, 360, 0.003, 3000, 0, 0.4, 0},
    {"arc140_leaves_off", 0.08, 140, 0.003, 3000, 0, 0.4, 0.5},
    {"arc140_25mm_leaves_off", 0.20, 140, 0.025, 400, 0, 0.4, 0.5},
};

double median_or_nan(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

void BM_SliceFloor(benchmark::State& state) {
  const SliceClass& c = kSliceClasses[state.range(0)];
  state.SetLabel(c.name);
  constexpr double kLength = 3.0, kStep = 0.05, kPi = std::numbers::pi;
  Rng rng(static_cast<std::uint64_t>(100 + state.range(0)));
  PointCloud cloud;
  const double arc = c.arc_deg * kPi / 180.0;
  const int n = static_cast<int>(arc * c.radius * kLength * c.density);
  for (int wall = 0; wall < (c.wall_offset > 0 ? 2 : 1); ++wall) {
    const double r = c.radius + wall * c.wall_offset;
    for (int i = 0; i < n; ++i) {
      const double z = rng.uniform(0.0, kLength), phi = rng.uniform(-0.5 * arc, 0.5 * arc);
      cloud.add_world(Eigen::Vector3d(r * std::cos(phi) + rng.normal(0, c.noise), r * std::sin(phi) + rng.normal(0, c.noise),
                                      z + rng.normal(0, c.noise)));
    }
  }
  // Leaves: a share of extra points scattered in a shell 3 cm to 3 R + 10 cm from the axis.
  const std::size_t bark = cloud.size();
  for (std::size_t i = 0; i < static_cast<std::size_t>(c.leaves * static_cast<double>(bark)); ++i) {
    const double rr = rng.uniform(c.radius + 0.03, 3 * c.radius + 0.1), phi = rng.uniform(0.0, 2 * kPi), z = rng.uniform(0.0, kLength);
    cloud.add_world({rr * std::cos(phi), rr * std::sin(phi), z});
  }
  Skeleton sk;
  int prev = -1;
  for (int i = 0; i <= static_cast<int>(std::lround(kLength / kStep)); ++i) {
    prev = sk.add_node(Eigen::Vector3d(c.skeleton_offset * c.radius, 0, i * kStep), 0, prev);
  }
  FitOptions o;
  o.keep_inliers = true;
  Report report;
  FitResult fit;
  for (auto _ : state) fit = fit_skeleton(cloud, sk, o, Progress::silent(), report);
  const double truth_r = c.radius + 0.5 * c.wall_offset;  // a doubled wall: between the walls
  std::vector<double> direct, swept, truth, fixed, fixed_off, b_direct, b_axis, b_swept;
  for (std::size_t i = 0; i < fit.slices.size(); ++i) {
    const FitSlice& sl = fit.slices[i];
    if (!sl.sampled || sl.verdict == SweepVerdict::InsideBranch || sl.inlier_points.empty()) continue;
    direct.push_back(sl.direct_residual);
    swept.push_back(sl.swept_residual);
    double t = 0;
    std::vector<Eigen::Vector2d> plane;
    const Eigen::Vector3d node = sk.node(static_cast<int>(i)).position;  // the skeleton's node
    for (const Eigen::Vector3d& q : sl.inlier_points) {
      t += std::abs(q.head<2>().norm() - truth_r);
      plane.push_back(q.head<2>() - node.head<2>());
    }
    truth.push_back(t / static_cast<double>(sl.inlier_points.size()));
    b_direct.push_back(sl.direct_radius / truth_r - 1);
    if (std::isfinite(sl.axis_radius)) b_axis.push_back(sl.axis_radius / truth_r - 1);
    b_swept.push_back(sl.swept_radius / truth_r - 1);
    if (std::isfinite(sl.axis_radius) && sl.axis_radius > 0) {
      const Eigen::Vector2d free_centre = sl.center.head<2>() - node.head<2>();
      const std::optional<CentreFit> f =
          fit_circle_centre(plane, sl.axis_radius, Eigen::Vector2d::Zero(), free_centre, std::max(0.003, 0.15 * sl.axis_radius));
      if (f) {
        fixed.push_back(f->residual);
        fixed_off.push_back((f->center + node.head<2>()).norm());
      }
    }
  }
  const double md = median_or_nan(direct);
  state.counters["slices"] = static_cast<double>(direct.size());
  state.counters["kept"] = static_cast<double>(fit.stats.consistent);
  state.counters["reliable"] = static_cast<double>(fit.stats.reliable);
  state.counters["direct_mm"] = md * 1e3;
  state.counters["ratio_model"] = median_or_nan(swept) / md;
  state.counters["ratio_truth"] = median_or_nan(truth) / md;
  state.counters["ratio_fixed_axis"] = median_or_nan(fixed) / md;
  state.counters["bias_direct"] = median_or_nan(b_direct);
  state.counters["bias_axis"] = median_or_nan(b_axis);
  state.counters["bias_swept"] = median_or_nan(b_swept);
  state.counters["fixed_centre_off_mm"] = median_or_nan(fixed_off) * 1e3;
}
BENCHMARK(BM_SliceFloor)
    ->DenseRange(0, static_cast<int>(std::size(kSliceClasses)) - 1)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->UseRealTime();

}  // namespace

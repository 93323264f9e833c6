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

}  // namespace

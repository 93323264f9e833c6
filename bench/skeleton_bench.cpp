// Skeleton benchmarks (bench/results/skeleton.md): both methods on an 80k-point synthetic tree
// (accuracy against the known axes as counters) and on the shared real clouds.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>

#include "treerecon/core/progress.h"
#include "treerecon/core/report.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/skeleton/compare.h"
#include "treerecon/skeleton/skeletonize.h"
#include "treerecon/skeleton/synthetic_tree.h"

namespace {

using namespace treerecon;

const SyntheticAxisTree& tree80k() {
  static const SyntheticAxisTree t = [] {
    SyntheticAxisTreeOptions o;
    o.points = 80000;
    o.seed = 11;
    return make_synthetic_axis_tree(o);
  }();
  return t;
}

// Benchmark argument: 0 graph, 1 l1.
SkeletonMethod method_of(std::int64_t arg) { return arg == 0 ? SkeletonMethod::Graph : SkeletonMethod::L1; }

void run(benchmark::State& state, const PointCloud& cloud, SkeletonMethod method, const std::vector<AxisSegment>* axes) {
  SkeletonOptions o;
  o.method = method;
  Skeleton s;
  Report report;
  for (auto _ : state) {
    report = Report();
    s = skeletonize(cloud, "bench", o, Progress::silent(), report);
  }
  state.counters["points"] = static_cast<double>(cloud.size());
  state.counters["nodes"] = static_cast<double>(s.size());
  state.counters["tips"] = s.tip_count();
  state.counters["length_m"] = s.total_length();
  state.counters["connected"] = s.preorder().size() == s.size() ? 1 : 0;
  for (const auto& [name, stage] : {std::pair{"s_prepare", "skeleton/prepare"}, {"s_graph", "skeleton/graph"},
                                    {"s_l1", "skeleton/l1"}, {"s_finish", "skeleton/finish"}}) {
    if (report.seconds(stage) > 0) state.counters[name] = report.seconds(stage);
  }
  if (axes) {
    const SkeletonAccuracy acc = compare_to_axes(s, *axes, 0.05, 0.01, 0.01);
    state.counters["recall"] = acc.recall;
    state.counters["precision"] = acc.precision;
  }
}

void BM_Synthetic80k(benchmark::State& state) {
  const auto method = method_of(state.range(0));
  state.SetLabel(skeleton_method_name(method));
  run(state, tree80k().cloud, method, &tree80k().axes);
}
BENCHMARK(BM_Synthetic80k)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

// Accuracy over seeds (bench/results/skeleton-accuracy.md): nine 80k-point synthetic trees
// (seeds 1..9, 3 mm noise); median and minimum recall / precision, median wall seconds per skeleton.
void BM_SyntheticSeeds(benchmark::State& state) {
  const auto method = method_of(state.range(0));
  state.SetLabel(skeleton_method_name(method));
  std::vector<double> recall, precision, seconds, tips;
  for (auto _ : state) {
    recall.clear();
    precision.clear();
    seconds.clear();
    tips.clear();
    for (std::uint64_t seed = 1; seed <= 9; ++seed) {
      state.PauseTiming();
      SyntheticAxisTreeOptions to;
      to.points = 80000;
      to.seed = seed;
      const SyntheticAxisTree t = make_synthetic_axis_tree(to);
      state.ResumeTiming();
      SkeletonOptions o;
      o.method = method;
      Report report;
      const auto start = std::chrono::steady_clock::now();
      const Skeleton s = skeletonize(t.cloud, "bench", o, Progress::silent(), report);
      seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
      const SkeletonAccuracy acc = compare_to_axes(s, t.axes, 0.05, 0.01, 0.01);
      recall.push_back(acc.recall);
      precision.push_back(acc.precision);
      tips.push_back(s.tip_count());
      if (std::getenv("TREERECON_BENCH_VERBOSE"))
        std::fprintf(stderr, "%s seed %d: recall %.3f precision %.3f tips %zu nodes %zu\n", skeleton_method_name(method),
                     static_cast<int>(seed), acc.recall, acc.precision, static_cast<std::size_t>(s.tip_count()), s.size());
      if (std::getenv("TREERECON_BENCH_VERBOSE") && std::string(std::getenv("TREERECON_BENCH_VERBOSE")) == "2") {
        for (const auto& e : skeleton_segments(s)) {
          const Eigen::Vector3d m = 0.5 * (e.a + e.b);
          double dthick = 1e9, dall = 1e9;
          for (const auto& ax : t.axes) {
            const double d = point_segment_distance(m, ax.a, ax.b);
            dall = std::min(dall, d);
            if (ax.radius >= 0.01) dthick = std::min(dthick, d);
          }
          if (dthick > 0.05 && dall <= 0.05) continue;  // near a thin axis only: not counted
          if (dthick > 0.05)
            std::fprintf(stderr, "  far edge at (%.2f %.2f %.2f) len %.3f: %.3f m from a thick axis, r %.3f\n", m.x(), m.y(), m.z(),
                         (e.b - e.a).norm(), dthick, e.radius);
        }
      }
    }
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  state.counters["recall_median"] = median(recall);
  state.counters["precision_median"] = median(precision);
  state.counters["recall_min"] = *std::min_element(recall.begin(), recall.end());
  state.counters["precision_min"] = *std::min_element(precision.begin(), precision.end());
  state.counters["s_median"] = median(seconds);
  state.counters["tips_median"] = median(tips);  // true: 16
}
BENCHMARK(BM_SyntheticSeeds)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();

// Scaling (#17): both methods on the synthetic tree at 10k, 100k and 1M points (skeletonize
// voxel-downsamples clouds above 200k points to ~150k first, so 1M measures that step too).
void BM_Scaling(benchmark::State& state) {
  const auto method = method_of(state.range(0));
  const auto points = static_cast<std::size_t>(state.range(1));
  state.SetLabel(skeleton_method_name(method));
  SyntheticAxisTreeOptions to;
  to.points = points;
  to.seed = 11;
  const SyntheticAxisTree t = make_synthetic_axis_tree(to);
  run(state, t.cloud, method, &t.axes);
}
BENCHMARK(BM_Scaling)
    ->ArgsProduct({{0, 1}, {10000, 100000, 1000000}})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->UseRealTime();

void BM_Shared(benchmark::State& state, const char* file) {
  const std::string path = std::string(TREERECON_SHARED_DATA) + "/clouds/" + file;
  if (!std::filesystem::exists(path)) {
    state.SkipWithError("shared data absent");
    return;
  }
  static std::map<std::string, PointCloud> cache;
  if (!cache.count(path)) cache[path] = read_point_cloud(path);
  const auto method = method_of(state.range(0));
  state.SetLabel(skeleton_method_name(method));
  run(state, cache[path], method, nullptr);
}
BENCHMARK_CAPTURE(BM_Shared, adtree_tiny, "adtree_tiny.xyz")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Shared, adtree_tree1, "adtree_tree1.xyz")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Shared, adtree_tree13, "adtree_tree13.xyz")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Shared, archi_tree2, "archi_tree2.las")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Shared, pytlidar_tree2, "pytlidar_tree2.las")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();

}  // namespace

// Skeleton benchmarks (bench/results/skeleton.md): both methods on an 80k-point synthetic tree
// (accuracy against the known axes as counters) and on the shared real clouds.
#include <benchmark/benchmark.h>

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
  const auto method = state.range(0) == 0 ? SkeletonMethod::Graph : SkeletonMethod::L1;
  state.SetLabel(skeleton_method_name(method));
  run(state, tree80k().cloud, method, &tree80k().axes);
}
BENCHMARK(BM_Synthetic80k)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

void BM_Shared(benchmark::State& state, const char* file) {
  const std::string path = std::string(TREERECON_SHARED_DATA) + "/clouds/" + file;
  if (!std::filesystem::exists(path)) {
    state.SkipWithError("shared data absent");
    return;
  }
  static std::map<std::string, PointCloud> cache;
  if (!cache.count(path)) cache[path] = read_point_cloud(path);
  const auto method = state.range(0) == 0 ? SkeletonMethod::Graph : SkeletonMethod::L1;
  state.SetLabel(skeleton_method_name(method));
  run(state, cache[path], method, nullptr);
}
BENCHMARK_CAPTURE(BM_Shared, adtree_tiny, "adtree_tiny.xyz")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Shared, adtree_tree1, "adtree_tree1.xyz")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Shared, adtree_tree13, "adtree_tree13.xyz")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Shared, archi_tree2, "archi_tree2.las")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Shared, pytlidar_tree2, "pytlidar_tree2.las")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();

}  // namespace

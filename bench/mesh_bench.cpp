// Tube mesher throughput on a synthetic grown tree: 20,000 nodes on 2,000 axes (a trunk, 49
// primaries, 1,950 secondaries), built in code so the benchmark needs no data files.
#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <cmath>

#include "treerecon/core/random.h"
#include "treerecon/mesh/tube_mesher.h"

namespace {

using treerecon::Rng;
using treerecon::Skeleton;

int grow_axis(Skeleton& s, Rng& rng, int from, Eigen::Vector3d dir, int nodes, double step, double r0,
              std::vector<int>* chain) {
  int p = from;
  Eigen::Vector3d pos = s.node(from).position;
  for (int i = 1; i <= nodes; ++i) {
    dir = (dir + Eigen::Vector3d(rng.normal(0, 0.05), rng.normal(0, 0.05), 0.02)).normalized();
    pos += step * dir;
    p = s.add_node(pos, r0 * (1.0 - 0.8 * i / nodes), p);
    if (chain) chain->push_back(p);
  }
  return p;
}

Eigen::Vector3d side_dir(Rng& rng, const Eigen::Vector3d& d) {
  const Eigen::Vector3d side = d.cross(Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal())).normalized();
  return (0.5 * d + 0.85 * side).normalized();
}

const Skeleton& grown_tree() {
  static const Skeleton tree = [] {
    Skeleton s;
    Rng rng(2026);
    const int root = s.add_node({0, 0, 0}, 0.4, -1);
    std::vector<int> trunk;
    grow_axis(s, rng, root, {0, 0, 1}, 150, 0.08, 0.4, &trunk);
    for (int k = 0; k < 49; ++k) {
      const int at = trunk[static_cast<std::size_t>(40 + k * 100 / 49)];
      const Eigen::Vector3d d = side_dir(rng, {0, 0, 1});
      std::vector<int> primary;
      grow_axis(s, rng, at, d, 41, 0.1, s.node(at).radius * 0.5, &primary);
      for (int q = 0; q < 40 && k * 40 + q < 1950; ++q) {
        const int j = primary[static_cast<std::size_t>(q)];
        const int nodes = (k * 40 + q) % 6 == 0 ? 10 : 9;
        grow_axis(s, rng, j, side_dir(rng, d), nodes, 0.07, s.node(j).radius * 0.6, nullptr);
      }
    }
    return s;
  }();
  return tree;
}

// CPU time of the whole process (all threads), milliseconds: on a shared machine this is a
// steadier measure of the work than wall time.
double process_cpu_ms() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return (u.ru_utime.tv_sec + u.ru_stime.tv_sec) * 1e3 + (u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-3;
}

void set_counters(benchmark::State& state, const treerecon::Mesh& m) {
  const Skeleton& s = grown_tree();
  state.counters["nodes"] = static_cast<double>(s.size());
  state.counters["axes"] = static_cast<double>(s.axes().size());
  state.counters["triangles"] = static_cast<double>(m.triangle_count());
  state.counters["tri_per_s"] = benchmark::Counter(static_cast<double>(m.triangle_count()) * state.iterations(),
                                                   benchmark::Counter::kIsRate);
}

void BM_MeshSkeleton(benchmark::State& state) {
  const Skeleton& s = grown_tree();
  treerecon::TubeOptions o;
  o.parallel = state.range(0) != 0;
  treerecon::bark_texture_png();  // one-time texture build is not part of meshing
  treerecon::Mesh m;
  const double cpu0 = process_cpu_ms();
  for (auto _ : state) {
    m = treerecon::mesh_skeleton(s, o);
    benchmark::DoNotOptimize(m.positions.data());
  }
  state.counters["cpu_ms_all_threads"] = (process_cpu_ms() - cpu0) / static_cast<double>(state.iterations());
  set_counters(state, m);
}
BENCHMARK(BM_MeshSkeleton)->Arg(1)->Arg(0)->ArgName("parallel")->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_MeshSkeletonLods(benchmark::State& state) {
  const Skeleton& s = grown_tree();
  treerecon::TubeOptions o;
  treerecon::bark_texture_png();
  treerecon::LodResult l;
  const double cpu0 = process_cpu_ms();
  for (auto _ : state) {
    l = treerecon::mesh_skeleton_lods(s, o);
    benchmark::DoNotOptimize(l.meshes.data());
  }
  state.counters["cpu_ms_all_threads"] = (process_cpu_ms() - cpu0) / static_cast<double>(state.iterations());
  set_counters(state, l.meshes[0]);
  state.counters["lod1_triangles"] = static_cast<double>(l.triangles[1]);
  state.counters["lod2_triangles"] = static_cast<double>(l.triangles[2]);
  state.counters["lod1_ratio"] = l.ratios[1];
  state.counters["lod2_ratio"] = l.ratios[2];
}
BENCHMARK(BM_MeshSkeletonLods)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

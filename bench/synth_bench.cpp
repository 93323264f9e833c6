// Simulated-scan speed: rays cast against a grown tree (target: 1 million rays in under 1 s on
// 2 cores), and one whole synthetic tree (growth, meshing, 4 scans, mask, photo).
#include <benchmark/benchmark.h>

#include <ctime>
#include <filesystem>

#include "treerecon/synth/dataset.h"

namespace {

using namespace treerecon;

double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

const synth::SynthTree& tree(bool leaves) {
  static const synth::SynthTree bare = [] {
    synth::TreeSpec s;
    s.species = "oak";
    s.seed = 1;
    s.height = 6.0;
    s.max_cycles = 16;
    return synth::make_tree(s);
  }();
  static const synth::SynthTree leafy = [] {
    synth::TreeSpec s;
    s.species = "oak";
    s.seed = 1;
    s.height = 6.0;
    s.max_cycles = 16;
    s.leaves = true;
    return synth::make_tree(s);
  }();
  return leaves ? leafy : bare;
}

Aabb3d bounds(const std::vector<Mesh>& meshes) {
  Aabb3d b;
  for (const auto& m : meshes) {
    for (const auto& p : m.positions) b.extend(p.cast<double>());
  }
  return b;
}

// A 1000 x 1000 scan (one million rays) from the front, noise and all.
void BM_MillionRaysScan(benchmark::State& state) {
  const bool leaves = state.range(0) != 0;
  const auto meshes = tree(leaves).meshes();
  synth::RayCaster rc;
  rc.add_meshes(meshes);
  rc.add_ground(0, 12);
  rc.commit();
  const Aabb3d box = bounds(meshes);
  const auto views = synth::ring_views(box, 1, synth::tls_noise());
  std::size_t points = 0;
  const double cpu0 = process_cpu_seconds();
  for (auto _ : state) {
    const auto s = synth::simulate_scan(rc, views[0], box, synth::tls_noise(), 1000, 1000, 1);
    points = s.cloud.size();
    benchmark::DoNotOptimize(points);
  }
  state.counters["process_cpu_s_per_iter"] = (process_cpu_seconds() - cpu0) / static_cast<double>(state.iterations());
  state.counters["rays_per_s"] = benchmark::Counter(1e6 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["points"] = static_cast<double>(points);
  state.counters["triangles"] = static_cast<double>(rc.triangle_count());
}
BENCHMARK(BM_MillionRaysScan)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);

// One default tree folder end to end (what `synth` does per tree).
void BM_OneTree(benchmark::State& state) {
  const auto dir = std::filesystem::temp_directory_path() / "treerecon-synth-bench";
  std::uint64_t seed = 1;
  for (auto _ : state) {
    synth::TreeSpec s;
    s.species = "oak";
    s.seed = seed;
    const auto t = synth::make_tree(s);
    synth::write_tree_folder(dir.string(), t, synth::SensorSetup{}, seed);
  }
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_OneTree)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);

}  // namespace

// Growth benchmarks (issue #4 targets): growth to 20,000 internodes in < 0.5 s, foliage, the
// crown-fill metric and the CPU preview. Stand-in volume: the ellipsoidal crown on a trunk zone
// of tests/growth/growth_test_util.h (10 m tall, crown 8 m wide), same GrowthVolume interface
// the sdf module's volume is adapted to.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <numbers>

#include "../tests/growth/growth_test_util.h"
#include "treerecon/growth/foliage.h"
#include "treerecon/growth/growth.h"
#include "treerecon/growth/preview.h"

namespace treerecon {
namespace {

// Oak with shorter internodes and a denser crown: about 20,000 internodes in the 10 m volume.
GrowthParameters oak_20k() {
  GrowthParameters p = load_species("oak");
  p.internode_length = 0.2;
  p.crowding = 8;
  p.max_internodes = 20000;
  return p;
}

// Six-sided prisms per internode: a stand-in for the tube mesher in the preview benchmark.
Mesh prisms(const Skeleton& s) {
  Mesh m;
  m.up = UpAxis::Y;
  m.materials.push_back(Material{.name = "bark", .base_color = {0.25f, 0.17f, 0.1f, 1}});
  for (const auto& n : s.nodes()) {
    if (n.parent < 0) continue;
    const Eigen::Vector3d a = s.node(n.parent).position, b = n.position, d = (b - a).normalized();
    const Eigen::Vector3d u =
        d.cross(std::abs(d.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d w = d.cross(u);
    const auto base = static_cast<std::uint32_t>(m.positions.size());
    for (int k = 0; k < 6; ++k) {
      const double t = k * std::numbers::pi / 3;
      const Eigen::Vector3d o = (std::cos(t) * u + std::sin(t) * w) * n.radius;
      m.positions.push_back((a + o).cast<float>());
      m.positions.push_back((b + o).cast<float>());
    }
    for (std::uint32_t k = 0; k < 6; ++k) {
      const std::uint32_t i0 = base + 2 * k, i1 = base + 2 * ((k + 1) % 6);
      m.indices.insert(m.indices.end(), {i0, i1, i0 + 1, i1, i1 + 1, i0 + 1});
    }
  }
  m.compute_normals();
  return m;
}

void BM_Grow20kInternodes(benchmark::State& state) {
  const GrowthVolume vol = test::ellipsoid_volume();
  const GrowthParameters p = oak_20k();
  int internodes = 0, cycles = 0;
  for (auto _ : state) {
    const GrowthResult g = grow_skeleton(vol, p, 1);
    internodes = g.stats.internodes;
    cycles = g.stats.cycles;
    benchmark::DoNotOptimize(g.skeleton.size());
  }
  state.counters["internodes"] = internodes;
  state.counters["cycles"] = cycles;
}
BENCHMARK(BM_Grow20kInternodes)->Unit(benchmark::kMillisecond);

void BM_GrowPreset(benchmark::State& state, const char* species) {
  const GrowthVolume vol = test::ellipsoid_volume();
  const GrowthParameters p = load_species(species);
  int internodes = 0;
  for (auto _ : state) {
    const GrowthResult g = grow_skeleton(vol, p, 1);
    internodes = g.stats.internodes;
    benchmark::DoNotOptimize(g.skeleton.size());
  }
  state.counters["internodes"] = internodes;
}
BENCHMARK_CAPTURE(BM_GrowPreset, oak, "oak")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_GrowPreset, pine, "pine")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_GrowPreset, willow, "willow")->Unit(benchmark::kMillisecond);

void BM_FoliageSummer20k(benchmark::State& state) {
  const GrowthVolume vol = test::ellipsoid_volume();
  const GrowthParameters p = oak_20k();
  const Skeleton s = grow_skeleton(vol, p, 1).skeleton;
  const FoliageOptions fo = foliage_options(p, vol.height);
  std::size_t cards = 0;
  for (auto _ : state) {
    Rng rng(1);
    const Mesh m = make_foliage(s, fo, Season::Summer, rng);
    cards = m.triangle_count() / 2;
    benchmark::DoNotOptimize(m.positions.data());
  }
  state.counters["leaf_cards"] = static_cast<double>(cards);
}
BENCHMARK(BM_FoliageSummer20k)->Unit(benchmark::kMillisecond);

// The whole growth stage of `treerecon image` for the oak preset: growth, leaves, crown fill.
void BM_GrowTreeOakSummer(benchmark::State& state) {
  const GrowthVolume vol = test::ellipsoid_volume();
  const GrowthParameters p = load_species("oak");
  const FoliageOptions fo = foliage_options(p, vol.height);
  GrownTree t;
  for (auto _ : state) {
    t = grow_tree(vol, p, fo, Season::Summer, 1);
    benchmark::DoNotOptimize(t.leaf_cards);
  }
  state.counters["internodes"] = t.stats.internodes;
  state.counters["leaf_cards"] = t.leaf_cards;
  state.counters["silhouette_iou"] = t.fill.iou;
  state.counters["covered_fraction"] = t.fill.covered_fraction;
}
BENCHMARK(BM_GrowTreeOakSummer)->Unit(benchmark::kMillisecond);

// The preset check: summer crown fill (front IoU against the volume) for one preset over seeds
// 1-12 in two volumes, the 10 m ellipsoid and a narrow 5 m one (1.5 m crown radius).
void BM_PresetFill(benchmark::State& state, const char* species) {
  const GrowthVolume volumes[] = {test::ellipsoid_volume(), test::ellipsoid_volume(5.0, 1.5, 1.5, 1.5, 0.12)};
  const GrowthParameters p = load_species(species);
  double lo = 1, hi = 0, sum = 0, seed1 = 0;
  int runs = 0;
  for (auto _ : state) {
    lo = 1, hi = 0, sum = 0, runs = 0;
    for (const GrowthVolume& vol : volumes) {
      for (std::uint64_t seed = 1; seed <= 12; ++seed) {
        const GrownTree t = grow_tree(vol, p, foliage_options(p, vol.height), Season::Summer, seed);
        lo = std::min(lo, t.fill.iou);
        hi = std::max(hi, t.fill.iou);
        sum += t.fill.iou;
        if (runs == 0) seed1 = t.fill.iou;
        ++runs;
      }
    }
  }
  state.counters["iou_seed1"] = seed1;
  state.counters["iou_min"] = lo;
  state.counters["iou_mean"] = sum / runs;
  state.counters["iou_max"] = hi;
}
BENCHMARK_CAPTURE(BM_PresetFill, acacia, "acacia")->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_PresetFill, apple, "apple")->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_PresetFill, birch, "birch")->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_PresetFill, maple, "maple")->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_PresetFill, oak, "oak")->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_PresetFill, pine, "pine")->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_PresetFill, willow, "willow")->Unit(benchmark::kMillisecond)->Iterations(1);

void BM_CrownFill(benchmark::State& state) {
  const GrowthVolume vol = test::ellipsoid_volume();
  const GrowthParameters p = load_species("oak");
  const GrownTree t = grow_tree(vol, p, foliage_options(p, vol.height), Season::Summer, 1);
  for (auto _ : state) {
    const CrownFill f = crown_fill(vol, t.skeleton, t.foliage);
    benchmark::DoNotOptimize(f.iou);
  }
}
BENCHMARK(BM_CrownFill)->Unit(benchmark::kMillisecond);

void BM_Preview512(benchmark::State& state) {
  const GrowthVolume vol = test::ellipsoid_volume();
  const GrowthParameters p = load_species("oak");
  const GrownTree t = grow_tree(vol, p, foliage_options(p, vol.height), Season::Summer, 1);
  Mesh m = prisms(t.skeleton);
  m.append(t.foliage);
  std::size_t bytes = 0;
  for (auto _ : state) {
    const auto png = render_preview_png(m, {.view_size = 512});
    bytes = png.size();
    benchmark::DoNotOptimize(png.data());
  }
  state.counters["triangles"] = static_cast<double>(m.triangle_count());
  state.counters["png_bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_Preview512)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace treerecon

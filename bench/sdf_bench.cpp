// Volume benchmarks (bench/results/volume.md): SDF evaluations per second for a 100-cylinder
// volume on 2 threads, sphere-traced rays per second at 512 x 512, photo -> VOLUME.json.
#include <benchmark/benchmark.h>

#include <ctime>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "treerecon/core/random.h"
#include "treerecon/image/mask.h"
#include "treerecon/sdf/render.h"
#include "treerecon/sdf/volume.h"

namespace {
using namespace treerecon;

// 100 cylinders, 10 m: trunk, then an uneven crown (left and right radii differ).
Volume hundred_cylinders(double asymmetry = 0.1) {
  std::vector<VolumePrimitive> p;
  Rng rng(7);
  for (int i = 0; i < 100; ++i) {
    const double u = i / 100.0, crown = u < 0.3 ? 0.0 : std::sin(M_PI * (u - 0.3) / 0.7);
    p.push_back({0.1 * i, 0.1 * (i + 1), 0.25 + 3.5 * crown * rng.uniform(0.85, 1.15), 0.25 + 3.0 * crown * rng.uniform(0.85, 1.15)});
  }
  return Volume(std::move(p), PrimitiveKind::Cylinder, 0.05, {1, asymmetry});
}

std::vector<Eigen::Vector3d> bench_points(const Volume& v) {
  const Aabb3d b = v.bounds();
  const Eigen::Vector3d lo = b.min() - 0.1 * b.sizes(), hi = b.max() + 0.1 * b.sizes();
  Rng rng(3);
  std::vector<Eigen::Vector3d> pts(1 << 20);
  for (auto& q : pts) q = Eigen::Vector3d(rng.uniform(lo.x(), hi.x()), rng.uniform(lo.y(), hi.y()), rng.uniform(lo.z(), hi.z()));
  return pts;
}

// Rates per wall second (counter *_per_s) and per process-CPU second (*_per_cpu_s: what the
// code costs; on a shared machine the wall rate depends on the load).
void set_rates(benchmark::State& state, const char* name, double items, double cpu_seconds) {
  state.counters[std::string(name) + "_per_s"] = benchmark::Counter(items, benchmark::Counter::kIsRate);
  state.counters[std::string(name) + "_per_cpu_s"] = items / std::max(cpu_seconds, 1e-9);
}

// Arg 0: threads; arg 1: 0 = Volume::distance (candidate grid), 1 = distance_reference (the
// height-ordered scan, the code before the grid); arg 2: disturbance amplitude x 100.
void BM_SdfEval(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  const Volume v = hundred_cylinders(static_cast<double>(state.range(2)) / 100.0);
  const auto pts = bench_points(v);
  std::vector<double> out(pts.size());
  const bool reference = state.range(1) != 0;
  const std::clock_t c0 = std::clock();
  for (auto _ : state) {
    if (reference) {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pts.size(), 4096), [&](const auto& r) {
        for (std::size_t i = r.begin(); i < r.end(); ++i) out[i] = v.distance_reference(pts[i]);
      });
    } else {
      v.distance(pts, out);
    }
    benchmark::DoNotOptimize(out.data());
  }
  set_rates(state, "evals", static_cast<double>(pts.size()) * static_cast<double>(state.iterations()),
            static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
  state.counters["candidates_per_cell"] = v.grid_mean_candidates();
}
BENCHMARK(BM_SdfEval)
    ->ArgNames({"threads", "reference", "asym_pct"})
    ->Args({1, 0, 10})->Args({2, 0, 10})->Args({1, 1, 10})->Args({2, 1, 10})->Args({2, 0, 0})->Args({2, 1, 0})
    ->UseRealTime()->Unit(benchmark::kMillisecond);

// Building the volume (the candidate grid) from its 100 primitives.
void BM_VolumeBuild(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, 2);
  for (auto _ : state) benchmark::DoNotOptimize(hundred_cylinders(0.1).grid_cells());
}
BENCHMARK(BM_VolumeBuild)->UseRealTime()->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);

// Arg 0: shading on; arg 1: disturbance amplitude x 100 (the CLI's default volume has none).
void BM_SphereTrace(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, 2);
  const Volume v = hundred_cylinders(static_cast<double>(state.range(1)) / 100.0);
  RenderOptions ro;
  ro.width = ro.height = 512;
  ro.shade = state.range(0) != 0;
  std::size_t rays = 0, steps = 0;
  const std::clock_t c0 = std::clock();
  for (auto _ : state) {
    RenderStats st;
    benchmark::DoNotOptimize(render_volume(v, ro, &st));
    rays += st.rays;
    steps += st.steps;
  }
  set_rates(state, "rays", static_cast<double>(rays), static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
  state.counters["steps_per_ray"] = static_cast<double>(steps) / static_cast<double>(rays);
}
BENCHMARK(BM_SphereTrace)
    ->ArgNames({"shade", "asym_pct"})
    ->Args({0, 0})->Args({1, 0})->Args({0, 10})->Args({1, 10})
    ->UseRealTime()->Unit(benchmark::kMillisecond);

// Each shared photo resized to 1024 x 1024, through the whole pipeline to a saved VOLUME.json.
const char* const kPhotos[] = {"oak_field_0.jpg", "oak_sky_1.jpg", "tree_sunset_3.jpg", "tree_hill_5.jpg", "snow_tree.jpg"};
void BM_PhotoToVolume(benchmark::State& state) {
  const std::string src = std::string(TREERECON_SHARED_DATA) + "/photos/" + kPhotos[state.range(0)];
  state.SetLabel(kPhotos[state.range(0)]);
  if (!std::filesystem::exists(src)) {
    state.SkipWithError("shared photo absent");
    return;
  }
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, 2);
  cv::Mat img = cv::imread(src);
  cv::resize(img, img, cv::Size(1024, 1024), 0, 0, cv::INTER_CUBIC);
  const auto dir = std::filesystem::temp_directory_path();
  const std::string in = (dir / "treerecon_bench_1024.jpg").string(), out = (dir / "treerecon_bench_volume.json").string();
  cv::imwrite(in, img);
  for (auto _ : state) {
    const MaskResult r = extract_mask(in);
    const Volume v = build_volume(r.mask, VolumeOptions{}, in);
    save_volume(out, v);
  }
}
BENCHMARK(BM_PhotoToVolume)->DenseRange(0, 4)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

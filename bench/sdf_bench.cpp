// Volume benchmarks (bench/results/volume.md): SDF evaluations per second for a 100-cylinder
// volume on 2 threads, sphere-traced rays per second at 512 x 512, photo -> VOLUME.json.
#include <benchmark/benchmark.h>

#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <tbb/global_control.h>

#include "treerecon/core/random.h"
#include "treerecon/image/mask.h"
#include "treerecon/sdf/render.h"
#include "treerecon/sdf/volume.h"

namespace {
using namespace treerecon;

// 100 cylinders, 10 m: trunk, then an uneven crown (left and right radii differ).
Volume hundred_cylinders() {
  std::vector<VolumePrimitive> p;
  Rng rng(7);
  for (int i = 0; i < 100; ++i) {
    const double u = i / 100.0, crown = u < 0.3 ? 0.0 : std::sin(M_PI * (u - 0.3) / 0.7);
    p.push_back({0.1 * i, 0.1 * (i + 1), 0.25 + 3.5 * crown * rng.uniform(0.85, 1.15), 0.25 + 3.0 * crown * rng.uniform(0.85, 1.15)});
  }
  return Volume(std::move(p), PrimitiveKind::Cylinder, 0.05, {1, 0.1});
}

void BM_SdfEval(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  const Volume v = hundred_cylinders();
  const Aabb3d b = v.bounds();
  const Eigen::Vector3d lo = b.min() - 0.1 * b.sizes(), hi = b.max() + 0.1 * b.sizes();
  Rng rng(3);
  std::vector<Eigen::Vector3d> pts(1 << 20);
  for (auto& q : pts) q = Eigen::Vector3d(rng.uniform(lo.x(), hi.x()), rng.uniform(lo.y(), hi.y()), rng.uniform(lo.z(), hi.z()));
  std::vector<double> out;
  for (auto _ : state) {
    v.distance(pts, out);
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["evals_per_s"] = benchmark::Counter(static_cast<double>(pts.size()) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SdfEval)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_SphereTrace(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, 2);
  const Volume v = hundred_cylinders();
  RenderOptions ro;
  ro.width = ro.height = 512;
  ro.shade = state.range(0) != 0;
  std::size_t rays = 0, steps = 0;
  for (auto _ : state) {
    RenderStats st;
    benchmark::DoNotOptimize(render_volume(v, ro, &st));
    rays += st.rays;
    steps += st.steps;
  }
  state.counters["rays_per_s"] = benchmark::Counter(static_cast<double>(rays), benchmark::Counter::kIsRate);
  state.counters["steps_per_ray"] = static_cast<double>(steps) / static_cast<double>(rays);
}
BENCHMARK(BM_SphereTrace)->Arg(0)->Arg(1)->UseRealTime()->Unit(benchmark::kMillisecond);

// A shared photo resized to 1024 x 1024, through the whole pipeline to a saved VOLUME.json.
void BM_PhotoToVolume(benchmark::State& state) {
  const std::string src = std::string(TREERECON_SHARED_DATA) + "/photos/oak_field_0.jpg";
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
BENCHMARK(BM_PhotoToVolume)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

// Benchmarks of the cloud module (issue #5): SOR + voxel downsampling, scaling with the
// point count, ICP of two halves, k-NN query order. Results: bench/results/clean.md.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>

#include <tbb/parallel_for.h>

#include "treerecon/cloud/clean.h"
#include "treerecon/cloud/downsample.h"
#include "treerecon/cloud/filters.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/cloud/registration.h"
#include "treerecon/cloud/synthetic.h"
#include "treerecon/core/random.h"
#include "treerecon/io/point_cloud_io.h"

using namespace treerecon;

namespace {

// A tree-like scan: cylinders, leaf clumps, 2 mm noise, 0.5 % uniform outliers.
const PointCloud& tree_cloud(std::size_t n) {
  static std::map<std::size_t, PointCloud> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return it->second;
  SyntheticTreeOptions o;
  o.points = n - n / 200;
  o.branches = 24;
  o.trunk_height = 8.0;
  o.trunk_radius = 0.25;
  o.noise = 0.002;
  o.leaf_fraction = 0.3;
  PointCloud c = synthetic_tree(o);
  const Aabb3f box = c.bounds();
  Rng rng(9);
  while (c.size() < n) {
    Eigen::Vector3f q;
    for (int a = 0; a < 3; ++a) q[a] = static_cast<float>(rng.uniform(box.min()[a], box.max()[a]));
    c.positions().push_back(q);
  }
  return cache.emplace(n, std::move(c)).first->second;
}

// A real cloud duplicated with jitter (a third of its spacing) up to n points.
const PointCloud* real_cloud(std::size_t n) {
  static std::map<std::size_t, PointCloud> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return &it->second;
  const std::string path = std::string(TREERECON_SHARED_DATA) + "/clouds/pytlidar_tree2.las";
  if (!std::filesystem::exists(path)) return nullptr;
  const PointCloud src = read_point_cloud(path);
  KdTree t(src.positions());
  const double s = estimate_spacing(t);
  PointCloud c;
  c.set_origin(src.origin());
  Rng rng(3);
  while (c.size() < n) {
    const auto& p = src.positions()[c.size() % src.size()];
    const double j = c.size() < src.size() ? 0.0 : s / 3;
    c.positions().push_back(p + Eigen::Vector3d(rng.normal(0, j), rng.normal(0, j), rng.normal(0, j)).cast<float>());
  }
  return &cache.emplace(n, std::move(c)).first->second;
}

void sor_voxel(benchmark::State& state, const PointCloud& cloud) {
  std::size_t out = 0;
  double voxel = 0;
  for (auto _ : state) {
    KdTree tree(cloud.positions());
    const double spacing = estimate_spacing(tree);
    std::vector<bool> keep(cloud.size(), true);
    statistical_outlier_mask(tree, 16, 2.0, keep);
    PointCloud kept = cloud;
    kept.filter(keep);
    voxel = 2.0 * spacing;
    out = voxel_downsample(kept, voxel, VoxelMode::Average).size();
    benchmark::DoNotOptimize(out);
  }
  state.counters["points_out"] = static_cast<double>(out);
  state.counters["voxel_mm"] = voxel * 1000;
  state.counters["Mpoints/s"] = benchmark::Counter(static_cast<double>(cloud.size()) * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_SorVoxelSynthetic(benchmark::State& state) { sor_voxel(state, tree_cloud(static_cast<std::size_t>(state.range(0)))); }
BENCHMARK(BM_SorVoxelSynthetic)->Arg(10000)->Arg(100000)->Arg(800000)->Arg(1000000)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime();

void BM_SorVoxelRealDuplicated(benchmark::State& state) {
  const PointCloud* c = real_cloud(static_cast<std::size_t>(state.range(0)));
  if (!c) {
    state.SkipWithError("shared cloud absent");
    return;
  }
  sor_voxel(state, *c);
}
BENCHMARK(BM_SorVoxelRealDuplicated)->Arg(800000)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime();

// Stages one by one on 800 k points.
void BM_Stage(benchmark::State& state) {
  const PointCloud& cloud = tree_cloud(800000);
  KdTree tree(cloud.positions());
  const double spacing = estimate_spacing(tree);
  for (auto _ : state) {
    std::vector<bool> keep(cloud.size(), true);
    switch (state.range(0)) {
      case 0: {
        KdTree t(cloud.positions());
        benchmark::DoNotOptimize(t.size());
        break;
      }
      case 1: statistical_outlier_mask(tree, 16, 2.0, keep); break;
      case 2: radius_outlier_mask(tree, 4 * spacing, 4, keep); break;
      case 3: small_cluster_mask(cloud.positions(), 6 * spacing, 10, keep, 1e-4); break;
      case 4: benchmark::DoNotOptimize(voxel_downsample(cloud, 2 * spacing, VoxelMode::Average).size()); break;
      case 5: benchmark::DoNotOptimize(voxel_size_for_count(cloud, spacing, 150000)); break;
      default: break;
    }
  }
  static const char* names[] = {"index", "sor_k16", "radius_4s_min4", "clusters_grid_6s", "voxel_2s", "voxel_size_search"};
  state.SetLabel(names[state.range(0)]);
}
BENCHMARK(BM_Stage)->DenseRange(0, 5)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime();

// The whole `clean` pipeline with defaults (no I/O).
void BM_CleanDefaults(benchmark::State& state) {
  const PointCloud& cloud = tree_cloud(static_cast<std::size_t>(state.range(0)));
  std::size_t out = 0;
  for (auto _ : state) {
    Report report;
    PointCloud r = clean_point_cloud(CleanInput{cloud, "bench"}, std::nullopt, CleanOptions{}, Progress::silent(), report);
    out = r.size();
  }
  state.counters["points_out"] = static_cast<double>(out);
}
BENCHMARK(BM_CleanDefaults)->Arg(10000)->Arg(100000)->Arg(1000000)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime();

// ICP of two 100 k-point halves of one tree (5 deg yaw, 1 deg tilt, 10 cm shift).
void BM_Icp(benchmark::State& state) {
  SyntheticTreeOptions o;
  o.points = 125000;
  o.noise = 0.001;
  o.leaf_fraction = 0.2;
  o.sample_seed = 1;
  const PointCloud a = synthetic_tree(o);
  o.sample_seed = 2;
  const PointCloud b = synthetic_tree(o);
  PointCloud front, back;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(0.0873, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.01745, Eigen::Vector3d::UnitX())).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.1, 0, 0);
  for (const auto& p : a.positions()) {
    if (p.y() > -0.3f && front.size() < 100000) front.positions().push_back(p);
  }
  for (const auto& p : b.positions()) {
    if (p.y() < 0.3f && back.size() < 100000) back.positions().push_back((T * p.cast<double>()).cast<float>());
  }
  KdTree t(front.positions());
  IcpOptions io;
  io.spacing = estimate_spacing(t);
  IcpResult r;
  for (auto _ : state) r = register_icp(front, back, io);
  const Eigen::Isometry3d err = r.transform * T;
  state.counters["front"] = static_cast<double>(front.size());
  state.counters["back"] = static_cast<double>(back.size());
  state.counters["iterations"] = r.iterations;
  state.counters["rms_mm"] = r.rms * 1000;
  state.counters["overlap"] = r.overlap;
  state.counters["err_mm"] = err.translation().norm() * 1000;
  state.counters["err_deg"] = Eigen::AngleAxisd(err.linear()).angle() * 57.29578;
  state.counters["converged"] = r.converged;
}
BENCHMARK(BM_Icp)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime();

// All-points 16-NN: leaf order (for_each_knn) vs input order, on a shuffled cloud.
void BM_KnnOrder(benchmark::State& state) {
  PointCloud cloud = tree_cloud(800000);
  Rng rng(2);
  auto& p = cloud.positions();
  for (std::size_t i = p.size() - 1; i > 0; --i) std::swap(p[i], p[rng.below(i + 1)]);
  KdTree tree(p);
  std::vector<float> out(p.size());
  for (auto _ : state) {
    if (state.range(0) == 0) {
      tree.for_each_knn(16, [&](std::uint32_t i, const std::uint32_t*, const float* d, std::size_t) { out[i] = d[0]; });
    } else {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, p.size(), 2048), [&](const auto& r) {
        std::uint32_t idx[17];
        float d[17];
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
          tree.knn(p[i], 17, idx, d);
          out[i] = d[1];
        }
      });
    }
    benchmark::DoNotOptimize(out.data());
  }
  state.SetLabel(state.range(0) == 0 ? "leaf order" : "input order (shuffled)");
}
BENCHMARK(BM_KnnOrder)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime();

}  // namespace

// Point-cloud read/write throughput (MB/s of file bytes). Inputs are generated once into
// $TMPDIR/treerecon-io-bench/: a 2 M point binary PLY (x y z, normals, colours: 27 B/point),
// a 1 M line XYZ text file, a 2 M point LAS 1.2 format 3 file. Targets: PLY >= 200 MB/s,
// XYZ >= 50 MB/s.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>

#include <tbb/global_control.h>

#include "../tests/io/las_builder.h"
#include "io/laz_decoder.h"
#include "io/laz_encoder.h"
#include "treerecon/core/random.h"
#include "treerecon/io/point_cloud_io.h"

namespace {

namespace fs = std::filesystem;
using treerecon::PointCloud;

fs::path bench_dir() {
  const fs::path d = fs::temp_directory_path() / "treerecon-io-bench";
  fs::create_directories(d);
  return d;
}

PointCloud make_cloud(std::size_t n, bool attributes) {
  treerecon::Rng rng(42);
  PointCloud c;
  c.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    // A 20 m tall, 8 m wide crown, mm-ish values with full float mantissas.
    c.positions().emplace_back(static_cast<float>(rng.uniform(-4.0, 4.0)), static_cast<float>(rng.uniform(-4.0, 4.0)),
                               static_cast<float>(rng.uniform(0.0, 20.0)));
    if (attributes) {
      c.normals().push_back(Eigen::Vector3f(static_cast<float>(rng.uniform(-1.0, 1.0)), 0.5f, 0.5f).normalized());
      c.colors().push_back({static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8), 80});
    }
  }
  return c;
}

const std::string& ply_path() {
  static const std::string p = [] {
    const std::string path = (bench_dir() / "cloud_2m.ply").string();
    if (!fs::exists(path)) treerecon::write_point_cloud(path, make_cloud(2'000'000, true));
    return path;
  }();
  return p;
}

const std::string& xyz_path() {
  static const std::string p = [] {
    const std::string path = (bench_dir() / "cloud_1m.xyz").string();
    if (!fs::exists(path)) treerecon::write_point_cloud(path, make_cloud(1'000'000, false));
    return path;
  }();
  return p;
}

const std::string& las_path() {
  static const std::string p = [] {
    const std::string path = (bench_dir() / "cloud_2m.las").string();
    if (!fs::exists(path)) {
      const PointCloud c = make_cloud(2'000'000, false);
      std::vector<treerecon::test::LasPoint> pts(c.size());
      for (std::size_t i = 0; i < c.size(); ++i) {
        pts[i] = {512000.0 + c.positions()[i].x(), 5412000.0 + c.positions()[i].y(), 300.0 + c.positions()[i].z(),
                  static_cast<std::uint16_t>(i), static_cast<std::uint16_t>(i), 1000, 2000};
      }
      treerecon::test::LasSpec spec;
      spec.format = 3;
      spec.offset[0] = 512000;
      spec.offset[1] = 5412000;
      const auto bytes = treerecon::test::make_las(spec, pts);
      std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()),
                                                 static_cast<std::streamsize>(bytes.size()));
    }
    return path;
  }();
  return p;
}

void read_bench(benchmark::State& state, const std::string& path) {
  const auto bytes = static_cast<std::int64_t>(fs::file_size(path));
  std::size_t points = 0;
  for (auto _ : state) {
    const PointCloud c = treerecon::read_point_cloud(path);
    points = c.size();
    benchmark::DoNotOptimize(c.positions().data());
  }
  state.SetBytesProcessed(bytes * state.iterations());
  state.counters["points"] = static_cast<double>(points);
  state.counters["Mpoints/s"] =
      benchmark::Counter(static_cast<double>(points) * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_ReadPlyBinary(benchmark::State& state) { read_bench(state, ply_path()); }
void BM_ReadXyz(benchmark::State& state) { read_bench(state, xyz_path()); }
void BM_ReadLas(benchmark::State& state) { read_bench(state, las_path()); }

void BM_ReadSharedLas(benchmark::State& state) {
  const std::string path = std::string(TREERECON_SHARED_DATA) + "/clouds/pytlidar_tree2.las";
  if (!fs::exists(path)) {
    state.SkipWithError("shared data absent");
    return;
  }
  read_bench(state, path);
}

// LAZ decoding of the shared files: records only (read_las_records on the bytes in memory), so
// it compares with laz-perf's decode loop (bench/laz_vs_lazperf.sh). Arg 0: threads (0 = all).
const char* const kLazFiles[] = {"treels_spruce", "treels_pine", "treels_pine_plot", "lidr_forest_plot",
                                 "pytreedb_oak_als_leafon"};

void BM_DecodeLaz(benchmark::State& state) {
  const std::string name = kLazFiles[state.range(0)];
  const std::string path = std::string(TREERECON_SHARED_DATA) + "/laz/" + name + ".laz";
  if (!fs::exists(path)) {
    state.SkipWithError("shared data absent");
    return;
  }
  std::ifstream in(path, std::ios::binary);
  const std::vector<std::uint8_t> file{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const int threads = static_cast<int>(state.range(1));
  std::unique_ptr<tbb::global_control> limit;
  if (threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
  std::size_t points = 0;
  for (auto _ : state) {
    treerecon::io::LasHeader h;
    const auto records = treerecon::io::read_las_records(file.data(), file.size(), path, &h);
    points = h.count;
    benchmark::DoNotOptimize(records.data());
  }
  state.SetLabel(name + (threads > 0 ? " 1 thread" : " all threads"));
  state.counters["points"] = static_cast<double>(points);
  state.counters["Mpoints/s"] =
      benchmark::Counter(static_cast<double>(points) * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}

// cloud_2m.las (format 3) compressed by io::encode_laz: 40 chunks of 50,000 points.
const std::string& laz_path() {
  static const std::string p = [] {
    const std::string path = (bench_dir() / "cloud_2m.laz").string();
    if (!fs::exists(path)) {
      std::ifstream in(las_path(), std::ios::binary);
      const std::vector<std::uint8_t> las{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
      const auto laz = treerecon::io::encode_laz(las.data(), las.size(), las_path());
      std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(laz.data()), static_cast<std::streamsize>(laz.size()));
    }
    return path;
  }();
  return p;
}

void BM_DecodeLazSynthetic(benchmark::State& state) {
  std::ifstream in(laz_path(), std::ios::binary);
  const std::vector<std::uint8_t> file{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const int threads = static_cast<int>(state.range(0));
  std::unique_ptr<tbb::global_control> limit;
  if (threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
  for (auto _ : state) {
    const auto records = treerecon::io::read_las_records(file.data(), file.size(), laz_path());
    benchmark::DoNotOptimize(records.data());
  }
  state.SetLabel(threads > 0 ? "1 thread" : "all threads");
  state.counters["Mpoints/s"] = benchmark::Counter(2.0, benchmark::Counter::kIsIterationInvariantRate);
}

void write_bench(benchmark::State& state, const char* name, bool attributes, std::size_t n) {
  const PointCloud c = make_cloud(n, attributes);
  const std::string path = (bench_dir() / name).string();
  for (auto _ : state) treerecon::write_point_cloud(path, c);
  state.SetBytesProcessed(static_cast<std::int64_t>(fs::file_size(path)) * state.iterations());
}

void BM_WritePlyBinary(benchmark::State& state) { write_bench(state, "w.ply", true, 2'000'000); }
void BM_WriteXyz(benchmark::State& state) { write_bench(state, "w.xyz", false, 1'000'000); }

BENCHMARK(BM_ReadPlyBinary)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_ReadXyz)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_ReadLas)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_ReadSharedLas)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DecodeLaz)->ArgsProduct({{0, 1, 2, 3, 4}, {1, 0}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DecodeLazSynthetic)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_WritePlyBinary)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WriteXyz)->Unit(benchmark::kMillisecond);

}  // namespace

// Mesh writer throughput: a 1 M-triangle bark cylinder (500 segments x 1000 rings, 501 501
// vertices with normals, UVs and colours, georeferenced origin) written as .glb and .obj (+.mtl),
// and read back. Bytes/s counts the bytes of the main output file.
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>

#include "treerecon/core/mesh.h"
#include "treerecon/io/mesh_io.h"

namespace {

namespace fs = std::filesystem;
using treerecon::Mesh;

const Mesh& million_triangles() {
  static const Mesh mesh = [] {
    Mesh m;
    m.name = "tree_LOD0";
    m.origin = {512345.25, 5234567.5, 312.125};
    const int segments = 500, rings = 1000;
    for (int r = 0; r <= rings; ++r) {
      for (int s = 0; s <= segments; ++s) {
        const float a = 6.2831853f * static_cast<float>(s) / segments;
        const float z = 12.0f * static_cast<float>(r) / rings;
        const float radius = 0.3f * (1.0f - 0.7f * z / 12.0f);
        m.positions.emplace_back(radius * std::cos(a), radius * std::sin(a), z);
        m.normals.emplace_back(std::cos(a), std::sin(a), 0.0f);
        m.uvs.emplace_back(static_cast<float>(s) / segments, z / 1.9f);
        m.colors.push_back({static_cast<std::uint8_t>(s), 80, static_cast<std::uint8_t>(r), 255});
      }
    }
    const auto row = static_cast<std::uint32_t>(segments + 1);
    for (int r = 0; r < rings; ++r) {
      for (int s = 0; s < segments; ++s) {
        const auto i = static_cast<std::uint32_t>(r) * row + static_cast<std::uint32_t>(s);
        m.indices.insert(m.indices.end(), {i, i + 1, i + row, i + 1, i + row + 1, i + row});
      }
    }
    m.materials.push_back({.name = "bark", .base_color = {0.3f, 0.2f, 0.1f, 1.0f}});
    return m;
  }();
  return mesh;
}

std::string out_path(const char* name) {
  const fs::path dir = fs::temp_directory_path() / "treerecon-writers-bench";
  fs::create_directories(dir);
  return (dir / name).string();
}

void write_bench(benchmark::State& state, const char* name) {
  const Mesh& mesh = million_triangles();
  const std::string path = out_path(name);
  for (auto _ : state) treerecon::write_mesh(path, mesh);
  const auto bytes = static_cast<std::int64_t>(fs::file_size(path));
  state.SetBytesProcessed(state.iterations() * bytes);
  state.counters["file_MB"] = static_cast<double>(bytes) / 1e6;
  state.counters["triangles/s"] =
      benchmark::Counter(static_cast<double>(mesh.triangle_count()), benchmark::Counter::kIsIterationInvariantRate);
}

void read_bench(benchmark::State& state, const char* name) {
  const std::string path = out_path(name);
  treerecon::write_mesh(path, million_triangles());
  std::size_t triangles = 0;
  for (auto _ : state) {
    const auto meshes = treerecon::read_meshes(path);
    triangles = meshes.front().triangle_count();
    benchmark::DoNotOptimize(triangles);
  }
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(fs::file_size(path)));
  state.counters["triangles/s"] =
      benchmark::Counter(static_cast<double>(triangles), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_WriteGlb(benchmark::State& state) { write_bench(state, "bench.glb"); }
void BM_WriteObj(benchmark::State& state) { write_bench(state, "bench.obj"); }
void BM_ReadGlb(benchmark::State& state) { read_bench(state, "bench_read.glb"); }
void BM_ReadObj(benchmark::State& state) { read_bench(state, "bench_read.obj"); }

BENCHMARK(BM_WriteGlb)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_WriteObj)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ReadGlb)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ReadObj)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

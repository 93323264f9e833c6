#include "debug_optimize.h"  // first: see there
#include "treerecon/cloud/downsample.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include "treerecon/core/error.h"

namespace treerecon {

namespace {
constexpr std::int64_t kAxisCells = std::int64_t{1} << 21;

struct VoxelGrid {
  Eigen::Vector3d base;  // cell coordinates are floor(p/size) - floor(min/size)
  std::array<std::int64_t, 3> lo{};
  double size = 1;
};

VoxelGrid make_grid(const PointCloud& cloud, double size) {
  if (!(size > 0) || !std::isfinite(size)) throw InputError("voxel", "voxel size must be positive");
  const Aabb3f box = cloud.bounds();
  VoxelGrid g;
  g.size = size;
  for (int a = 0; a < 3; ++a) {
    const auto lo = static_cast<std::int64_t>(std::floor(static_cast<double>(box.min()[a]) / size));
    const auto hi = static_cast<std::int64_t>(std::floor(static_cast<double>(box.max()[a]) / size));
    if (hi - lo >= kAxisCells) {
      throw InputError("voxel", "voxel size " + std::to_string(size) +
                                    " is too small for the cloud's extent (more than 2^21 cells per axis)");
    }
    g.lo[static_cast<std::size_t>(a)] = lo;
  }
  return g;
}

std::uint64_t voxel_key(const VoxelGrid& g, const Eigen::Vector3f& p) {
  std::uint64_t key = 0;
  for (int a = 2; a >= 0; --a) {
    const auto c = static_cast<std::int64_t>(std::floor(static_cast<double>(p[a]) / g.size)) - g.lo[static_cast<std::size_t>(a)];
    key = (key << 21) | static_cast<std::uint64_t>(std::clamp<std::int64_t>(c, 0, kAxisCells - 1));
  }
  return key;
}

Eigen::Vector3f cell_centre(const VoxelGrid& g, std::uint64_t key) {
  Eigen::Vector3f c;
  for (int a = 0; a < 3; ++a) {
    const auto cell = static_cast<std::int64_t>((key >> (21 * a)) & (kAxisCells - 1)) + g.lo[static_cast<std::size_t>(a)];
    c[a] = static_cast<float>((static_cast<double>(cell) + 0.5) * g.size);
  }
  return c;
}

struct KeyIndex {
  std::uint64_t key;
  std::uint32_t index;
  bool operator<(const KeyIndex& o) const { return key != o.key ? key < o.key : index < o.index; }
};
}  // namespace

std::size_t count_voxels(const PointCloud& cloud, double size) {
  if (cloud.empty()) return 0;
  const VoxelGrid g = make_grid(cloud, size);
  const auto& pts = cloud.positions();
  std::vector<std::uint64_t> keys(pts.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pts.size(), 8192), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) keys[i] = voxel_key(g, pts[i]);
  });
  tbb::parallel_sort(keys.begin(), keys.end());
  return static_cast<std::size_t>(std::unique(keys.begin(), keys.end()) - keys.begin());
}

double voxel_size_for_count(const PointCloud& cloud, double spacing, std::size_t target) {
  if (cloud.size() <= target || target == 0) return 0.0;
  // Surface sampling: count ~ area / size^2. Start from the spacing scaled by that law.
  double size = std::max(spacing, 1e-9) * std::sqrt(static_cast<double>(cloud.size()) / static_cast<double>(target));
  for (int step = 0; step < 2; ++step) {
    const std::size_t count = std::max<std::size_t>(1, count_voxels(cloud, size));
    size *= std::sqrt(static_cast<double>(count) / static_cast<double>(target));
  }
  return size;
}

PointCloud voxel_downsample(const PointCloud& cloud, double size, VoxelMode mode) {
  PointCloud out;
  out.set_origin(cloud.origin());
  out.set_up(cloud.up());
  if (cloud.empty()) return out;
  const VoxelGrid g = make_grid(cloud, size);
  const auto& pts = cloud.positions();
  const std::size_t n = pts.size();
  std::vector<KeyIndex> order(n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) order[i] = {voxel_key(g, pts[i]), static_cast<std::uint32_t>(i)};
  });
  // (key, index) is a total order: the parallel sort is deterministic.
  tbb::parallel_sort(order.begin(), order.end());
  std::vector<std::size_t> starts;
  for (std::size_t i = 0; i < n; ++i) {
    if (i == 0 || order[i].key != order[i - 1].key) starts.push_back(i);
  }
  const std::size_t m = starts.size();
  starts.push_back(n);
  const bool has_n = cloud.has_normals(), has_c = cloud.has_colors(), has_i = cloud.has_intensity();
  out.positions().resize(m);
  if (has_n) out.normals().resize(m);
  if (has_c) out.colors().resize(m);
  if (has_i) out.intensity().resize(m);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m, 1024), [&](const auto& r) {
    for (std::size_t c = r.begin(); c != r.end(); ++c) {
      const std::size_t b = starts[c], e = starts[c + 1];
      if (mode == VoxelMode::Closest) {
        const Eigen::Vector3f centre = cell_centre(g, order[b].key);
        std::uint32_t best = order[b].index;
        float best_d = (pts[best] - centre).squaredNorm();
        for (std::size_t j = b + 1; j < e; ++j) {
          const float d = (pts[order[j].index] - centre).squaredNorm();
          if (d < best_d) {  // ties keep the lowest index (sorted by index within a cell)
            best_d = d;
            best = order[j].index;
          }
        }
        out.positions()[c] = pts[best];
        if (has_n) out.normals()[c] = cloud.normals()[best];
        if (has_c) out.colors()[c] = cloud.colors()[best];
        if (has_i) out.intensity()[c] = cloud.intensity()[best];
        continue;
      }
      Eigen::Vector3d sum = Eigen::Vector3d::Zero(), nsum = Eigen::Vector3d::Zero();
      Eigen::Vector3d csum = Eigen::Vector3d::Zero();
      double isum = 0;
      for (std::size_t j = b; j < e; ++j) {
        const std::uint32_t i = order[j].index;
        sum += pts[i].cast<double>();
        if (has_n) nsum += cloud.normals()[i].cast<double>();
        if (has_c) csum += Eigen::Vector3d(cloud.colors()[i][0], cloud.colors()[i][1], cloud.colors()[i][2]);
        if (has_i) isum += cloud.intensity()[i];
      }
      const double cnt = static_cast<double>(e - b);
      out.positions()[c] = (sum / cnt).cast<float>();
      if (has_n) {
        const double len = nsum.norm();
        // Opposite normals cancel: keep the first point's rather than a zero vector.
        out.normals()[c] = len > 1e-12 ? (nsum / len).cast<float>() : cloud.normals()[order[b].index];
      }
      if (has_c) {
        for (int k = 0; k < 3; ++k) out.colors()[c][static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(std::lround(csum[k] / cnt));
      }
      if (has_i) out.intensity()[c] = static_cast<float>(isum / cnt);
    }
  });
  return out;
}

}  // namespace treerecon

#include "treerecon/sdf/meshing.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "treerecon/core/error.h"

namespace treerecon {

Mesh mesh_volume(const Volume& volume, int resolution) {
  if (resolution < 4 || resolution > 1024) throw InputError("mesh", "resolution must be in 4..1024");
  const Aabb3d b = volume.bounds();
  const double h = std::max(b.sizes().y(), 1e-9) / resolution;
  const Eigen::Vector3d org = b.min() - Eigen::Vector3d::Constant(2 * h);
  const Eigen::Vector3i cells = ((b.sizes().array() + 4 * h) / h).ceil().cast<int>();
  const int nx = cells.x() + 1, ny = cells.y() + 1, nz = cells.z() + 1;  // nodes
  const std::size_t total = static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny) * static_cast<std::size_t>(nz);
  if (total > 200'000'000ull) throw InputError("mesh", "mesh resolution too high for this volume");
  const auto node = [&](int i, int j, int k) -> Eigen::Vector3d { return org + h * Eigen::Vector3d(i, j, k); };
  const auto idx = [&](int i, int j, int k) {
    return (static_cast<std::size_t>(k) * static_cast<std::size_t>(ny) + static_cast<std::size_t>(j)) * static_cast<std::size_t>(nx) +
           static_cast<std::size_t>(i);
  };

  // Sparse narrow band: blocks of B^3 cells whose centre is farther from the surface than the
  // block's half diagonal hold no crossing and are not sampled (distance bound, Lipschitz 1).
  constexpr int B = 8;
  const int bx = (cells.x() + B - 1) / B, by = (cells.y() + B - 1) / B, bz = (cells.z() + B - 1) / B;
  std::vector<float> block_d(static_cast<std::size_t>(bx) * by * bz);
  std::vector<char> active(block_d.size());
  tbb::parallel_for(tbb::blocked_range<int>(0, bz), [&](const auto& r) {
    for (int k = r.begin(); k < r.end(); ++k)
      for (int j = 0; j < by; ++j)
        for (int i = 0; i < bx; ++i) {
          const Eigen::Vector3d c = org + h * B * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
          const double d = volume.distance(c);
          const std::size_t bi = (static_cast<std::size_t>(k) * by + j) * bx + i;
          block_d[bi] = static_cast<float>(d);
          active[bi] = std::abs(d) <= 0.5 * std::sqrt(3.0) * B * h + h;
        }
  });
  std::vector<float> f(total);
  tbb::parallel_for(tbb::blocked_range<int>(0, nz), [&](const auto& r) {
    for (int k = r.begin(); k < r.end(); ++k)
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          bool any = false;
          float sign_d = 1.0f;
          for (int dk = -1; dk <= 0 && !any; ++dk)
            for (int dj = -1; dj <= 0 && !any; ++dj)
              for (int di = -1; di <= 0 && !any; ++di) {
                const int ci = (i + di * 1) / B, cj = (j + dj * 1) / B, ck = (k + dk * 1) / B;
                if (i + di < 0 || j + dj < 0 || k + dk < 0 || ci >= bx || cj >= by || ck >= bz) continue;
                const std::size_t bi = (static_cast<std::size_t>(ck) * by + cj) * bx + ci;
                sign_d = block_d[bi];
                any = active[bi] != 0;
              }
          f[idx(i, j, k)] = any ? static_cast<float>(volume.distance(node(i, j, k))) : (sign_d < 0 ? -1e30f : 1e30f);
        }
  });

  // One vertex per cell with a sign change: the mean of its edge crossings, then one Newton
  // step onto the zero level.
  std::vector<std::int32_t> vid(static_cast<std::size_t>(cells.x()) * cells.y() * cells.z(), -1);
  const auto cidx = [&](int i, int j, int k) {
    return (static_cast<std::size_t>(k) * static_cast<std::size_t>(cells.y()) + static_cast<std::size_t>(j)) *
               static_cast<std::size_t>(cells.x()) + static_cast<std::size_t>(i);
  };
  static const int corner[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
  static const int edge[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3}, {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  Mesh m;
  m.name = "volume";
  m.up = UpAxis::Y;
  for (int k = 0; k < cells.z(); ++k)
    for (int j = 0; j < cells.y(); ++j)
      for (int i = 0; i < cells.x(); ++i) {
        float v[8];
        int inside = 0;
        for (int c = 0; c < 8; ++c) {
          v[c] = f[idx(i + corner[c][0], j + corner[c][1], k + corner[c][2])];
          inside += v[c] < 0 ? 1 : 0;
        }
        if (inside == 0 || inside == 8) continue;
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        int n = 0;
        for (const auto& e : edge) {
          const float a = v[e[0]], c = v[e[1]];
          if ((a < 0) == (c < 0)) continue;
          const double t = a / (a - c);
          const Eigen::Vector3d pa(corner[e[0]][0], corner[e[0]][1], corner[e[0]][2]);
          const Eigen::Vector3d pc(corner[e[1]][0], corner[e[1]][1], corner[e[1]][2]);
          sum += pa + t * (pc - pa);
          ++n;
        }
        vid[cidx(i, j, k)] = static_cast<std::int32_t>(m.positions.size());
        m.positions.push_back((node(i, j, k) + h * sum / n).cast<float>());
      }
  m.normals.resize(m.positions.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m.positions.size(), 256), [&](const auto& r) {
    for (std::size_t q = r.begin(); q < r.end(); ++q) {
      Eigen::Vector3d p = m.positions[q].cast<double>();
      const Eigen::Vector3d g = volume.gradient(p, 0.25 * h);
      const double g2 = g.squaredNorm();
      if (g2 > 1e-12) {
        const Eigen::Vector3d step = volume.distance(p) * g / g2;
        if (step.norm() < h) p -= step;  // stay inside the cell's neighbourhood
        m.positions[q] = p.cast<float>();
      }
      // The gradient before the (sub-voxel) step serves as the normal: one gradient per vertex.
      m.normals[q] = g2 > 1e-12 ? Eigen::Vector3f(g.normalized().cast<float>()) : Eigen::Vector3f(0, 1, 0);
    }
  });
  // One quad per grid edge with a sign change, between the four cells around it; wound so its
  // normal points from the inside node to the outside node.
  const auto quad = [&](std::size_t a, std::size_t b2, std::size_t c, std::size_t d, bool flip) {
    const std::int32_t q[4] = {vid[a], vid[b2], vid[c], vid[d]};
    if (q[0] < 0 || q[1] < 0 || q[2] < 0 || q[3] < 0) return;
    const auto u = [&](int x) { return static_cast<std::uint32_t>(q[x]); };
    if (!flip) m.indices.insert(m.indices.end(), {u(0), u(1), u(2), u(0), u(2), u(3)});
    else m.indices.insert(m.indices.end(), {u(0), u(2), u(1), u(0), u(3), u(2)});
  };
  for (int k = 1; k < cells.z(); ++k)
    for (int j = 1; j < cells.y(); ++j)
      for (int i = 0; i < cells.x(); ++i) {  // x edges
        const float a = f[idx(i, j, k)], c = f[idx(i + 1, j, k)];
        if ((a < 0) == (c < 0)) continue;
        quad(cidx(i, j - 1, k - 1), cidx(i, j, k - 1), cidx(i, j, k), cidx(i, j - 1, k), !(a < 0));
      }
  for (int k = 1; k < cells.z(); ++k)
    for (int j = 0; j < cells.y(); ++j)
      for (int i = 1; i < cells.x(); ++i) {  // y edges
        const float a = f[idx(i, j, k)], c = f[idx(i, j + 1, k)];
        if ((a < 0) == (c < 0)) continue;
        quad(cidx(i - 1, j, k - 1), cidx(i - 1, j, k), cidx(i, j, k), cidx(i, j, k - 1), !(a < 0));
      }
  for (int k = 0; k < cells.z(); ++k)
    for (int j = 1; j < cells.y(); ++j)
      for (int i = 1; i < cells.x(); ++i) {  // z edges
        const float a = f[idx(i, j, k)], c = f[idx(i, j, k + 1)];
        if ((a < 0) == (c < 0)) continue;
        quad(cidx(i - 1, j - 1, k), cidx(i, j - 1, k), cidx(i, j, k), cidx(i - 1, j, k), !(a < 0));
      }
  m.material_index("bark");
  m.validate("mesh");
  return m;
}

}  // namespace treerecon

#pragma once
// Synthetic meshes with known counts for the mesh writer tests and benchmark: a bark cylinder
// (segments x rings quads, seam vertices duplicated for UVs) plus leaf quads, with normals,
// UVs, vertex colours and two materials, "bark" (opaque) and "leaves" (alpha mask, textured).
#include <cmath>
#include <string>
#include <vector>

#include "treerecon/core/mesh.h"

namespace treerecon::test {

// A 4x4 RGBA PNG (checkerboard alpha), 114 bytes.
inline std::vector<std::uint8_t> tiny_png() {
  return {0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x48, 0x44, 0x52, 0x00,
          0x00, 0x00, 0x04, 0x00, 0x00, 0x00, 0x04, 0x08, 0x06, 0x00, 0x00, 0x00, 0xa9, 0xf1, 0x9e, 0x7e, 0x00,
          0x00, 0x00, 0x39, 0x49, 0x44, 0x41, 0x54, 0x78, 0xda, 0x15, 0xca, 0x31, 0x01, 0x00, 0x20, 0x0c, 0x04,
          0xb1, 0x57, 0xd2, 0xb9, 0x9a, 0x50, 0x82, 0x88, 0xce, 0x55, 0xd2, 0xf9, 0x45, 0x60, 0x08, 0x8e, 0x29,
          0x4b, 0x94, 0x3b, 0xee, 0xda, 0xa1, 0x42, 0xa3, 0xb2, 0x43, 0xab, 0xe3, 0x16, 0x1a, 0x95, 0xc3, 0x18,
          0x06, 0x7a, 0xfe, 0x38, 0x8c, 0xc3, 0x40, 0xe3, 0x03, 0x6d, 0xb5, 0x1b, 0x59, 0x74, 0x25, 0xdf, 0x1b,
          0x00, 0x00, 0x00, 0x00, 0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82};
}

inline Material bark_material() {
  Material m;
  m.name = "bark";
  m.base_color = {0.3f, 0.2f, 0.1f, 1.0f};
  m.metallic = 0.0f;
  m.roughness = 0.9f;
  return m;
}

inline Material leaves_material() {
  Material m;
  m.name = "leaves";
  m.base_color = {0.2f, 0.6f, 0.15f, 1.0f};
  m.roughness = 0.6f;
  m.double_sided = true;
  m.alpha = Material::Alpha::Mask;
  m.alpha_cutoff = 0.4f;
  m.base_color_png = tiny_png();
  return m;
}

// Bark: 2 * segments * rings triangles on (segments + 1) * (rings + 1) vertices, radius 0.2,
// height 3 along Z; leaves: `leaves` quads (4 vertices, 2 triangles each) at the top.
inline Mesh tree_mesh(const std::string& name, int segments, int rings, int leaves) {
  Mesh m;
  m.name = name;
  m.up = UpAxis::Z;
  const float pi = 3.14159265358979f;
  for (int r = 0; r <= rings; ++r) {
    for (int s = 0; s <= segments; ++s) {
      const float a = 2 * pi * static_cast<float>(s) / static_cast<float>(segments);
      const float z = 3.0f * static_cast<float>(r) / static_cast<float>(rings);
      m.positions.emplace_back(0.2f * std::cos(a), 0.2f * std::sin(a), z);
      m.normals.emplace_back(std::cos(a), std::sin(a), 0.0f);
      m.uvs.emplace_back(static_cast<float>(s) / static_cast<float>(segments), z / 1.2566f);
      m.colors.push_back({static_cast<std::uint8_t>(90 + s % 7), 60, static_cast<std::uint8_t>(30 + r % 5), 255});
    }
  }
  const auto row = static_cast<std::uint32_t>(segments + 1);
  for (int r = 0; r < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      const auto i = static_cast<std::uint32_t>(r) * row + static_cast<std::uint32_t>(s);
      m.indices.insert(m.indices.end(), {i, i + 1, i + row, i + 1, i + row + 1, i + row});
    }
  }
  const auto bark_indices = static_cast<std::uint32_t>(m.indices.size());
  for (int l = 0; l < leaves; ++l) {
    const auto base = static_cast<std::uint32_t>(m.positions.size());
    const float a = 2 * pi * static_cast<float>(l) / static_cast<float>(leaves);
    const Eigen::Vector3f c(0.6f * std::cos(a), 0.6f * std::sin(a), 2.8f);
    const Eigen::Vector3f u(-std::sin(a) * 0.1f, std::cos(a) * 0.1f, 0.0f), w(0, 0, 0.15f);
    const Eigen::Vector3f n = u.cross(w).normalized();
    for (int k = 0; k < 4; ++k) {
      const float su = (k == 1 || k == 2) ? 1.0f : -1.0f, sv = k >= 2 ? 1.0f : -1.0f;
      m.positions.push_back(c + su * u + sv * w);
      m.normals.push_back(n);
      m.uvs.emplace_back(su > 0 ? 1.0f : 0.0f, sv > 0 ? 0.0f : 1.0f);
      m.colors.push_back({255, 255, 255, 255});
    }
    m.indices.insert(m.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
  }
  m.materials = {bark_material(), leaves_material()};
  m.submeshes = {{0, 0, bark_indices}};
  if (leaves > 0) m.submeshes.push_back({1, bark_indices, static_cast<std::uint32_t>(m.indices.size()) - bark_indices});
  return m;
}

// Three levels of detail (~100 %, ~40 %, ~15 % of the triangles), georeferenced Z-up origin.
inline std::vector<Mesh> tree_lods() {
  std::vector<Mesh> lods{tree_mesh("tree_LOD0", 20, 30, 12), tree_mesh("tree_LOD1", 10, 24, 10),
                         tree_mesh("tree_LOD2", 6, 14, 6)};
  for (auto& m : lods) m.origin = {512345.25, 5234567.5, 312.125};
  return lods;
}

}  // namespace treerecon::test

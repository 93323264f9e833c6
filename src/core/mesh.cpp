#include "treerecon/core/mesh.h"

#include "treerecon/core/error.h"

namespace treerecon {

std::uint32_t Mesh::material_index(const std::string& material_name) {
  for (std::size_t i = 0; i < materials.size(); ++i) {
    if (materials[i].name == material_name) return static_cast<std::uint32_t>(i);
  }
  Material m;
  m.name = material_name;
  materials.push_back(m);
  return static_cast<std::uint32_t>(materials.size() - 1);
}

std::vector<Submesh> Mesh::groups() const {
  if (!submeshes.empty()) return submeshes;
  return {Submesh{0, 0, static_cast<std::uint32_t>(indices.size())}};
}

void Mesh::append(const Mesh& other) {
  const auto base = static_cast<std::uint32_t>(positions.size());
  const auto first = static_cast<std::uint32_t>(indices.size());
  const bool had_normals = !normals.empty() || positions.empty();
  const bool had_uvs = !uvs.empty() || positions.empty();
  const bool had_colors = !colors.empty() || positions.empty();
  const Eigen::Vector3f shift = (other.origin - origin).cast<float>();
  for (const auto& p : other.positions) positions.push_back(p + shift);
  auto extend = [&](auto& mine, const auto& theirs, bool had, auto fill) {
    if (!had && theirs.empty()) return;
    if (!had) mine.assign(base, fill);
    if (theirs.empty()) {
      mine.resize(positions.size(), fill);
    } else {
      mine.insert(mine.end(), theirs.begin(), theirs.end());
    }
  };
  extend(normals, other.normals, had_normals, Eigen::Vector3f(0, 0, 1));
  extend(uvs, other.uvs, had_uvs, Eigen::Vector2f(0, 0));
  extend(colors, other.colors, had_colors, Rgba8{255, 255, 255, 255});
  // A mesh without submeshes draws everything with material 0; make that explicit.
  if (submeshes.empty() && first > 0) submeshes.push_back({0, 0, first});
  if (materials.empty() && first > 0) materials.push_back(Material{.name = "default"});
  for (auto i : other.indices) indices.push_back(base + i);
  std::vector<Material> other_materials = other.materials;
  if (other_materials.empty()) other_materials.push_back(Material{.name = "default"});
  for (const auto& g : other.groups()) {
    const Material& m = other_materials.at(g.material);
    std::uint32_t mi = 0;
    bool found = false;
    for (std::size_t k = 0; k < materials.size(); ++k) {
      if (materials[k].name == m.name) {
        mi = static_cast<std::uint32_t>(k);
        found = true;
      }
    }
    if (!found) {
      materials.push_back(m);
      mi = static_cast<std::uint32_t>(materials.size() - 1);
    }
    submeshes.push_back({mi, first + g.first_index, g.index_count});
  }
}

Aabb3f Mesh::bounds() const {
  Aabb3f box;
  for (const auto& p : positions) box.extend(p);
  return box;
}

double Mesh::surface_area() const {
  double area = 0;
  for (std::size_t t = 0; t + 2 < indices.size(); t += 3) {
    const Eigen::Vector3d a = positions[indices[t]].cast<double>();
    const Eigen::Vector3d b = positions[indices[t + 1]].cast<double>();
    const Eigen::Vector3d c = positions[indices[t + 2]].cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

void Mesh::compute_normals() {
  normals.assign(positions.size(), Eigen::Vector3f::Zero());
  for (std::size_t t = 0; t + 2 < indices.size(); t += 3) {
    const auto i0 = indices[t], i1 = indices[t + 1], i2 = indices[t + 2];
    const Eigen::Vector3f n = (positions[i1] - positions[i0]).cross(positions[i2] - positions[i0]);
    normals[i0] += n;
    normals[i1] += n;
    normals[i2] += n;
  }
  for (auto& n : normals) {
    const float len = n.norm();
    n = len > 0 ? Eigen::Vector3f(n / len) : Eigen::Vector3f(0, 0, 1);
  }
}

void Mesh::validate(const std::string& source) const {
  const std::size_t n = positions.size();
  auto check_len = [&](std::size_t len, const char* what) {
    if (len != 0 && len != n) {
      throw InputError(source, std::string(what) + " count " + std::to_string(len) +
                                   " does not match the vertex count " + std::to_string(n));
    }
  };
  check_len(normals.size(), "normal");
  check_len(uvs.size(), "uv");
  check_len(colors.size(), "colour");
  if (indices.size() % 3 != 0) throw InputError(source, "index count is not a multiple of 3");
  for (std::size_t i = 0; i < n; ++i) {
    if (!positions[i].allFinite()) throw InputError(source, "vertex " + std::to_string(i) + " is not finite");
  }
  for (std::size_t i = 0; i < indices.size(); ++i) {
    if (indices[i] >= n) {
      throw InputError(source, "face " + std::to_string(i / 3) + " refers to vertex " +
                                   std::to_string(indices[i]) + " of " + std::to_string(n));
    }
  }
  for (const auto& s : submeshes) {
    if (static_cast<std::size_t>(s.first_index) + s.index_count > indices.size() ||
        (s.material >= materials.size() && !materials.empty())) {
      throw InputError(source, "a material range lies outside the mesh");
    }
  }
}

}  // namespace treerecon

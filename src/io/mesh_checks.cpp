#include "io/mesh_checks.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "io/number_text.h"
#include "treerecon/core/error.h"

namespace treerecon::io {

bool is_png(const std::vector<std::uint8_t>& bytes) {
  static constexpr std::array<std::uint8_t, 8> kSignature{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  return bytes.size() >= kSignature.size() && std::equal(kSignature.begin(), kSignature.end(), bytes.begin());
}

std::string mesh_label(std::span<const Mesh> meshes, std::size_t i) {
  if (!meshes[i].name.empty()) return "mesh '" + meshes[i].name + "': ";
  if (meshes.size() > 1) return "mesh " + std::to_string(i) + ": ";
  return "";
}

namespace {

void check_unit(const std::string& path, const std::string& who, const Material& m, const char* what, float v) {
  if (!(v >= 0.0f && v <= 1.0f)) {
    throw InputError(path, who + "material '" + m.name + "': " + what + " " + number_text(v) +
                               " is outside [0, 1]");
  }
}

}  // namespace

void check_meshes_for_writing(const std::string& path, std::span<const Mesh> meshes) {
  if (meshes.empty()) throw InputError(path, "no mesh to write");
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    const Mesh& mesh = meshes[i];
    const std::string who = mesh_label(meshes, i);
    try {
      mesh.validate(path);
    } catch (const InputError& e) {
      throw InputError(path, who + e.detail());
    }
    if (mesh.indices.empty()) throw InputError(path, who + "no triangles to write");
    if (!mesh.origin.allFinite()) throw InputError(path, who + "origin is not finite");
    for (std::size_t v = 0; v < mesh.normals.size(); ++v) {
      if (!mesh.normals[v].allFinite()) throw InputError(path, who + "normal " + std::to_string(v) + " is not finite");
    }
    for (std::size_t v = 0; v < mesh.uvs.size(); ++v) {
      if (!mesh.uvs[v].allFinite()) throw InputError(path, who + "uv " + std::to_string(v) + " is not finite");
    }
    for (const Material& m : mesh.materials) {
      for (float c : m.base_color) check_unit(path, who, m, "base colour component", c);
      check_unit(path, who, m, "metallic", m.metallic);
      check_unit(path, who, m, "roughness", m.roughness);
      if (!(m.alpha_cutoff >= 0.0f && std::isfinite(m.alpha_cutoff))) {
        throw InputError(path, who + "material '" + m.name + "': alpha cutoff " + number_text(m.alpha_cutoff) +
                                   " must be a finite number >= 0");
      }
      if (!m.base_color_png.empty() && !is_png(m.base_color_png)) {
        throw InputError(path, who + "material '" + m.name + "': the base colour texture is not a PNG image");
      }
    }
    const std::size_t material_count = mesh.materials.empty() ? 1 : mesh.materials.size();
    for (const Submesh& s : mesh.groups()) {
      if (s.index_count % 3 != 0) {
        throw InputError(path, who + "a triangle range holds " + std::to_string(s.index_count) +
                                   " indices, not a multiple of 3");
      }
      if (s.material >= material_count) {
        throw InputError(path, who + "a triangle range uses material " + std::to_string(s.material) + " of " +
                                   std::to_string(material_count));
      }
    }
  }
}

}  // namespace treerecon::io

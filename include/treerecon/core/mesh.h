#pragma once
// A triangle mesh with per-vertex normals, UVs and optional colours, and index ranges per
// material (bark, leaves). Positions are float relative to a double-precision origin.
#include <string>
#include <vector>

#include "treerecon/core/types.h"

namespace treerecon {

struct Material {
  enum class Alpha : std::uint8_t { Opaque, Mask, Blend };
  std::string name;                                // "bark", "leaves", ...
  std::array<float, 4> base_color{1, 1, 1, 1};     // linear RGBA
  float metallic = 0.0f;
  float roughness = 0.9f;
  bool double_sided = false;
  Alpha alpha = Alpha::Opaque;
  float alpha_cutoff = 0.5f;
  std::vector<std::uint8_t> base_color_png;        // optional texture, PNG bytes (embedded in .glb)
};

// A range of triangles drawn with one material: indices [first_index, first_index + index_count).
struct Submesh {
  std::uint32_t material = 0;
  std::uint32_t first_index = 0;
  std::uint32_t index_count = 0;
};

class Mesh {
 public:
  std::string name;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  UpAxis up = UpAxis::Z;
  std::vector<Eigen::Vector3f> positions;
  std::vector<Eigen::Vector3f> normals;  // empty or one per vertex
  std::vector<Eigen::Vector2f> uvs;      // empty or one per vertex; glTF convention: v = 0 at the
                                         // top of the image (OBJ and PLY writers store 1 - v)
  std::vector<Rgba8> colors;             // empty or one per vertex
  std::vector<std::uint32_t> indices;    // triangles, 3 per face
  std::vector<Submesh> submeshes;        // empty means one submesh of material 0 over all
  std::vector<Material> materials;

  std::size_t vertex_count() const noexcept { return positions.size(); }
  std::size_t triangle_count() const noexcept { return indices.size() / 3; }

  // Index of the material with this name, adding a default one if absent.
  std::uint32_t material_index(const std::string& material_name);

  // Appends `other` (same origin assumed after shifting), merging materials by name.
  void append(const Mesh& other);

  // Submeshes, or one covering every index when none were set.
  std::vector<Submesh> groups() const;

  Aabb3f bounds() const;
  double surface_area() const;

  // Recomputes smooth area-weighted vertex normals.
  void compute_normals();

  // Throws InputError (naming `source`) on attribute length mismatches, indices out of
  // range, non-finite values or submeshes outside the index list.
  void validate(const std::string& source) const;
};

}  // namespace treerecon

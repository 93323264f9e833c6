// glTF 2.0 binary writer (tinygltf). Layout, per the glTF 2.0 specification:
//   one buffer (the GLB BIN chunk); per Mesh a POSITION (with min/max), NORMAL, TEXCOORD_0 and
//   COLOR_0 bufferView + accessor shared by its primitives, and one index accessor per
//   material range (uint16 when every index fits, else uint32); one glTF material per distinct
//   Material (LODs share them), textures embedded as image/png bufferViews.
//   Nodes: a root named after the file carrying the frame change (Z-up -> Y-up: -90 deg about
//   X) and the double-precision origin, with one child node per Mesh.
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>

#include <tiny_gltf.h>

#include "io/formats.h"
#include "io/mesh_checks.h"
#include "io/number_text.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon::io {

namespace {

bool same_material(const Material& a, const Material& b) {
  return a.name == b.name && a.base_color == b.base_color && a.metallic == b.metallic &&
         a.roughness == b.roughness && a.double_sided == b.double_sided && a.alpha == b.alpha &&
         (a.alpha != Material::Alpha::Mask || a.alpha_cutoff == b.alpha_cutoff) &&
         a.base_color_png == b.base_color_png;
}

class GlbBuilder {
 public:
  explicit GlbBuilder(tinygltf::Model& model) : model_(model) {
    model_.buffers.emplace_back();
  }

  // Appends bytes (4-byte aligned, as accessors of every component type require) as a new
  // bufferView; target 0 for non-vertex data such as images.
  int add_view(const void* bytes, std::size_t size, int target) {
    auto& data = model_.buffers[0].data;
    data.resize((data.size() + 3) & ~std::size_t{3}, 0);
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = data.size();
    view.byteLength = size;
    view.target = target;
    const auto* p = static_cast<const unsigned char*>(bytes);
    data.insert(data.end(), p, p + size);
    model_.bufferViews.push_back(std::move(view));
    return static_cast<int>(model_.bufferViews.size() - 1);
  }

  int add_accessor(int view, std::size_t byte_offset, int component_type, int type, std::size_t count,
                   bool normalized = false) {
    tinygltf::Accessor a;
    a.bufferView = view;
    a.byteOffset = byte_offset;
    a.componentType = component_type;
    a.type = type;
    a.count = count;
    a.normalized = normalized;
    model_.accessors.push_back(std::move(a));
    return static_cast<int>(model_.accessors.size() - 1);
  }

  int material(const Material& m) {
    for (std::size_t i = 0; i < materials_.size(); ++i) {
      if (same_material(materials_[i], m)) return static_cast<int>(i);
    }
    tinygltf::Material g;
    g.name = m.name;
    g.pbrMetallicRoughness.baseColorFactor = {tidy(m.base_color[0]), tidy(m.base_color[1]), tidy(m.base_color[2]),
                                              tidy(m.base_color[3])};
    g.pbrMetallicRoughness.metallicFactor = tidy(m.metallic);
    g.pbrMetallicRoughness.roughnessFactor = tidy(m.roughness);
    g.doubleSided = m.double_sided;
    switch (m.alpha) {
      case Material::Alpha::Opaque: g.alphaMode = "OPAQUE"; break;
      case Material::Alpha::Mask:
        g.alphaMode = "MASK";
        g.alphaCutoff = tidy(m.alpha_cutoff);
        break;
      case Material::Alpha::Blend: g.alphaMode = "BLEND"; break;
    }
    if (!m.base_color_png.empty()) g.pbrMetallicRoughness.baseColorTexture.index = texture(m.base_color_png, m.name);
    materials_.push_back(m);
    model_.materials.push_back(std::move(g));
    return static_cast<int>(model_.materials.size() - 1);
  }

 private:
  int texture(const std::vector<std::uint8_t>& png, const std::string& name) {
    for (std::size_t i = 0; i < textures_.size(); ++i) {
      if (textures_[i] == png) return static_cast<int>(i);
    }
    if (model_.samplers.empty()) {
      tinygltf::Sampler s;
      s.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
      s.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
      s.wrapS = TINYGLTF_TEXTURE_WRAP_REPEAT;
      s.wrapT = TINYGLTF_TEXTURE_WRAP_REPEAT;
      model_.samplers.push_back(s);
    }
    tinygltf::Image image;
    image.name = name;
    image.mimeType = "image/png";
    image.bufferView = add_view(png.data(), png.size(), 0);
    model_.images.push_back(std::move(image));
    tinygltf::Texture t;
    t.name = name;
    t.sampler = 0;
    t.source = static_cast<int>(model_.images.size() - 1);
    model_.textures.push_back(std::move(t));
    textures_.push_back(png);  // a copy: callers' materials may not outlive the builder
    return static_cast<int>(model_.textures.size() - 1);
  }

  tinygltf::Model& model_;
  std::vector<Material> materials_;
  std::vector<std::vector<std::uint8_t>> textures_;
};

int add_mesh(GlbBuilder& b, tinygltf::Model& model, const Mesh& mesh, const std::string& fallback_name) {
  const std::size_t n = mesh.vertex_count();
  tinygltf::Primitive proto;
  proto.mode = TINYGLTF_MODE_TRIANGLES;

  const int pos_view = b.add_view(mesh.positions.data(), n * sizeof(float) * 3, TINYGLTF_TARGET_ARRAY_BUFFER);
  const int pos = b.add_accessor(pos_view, 0, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n);
  const Aabb3f box = mesh.bounds();
  model.accessors[static_cast<std::size_t>(pos)].minValues = {box.min().x(), box.min().y(), box.min().z()};
  model.accessors[static_cast<std::size_t>(pos)].maxValues = {box.max().x(), box.max().y(), box.max().z()};
  proto.attributes["POSITION"] = pos;

  if (!mesh.normals.empty()) {
    // The spec requires unit normals; zero ones (isolated vertices) become +Z.
    std::vector<Eigen::Vector3f> unit(n);
    for (std::size_t i = 0; i < n; ++i) {
      const float len = mesh.normals[i].norm();
      unit[i] = len > 0 ? Eigen::Vector3f(mesh.normals[i] / len) : Eigen::Vector3f(0, 0, 1);
    }
    const int view = b.add_view(unit.data(), n * sizeof(float) * 3, TINYGLTF_TARGET_ARRAY_BUFFER);
    proto.attributes["NORMAL"] = b.add_accessor(view, 0, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n);
  }
  if (!mesh.uvs.empty()) {
    const int view = b.add_view(mesh.uvs.data(), n * sizeof(float) * 2, TINYGLTF_TARGET_ARRAY_BUFFER);
    proto.attributes["TEXCOORD_0"] = b.add_accessor(view, 0, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, n);
  }
  if (!mesh.colors.empty()) {
    const int view = b.add_view(mesh.colors.data(), n * 4, TINYGLTF_TARGET_ARRAY_BUFFER);
    proto.attributes["COLOR_0"] =
        b.add_accessor(view, 0, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_TYPE_VEC4, n, true);
  }

  // uint16 indices when they fit; 65535 is the primitive-restart value, which glTF forbids.
  const bool small = n <= 65535;
  int index_view = -1;
  if (small) {
    std::vector<std::uint16_t> narrow(mesh.indices.begin(), mesh.indices.end());
    index_view = b.add_view(narrow.data(), narrow.size() * 2, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  } else {
    index_view = b.add_view(mesh.indices.data(), mesh.indices.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  }
  const std::size_t index_size = small ? 2 : 4;

  tinygltf::Mesh gm;
  gm.name = mesh.name.empty() ? fallback_name : mesh.name;
  std::vector<Material> materials = mesh.materials;
  if (materials.empty()) materials.push_back(Material{.name = "default"});
  for (const Submesh& s : mesh.groups()) {
    if (s.index_count < 3) continue;  // an empty range has no glTF form (accessor count >= 1)
    tinygltf::Primitive p = proto;
    p.indices = b.add_accessor(index_view, s.first_index * index_size,
                               small ? TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT : TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT,
                               TINYGLTF_TYPE_SCALAR, s.index_count);
    p.material = b.material(materials.at(s.material));
    gm.primitives.push_back(std::move(p));
  }
  if (gm.primitives.empty()) throw InputError(fallback_name, "no material range holds a triangle");
  model.meshes.push_back(std::move(gm));
  return static_cast<int>(model.meshes.size() - 1);
}

}  // namespace

void write_glb_meshes(const std::string& path, const std::vector<Mesh>& meshes) { write_glb_span(path, meshes); }

void write_glb_span(const std::string& path, std::span<const Mesh> meshes) {
  check_meshes_for_writing(path, meshes);
  for (std::size_t i = 1; i < meshes.size(); ++i) {
    if (meshes[i].up != meshes[0].up) {
      throw InputError(path, mesh_label(meshes, i) + "up axis differs from the first mesh's; one file has one frame");
    }
  }
  const bool z_up = meshes[0].up == UpAxis::Z;
  const Eigen::Vector3d& origin = meshes[0].origin;

  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "treerecon " TREERECON_VERSION;
  GlbBuilder builder(model);
  {
    // One allocation for the BIN chunk: growing it view by view copies (and page-faults) a
    // 35 MB tree several times over.
    std::size_t bytes = 0;
    for (const Mesh& m : meshes) {
      bytes += m.vertex_count() * (12 + (m.normals.empty() ? 0 : 12) + (m.uvs.empty() ? 0 : 8) + (m.colors.empty() ? 0 : 4));
      bytes += m.indices.size() * 4 + 64;
      for (const Material& mat : m.materials) bytes += mat.base_color_png.size() + 4;
    }
    model.buffers[0].data.reserve(bytes);
  }

  tinygltf::Node root;
  root.name = std::filesystem::path(path).stem().string();
  if (z_up) {
    // -90 deg about X maps (x, y, z) to (x, z, -y): Z-up becomes glTF's Y-up.
    root.rotation = {-std::sqrt(0.5), 0.0, 0.0, std::sqrt(0.5)};
    if (!origin.isZero()) root.translation = {origin.x(), origin.z(), -origin.y()};
  } else if (!origin.isZero()) {
    root.translation = {origin.x(), origin.y(), origin.z()};
  }
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    tinygltf::Node child;
    const std::string fallback = "mesh" + std::to_string(i);
    try {
      child.mesh = add_mesh(builder, model, meshes[i], fallback);
    } catch (const InputError& e) {
      throw InputError(path, mesh_label(meshes, i) + e.detail());
    }
    child.name = meshes[i].name.empty() ? fallback : meshes[i].name;
    // Children live in the input frame (the root rotates), so their offsets are input-frame.
    const Eigen::Vector3d offset = meshes[i].origin - origin;
    if (!offset.isZero()) child.translation = {offset.x(), offset.y(), offset.z()};
    model.nodes.push_back(std::move(child));
    root.children.push_back(static_cast<int>(model.nodes.size() - 1));
  }
  model.nodes.push_back(std::move(root));
  tinygltf::Scene scene;
  scene.name = model.nodes.back().name;
  scene.nodes = {static_cast<int>(model.nodes.size() - 1)};
  model.scenes.push_back(std::move(scene));
  model.defaultScene = 0;
  if (model.buffers[0].data.size() > 0xFFFFFFF0u) throw InputError(path, "mesh data exceeds the 4 GiB GLB limit");

  tinygltf::TinyGLTF gltf;
  write_file_atomically(path, [&](std::ostream& out) {
    if (!gltf.WriteGltfSceneToStream(&model, out, false, true)) throw IoError(path, "tinygltf could not write the file");
  });
}

}  // namespace treerecon::io

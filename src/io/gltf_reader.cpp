// glTF 2.0 binary reader (tinygltf; bufferView ranges checked first), for `treerecon info` and round-trip tests. Returns one Mesh
// per glTF mesh in glTF coordinates (Y-up, node transforms not applied), materials by name.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>
#include <tiny_gltf.h>

#include "io/formats.h"
#include "io/mesh_checks.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon::io {

namespace {

// Keeps the encoded image bytes (PNG/JPEG) instead of decoding them.
bool keep_image_bytes(tinygltf::Image* image, const int, std::string*, std::string*, int, int,
                      const unsigned char* bytes, int size, void*) {
  image->image.assign(bytes, bytes + size);
  image->as_is = true;
  return true;
}

std::string first_line(const std::string& s) {
  std::string line = s.substr(0, s.find('\n'));
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
  return line.empty() ? "unknown error" : line;
}

int component_count(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    default: return 0;
  }
}

class AccessorReader {
 public:
  AccessorReader(const std::string& path, const tinygltf::Model& model) : path_(path), model_(model) {}

  // Components of accessor `index` as float (normalized integers mapped to [0, 1] / [-1, 1]).
  std::vector<float> floats(int index, int want_components, const std::string& what) const {
    const Span s = span(index, what);
    if (s.components != want_components) fail(what, "has " + std::to_string(s.components) + " components, expected " + std::to_string(want_components));
    std::vector<float> out(s.count * static_cast<std::size_t>(s.components));
    for (std::size_t i = 0; i < s.count; ++i) {
      const unsigned char* e = s.data + i * s.stride;
      for (int c = 0; c < s.components; ++c) {
        out[i * static_cast<std::size_t>(s.components) + static_cast<std::size_t>(c)] =
            component(e, c, s.accessor->componentType, s.accessor->normalized, what);
      }
    }
    return out;
  }

  std::vector<std::uint32_t> indices(int index, const std::string& what) const {
    const Span s = span(index, what);
    if (s.components != 1) fail(what, "is not a scalar accessor");
    std::vector<std::uint32_t> out(s.count);
    for (std::size_t i = 0; i < s.count; ++i) {
      const unsigned char* e = s.data + i * s.stride;
      switch (s.accessor->componentType) {
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: out[i] = e[0]; break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
          std::uint16_t v;
          std::memcpy(&v, e, 2);
          out[i] = v;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: std::memcpy(&out[i], e, 4); break;
        default: fail(what, "indices must be unsigned byte, short or int");
      }
    }
    return out;
  }

  std::size_t count(int index, const std::string& what) const { return span(index, what).count; }

  std::vector<std::uint8_t> view_bytes(int view_index, const std::string& what) const {
    if (view_index < 0 || static_cast<std::size_t>(view_index) >= model_.bufferViews.size()) fail(what, "names a missing bufferView");
    const auto& view = model_.bufferViews[static_cast<std::size_t>(view_index)];
    const auto* data = buffer_range(view, what);
    return {data, data + view.byteLength};
  }

 private:
  struct Span {
    const tinygltf::Accessor* accessor;
    const unsigned char* data;
    std::size_t count, stride;
    int components;
  };

  [[noreturn]] void fail(const std::string& what, const std::string& detail) const {
    throw InputError(path_, what + " " + detail);
  }

  const unsigned char* buffer_range(const tinygltf::BufferView& view, const std::string& what) const {
    if (view.buffer < 0 || static_cast<std::size_t>(view.buffer) >= model_.buffers.size()) fail(what, "names a missing buffer");
    const auto& buffer = model_.buffers[static_cast<std::size_t>(view.buffer)];
    if (view.byteOffset > buffer.data.size() || view.byteLength > buffer.data.size() - view.byteOffset) {
      fail(what, "reads past the end of its buffer");
    }
    return buffer.data.data() + view.byteOffset;
  }

  Span span(int index, const std::string& what) const {
    if (index < 0 || static_cast<std::size_t>(index) >= model_.accessors.size()) fail(what, "names a missing accessor");
    const auto& a = model_.accessors[static_cast<std::size_t>(index)];
    if (a.sparse.isSparse) fail(what, "uses a sparse accessor, which is not supported");
    if (a.bufferView < 0 || static_cast<std::size_t>(a.bufferView) >= model_.bufferViews.size()) fail(what, "has no bufferView");
    const auto& view = model_.bufferViews[static_cast<std::size_t>(a.bufferView)];
    const int components = component_count(a.type);
    const int size = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(a.componentType));
    if (components == 0 || size <= 0) fail(what, "has an unsupported type");
    const std::size_t element = static_cast<std::size_t>(components) * static_cast<std::size_t>(size);
    const std::size_t stride = view.byteStride ? view.byteStride : element;
    if (stride < element) fail(what, "has a byteStride smaller than one element");
    const unsigned char* base = buffer_range(view, what);
    // Overflow-safe: offset + (count - 1) * stride + element <= byteLength.
    if (a.count > 0 && (a.byteOffset > view.byteLength || view.byteLength - a.byteOffset < element ||
                        (a.count - 1) > (view.byteLength - a.byteOffset - element) / stride)) {
      fail(what, "reads past the end of its bufferView");
    }
    return {&a, base + a.byteOffset, a.count, stride, components};
  }

  float component(const unsigned char* e, int c, int type, bool normalized, const std::string& what) const {
    switch (type) {
      case TINYGLTF_COMPONENT_TYPE_FLOAT: {
        float v;
        std::memcpy(&v, e + 4 * c, 4);
        return v;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
        const float v = e[c];
        return normalized ? v / 255.0f : v;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        std::uint16_t v;
        std::memcpy(&v, e + 2 * c, 2);
        return normalized ? static_cast<float>(v) / 65535.0f : static_cast<float>(v);
      }
      case TINYGLTF_COMPONENT_TYPE_BYTE: {
        std::int8_t v;
        std::memcpy(&v, e + c, 1);
        return normalized ? std::max(static_cast<float>(v) / 127.0f, -1.0f) : static_cast<float>(v);
      }
      case TINYGLTF_COMPONENT_TYPE_SHORT: {
        std::int16_t v;
        std::memcpy(&v, e + 2 * c, 2);
        return normalized ? std::max(static_cast<float>(v) / 32767.0f, -1.0f) : static_cast<float>(v);
      }
      default: fail(what, "has an unsupported component type");
    }
  }

  const std::string& path_;
  const tinygltf::Model& model_;
};

Material convert_material(const tinygltf::Model& model, int index, const AccessorReader& reader) {
  Material m;
  if (index < 0 || static_cast<std::size_t>(index) >= model.materials.size()) {
    m.name = "default";
    return m;
  }
  const auto& g = model.materials[static_cast<std::size_t>(index)];
  m.name = g.name.empty() ? "material" + std::to_string(index) : g.name;
  const auto& pbr = g.pbrMetallicRoughness;
  for (std::size_t k = 0; k < 4 && k < pbr.baseColorFactor.size(); ++k) m.base_color[k] = static_cast<float>(pbr.baseColorFactor[k]);
  m.metallic = static_cast<float>(pbr.metallicFactor);
  m.roughness = static_cast<float>(pbr.roughnessFactor);
  m.double_sided = g.doubleSided;
  m.alpha = g.alphaMode == "MASK" ? Material::Alpha::Mask : g.alphaMode == "BLEND" ? Material::Alpha::Blend : Material::Alpha::Opaque;
  m.alpha_cutoff = static_cast<float>(g.alphaCutoff);
  const int tex = pbr.baseColorTexture.index;
  if (tex >= 0 && static_cast<std::size_t>(tex) < model.textures.size()) {
    const int src = model.textures[static_cast<std::size_t>(tex)].source;
    if (src >= 0 && static_cast<std::size_t>(src) < model.images.size()) {
      const auto& image = model.images[static_cast<std::size_t>(src)];
      std::vector<std::uint8_t> bytes = image.as_is ? image.image : std::vector<std::uint8_t>();
      if (bytes.empty() && image.bufferView >= 0) bytes = reader.view_bytes(image.bufferView, "image " + std::to_string(src));
      if (is_png(bytes)) m.base_color_png = std::move(bytes);  // other encodings are not kept
    }
  }
  return m;
}

// tinygltf 2.7 reads image bufferViews without checking them against their buffer, so a
// hostile file could make it read out of bounds. Check every bufferView's range against its
// buffer's declared byteLength (and the GLB's own BIN chunk) before handing the bytes over.
void precheck_glb(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  auto u32 = [&](std::size_t at) {
    std::uint32_t v;
    std::memcpy(&v, bytes.data() + at, 4);
    return v;
  };
  if (bytes.size() < 20 || std::memcmp(bytes.data(), "glTF", 4) != 0) {
    throw InputError(path, "not a glTF binary (no 'glTF' header)");
  }
  if (u32(4) != 2) throw InputError(path, "glTF binary version " + std::to_string(u32(4)) + ", expected 2");
  const std::uint64_t json_length = u32(12);
  if (u32(16) != 0x4E4F534Au || 20 + json_length > bytes.size()) throw InputError(path, "truncated or missing JSON chunk");
  std::uint64_t bin_length = 0;
  bool has_bin = false;
  const std::uint64_t bin_at = 20 + ((json_length + 3) & ~std::uint64_t{3});
  if (bin_at + 8 <= bytes.size() && u32(static_cast<std::size_t>(bin_at) + 4) == 0x004E4942u) {
    has_bin = true;
    bin_length = std::min<std::uint64_t>(u32(static_cast<std::size_t>(bin_at)), bytes.size() - bin_at - 8);
  }
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(bytes.begin() + 20, bytes.begin() + 20 + static_cast<std::ptrdiff_t>(json_length));
  } catch (const nlohmann::json::exception&) {
    throw InputError(path, "the JSON chunk is not valid JSON");
  }
  if (!doc.is_object()) throw InputError(path, "the JSON chunk is not a glTF object");
  std::vector<std::uint64_t> buffer_length;
  if (const auto it = doc.find("buffers"); it != doc.end() && it->is_array()) {
    for (std::size_t i = 0; i < it->size(); ++i) {
      const auto& b = (*it)[i];
      std::uint64_t len = 0;
      if (b.is_object() && b.contains("byteLength") && b["byteLength"].is_number_unsigned()) len = b["byteLength"].get<std::uint64_t>();
      const bool in_glb = i == 0 && b.is_object() && !b.contains("uri");
      if (in_glb && (!has_bin || len > bin_length)) throw InputError(path, "buffer 0 is longer than the BIN chunk");
      buffer_length.push_back(len);
    }
  }
  if (const auto it = doc.find("bufferViews"); it != doc.end() && it->is_array()) {
    for (std::size_t i = 0; i < it->size(); ++i) {
      const auto& v = (*it)[i];
      auto field = [&](const char* name) -> std::uint64_t {
        if (!v.is_object() || !v.contains(name)) return 0;
        if (!v[name].is_number_unsigned()) throw InputError(path, "bufferView " + std::to_string(i) + ": bad " + name);
        return v[name].get<std::uint64_t>();
      };
      const std::uint64_t buffer = field("buffer"), offset = field("byteOffset"), length = field("byteLength");
      if (buffer >= buffer_length.size() || offset > buffer_length[buffer] || length > buffer_length[buffer] - offset) {
        throw InputError(path, "bufferView " + std::to_string(i) + " lies outside its buffer");
      }
    }
  }
}

}  // namespace

std::vector<Mesh> read_glb_meshes(const std::string& path) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  precheck_glb(path, bytes);
  if (bytes.size() > 0xFFFFFFFFu) throw InputError(path, "larger than 4 GiB, the GLB limit");
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(keep_image_bytes, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  const std::string base_dir = std::filesystem::path(path).parent_path().string();
  if (!loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(), static_cast<unsigned int>(bytes.size()), base_dir)) {
    throw InputError(path, "not a readable glTF binary: " + first_line(err));
  }
  const AccessorReader reader(path, model);
  std::vector<Mesh> meshes;
  for (std::size_t mi = 0; mi < model.meshes.size(); ++mi) {
    const auto& gm = model.meshes[mi];
    Mesh mesh;
    mesh.name = gm.name.empty() ? "mesh" + std::to_string(mi) : gm.name;
    mesh.up = UpAxis::Y;
    // Primitives sharing one set of vertex accessors (as ours do) share vertices.
    std::map<std::vector<int>, std::uint32_t> vertex_base;
    bool any_normals = false, any_uvs = false, any_colors = false;
    for (std::size_t pi = 0; pi < gm.primitives.size(); ++pi) {
      const auto& p = gm.primitives[pi];
      const std::string what = "mesh '" + mesh.name + "' primitive " + std::to_string(pi);
      if (p.mode != TINYGLTF_MODE_TRIANGLES && p.mode != -1) {
        throw InputError(path, what + ": mode " + std::to_string(p.mode) + " is not triangles");
      }
      auto attribute = [&](const char* name) {
        const auto it = p.attributes.find(name);
        return it == p.attributes.end() ? -1 : it->second;
      };
      const std::vector<int> key{attribute("POSITION"), attribute("NORMAL"), attribute("TEXCOORD_0"), attribute("COLOR_0")};
      if (key[0] < 0) throw InputError(path, what + ": no POSITION attribute");
      auto [it, fresh] = vertex_base.emplace(key, static_cast<std::uint32_t>(mesh.positions.size()));
      const std::uint32_t base = it->second;
      const std::size_t count = reader.count(key[0], what + " POSITION");
      if (fresh) {
        const std::size_t old = mesh.positions.size();
        const auto pos = reader.floats(key[0], 3, what + " POSITION");
        for (std::size_t v = 0; v < count; ++v) mesh.positions.emplace_back(pos[3 * v], pos[3 * v + 1], pos[3 * v + 2]);
        auto check_count = [&](int acc, const char* name) {
          if (reader.count(acc, what + " " + name) != count) {
            throw InputError(path, what + ": " + name + " count differs from POSITION count");
          }
        };
        // Attributes missing in some primitives get neutral values, like Mesh::append.
        if (key[1] >= 0) {
          check_count(key[1], "NORMAL");
          if (!any_normals) mesh.normals.assign(old, Eigen::Vector3f(0, 0, 1));
          any_normals = true;
          const auto nrm = reader.floats(key[1], 3, what + " NORMAL");
          for (std::size_t v = 0; v < count; ++v) mesh.normals.emplace_back(nrm[3 * v], nrm[3 * v + 1], nrm[3 * v + 2]);
        } else if (any_normals) {
          mesh.normals.resize(mesh.positions.size(), Eigen::Vector3f(0, 0, 1));
        }
        if (key[2] >= 0) {
          check_count(key[2], "TEXCOORD_0");
          if (!any_uvs) mesh.uvs.assign(old, Eigen::Vector2f(0, 0));
          any_uvs = true;
          const auto uv = reader.floats(key[2], 2, what + " TEXCOORD_0");
          for (std::size_t v = 0; v < count; ++v) mesh.uvs.emplace_back(uv[2 * v], uv[2 * v + 1]);
        } else if (any_uvs) {
          mesh.uvs.resize(mesh.positions.size(), Eigen::Vector2f(0, 0));
        }
        if (key[3] >= 0) {
          check_count(key[3], "COLOR_0");
          if (!any_colors) mesh.colors.assign(old, Rgba8{255, 255, 255, 255});
          any_colors = true;
          const auto& acc = model.accessors[static_cast<std::size_t>(key[3])];
          const int comps = component_count(acc.type);
          if (comps != 3 && comps != 4) throw InputError(path, what + ": COLOR_0 must be VEC3 or VEC4");
          const auto col = reader.floats(key[3], comps, what + " COLOR_0");
          auto byte = [](float f) { return static_cast<std::uint8_t>(std::lround(std::clamp(f, 0.0f, 1.0f) * 255.0f)); };
          for (std::size_t v = 0; v < count; ++v) {
            const float* c = &col[v * static_cast<std::size_t>(comps)];
            mesh.colors.push_back({byte(c[0]), byte(c[1]), byte(c[2]), comps == 4 ? byte(c[3]) : std::uint8_t{255}});
          }
        } else if (any_colors) {
          mesh.colors.resize(mesh.positions.size(), Rgba8{255, 255, 255, 255});
        }
      }
      std::vector<std::uint32_t> idx;
      if (p.indices >= 0) {
        idx = reader.indices(p.indices, what + " indices");
      } else {
        idx.resize(count);
        for (std::size_t v = 0; v < count; ++v) idx[v] = static_cast<std::uint32_t>(v);
      }
      if (idx.size() % 3 != 0) throw InputError(path, what + ": index count is not a multiple of 3");
      Submesh s;
      s.first_index = static_cast<std::uint32_t>(mesh.indices.size());
      s.index_count = static_cast<std::uint32_t>(idx.size());
      for (std::uint32_t i : idx) {
        if (i >= count) {
          throw InputError(path, what + ": index " + std::to_string(i) + " beyond " + std::to_string(count) + " vertices");
        }
        mesh.indices.push_back(base + i);
      }
      const Material m = convert_material(model, p.material, reader);
      bool found = false;
      for (std::size_t k = 0; k < mesh.materials.size() && !found; ++k) {
        if (mesh.materials[k].name == m.name) {
          s.material = static_cast<std::uint32_t>(k);
          found = true;
        }
      }
      if (!found) {
        mesh.materials.push_back(m);
        s.material = static_cast<std::uint32_t>(mesh.materials.size() - 1);
      }
      mesh.submeshes.push_back(s);
    }
    mesh.validate(path);
    meshes.push_back(std::move(mesh));
  }
  if (meshes.empty()) throw InputError(path, "holds no mesh");
  return meshes;
}

}  // namespace treerecon::io

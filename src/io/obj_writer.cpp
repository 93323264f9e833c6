// Wavefront OBJ + MTL writer. One `o` per Mesh, `usemtl` per material range, faces v/vt/vn
// with 1-based indices running on across objects. Coordinates are world coordinates in the
// input frame (origin + position, summed in double); numbers are shortest round-trip text.
// Vertex colours, when present, follow the position (`v x y z r g b`, MeshLab's extension).
// UVs: Mesh follows glTF (v = 0 at the top of the image), OBJ the opposite, so vt = (u, 1 - v).
#include <algorithm>
#include <filesystem>

#include <tbb/parallel_for.h>

#include "io/formats.h"
#include "io/mesh_checks.h"
#include "io/number_text.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon::io {

namespace {

namespace fs = std::filesystem;

// OBJ/MTL names end at whitespace; keep them one token of printable characters.
std::string token(const std::string& name, const std::string& fallback) {
  std::string t = name.empty() ? fallback : name;
  for (char& c : t) {
    const auto u = static_cast<unsigned char>(c);
    if (u <= ' ' || u == 0x7f || c == '/' || c == '\\') c = '_';
  }
  return t;
}

struct MtlEntry {
  Material material;
  std::string name;     // unique in the MTL
  std::string texture;  // file name beside the OBJ, or ""
};

bool same_material(const Material& a, const Material& b) {
  return a.name == b.name && a.base_color == b.base_color && a.metallic == b.metallic &&
         a.roughness == b.roughness && a.double_sided == b.double_sided && a.alpha == b.alpha &&
         a.alpha_cutoff == b.alpha_cutoff && a.base_color_png == b.base_color_png;
}

std::string mtl_text(const std::vector<MtlEntry>& entries) {
  std::string t = "# treerecon " TREERECON_VERSION "\n";
  auto line = [&](const char* key, std::initializer_list<float> values) {
    t += key;
    for (float v : values) {
      t += ' ';
      append_number(t, v);
    }
    t += '\n';
  };
  for (const MtlEntry& e : entries) {
    const Material& m = e.material;
    t += "\nnewmtl " + e.name + "\n";
    line("Ka", {0.0f, 0.0f, 0.0f});
    line("Kd", {m.base_color[0], m.base_color[1], m.base_color[2]});
    line("Ks", {0.0f, 0.0f, 0.0f});
    // Blender's importer reads roughness = 1 - sqrt(Ns / 1000); invert it.
    const double smooth = 1.0 - tidy(m.roughness);
    line("Ns", {static_cast<float>(1000.0 * smooth * smooth)});
    line("d", {m.base_color[3]});
    t += "illum 1\n";
    // PBR extension (Pr, Pm), read by Blender and other modern importers.
    line("Pr", {m.roughness});
    line("Pm", {m.metallic});
    if (!e.texture.empty()) {
      t += "map_Kd " + e.texture + "\n";
      if (m.alpha != Material::Alpha::Opaque) t += "map_d " + e.texture + "\n";
    }
  }
  return t;
}

// Lines [0, n) made by line(text, i), formatted in parallel chunks and written in order (the
// same bytes as one serial pass): number formatting is most of writing a large OBJ. Waves of
// chunks bound the text held in memory.
template <typename Line>
void write_lines(std::ostream& out, std::size_t n, const Line& line) {
  constexpr std::size_t kChunk = 4096;  // lines per task
  constexpr std::size_t kWave = 64;     // chunks in memory at once (~10-20 MB of text)
  const std::size_t chunks = (n + kChunk - 1) / kChunk;
  std::vector<std::string> parts;
  for (std::size_t first = 0; first < chunks; first += kWave) {
    const std::size_t count = std::min(kWave, chunks - first);
    parts.assign(count, {});
    tbb::parallel_for(std::size_t{0}, count, [&](std::size_t c) {
      std::string& t = parts[c];
      const std::size_t begin = (first + c) * kChunk, end = std::min(n, begin + kChunk);
      t.reserve((end - begin) * 40);
      for (std::size_t i = begin; i < end; ++i) line(t, i);
    });
    for (const std::string& t : parts) out.write(t.data(), static_cast<std::streamsize>(t.size()));
  }
}

void write_obj(std::ostream& out, const std::string& mtl_name, std::span<const Mesh> meshes,
               const std::vector<std::vector<std::string>>& material_names) {
  std::string head = "# treerecon " TREERECON_VERSION "\nmtllib " + mtl_name + "\n";
  auto put = [&](const std::string& text) { out.write(text.data(), static_cast<std::streamsize>(text.size())); };
  put(head);
  std::uint64_t offset = 1;  // OBJ indices are 1-based and global
  for (std::size_t mi = 0; mi < meshes.size(); ++mi) {
    const Mesh& mesh = meshes[mi];
    put("o " + token(mesh.name, "mesh" + std::to_string(mi)) + "\n");
    const bool has_color = !mesh.colors.empty();
    write_lines(out, mesh.positions.size(), [&](std::string& t, std::size_t vi) {
      const auto& p = mesh.positions[vi];
      t += 'v';
      for (int c = 0; c < 3; ++c) {
        t += ' ';
        // Exact float text when there is no origin; else the double sum (mm-exact far away).
        if (mesh.origin[c] == 0.0) {
          append_number(t, p[c]);
        } else {
          append_number(t, mesh.origin[c] + static_cast<double>(p[c]));
        }
      }
      if (has_color) {
        // Vertex colours as the common "v x y z r g b" extension (0..1; alpha is not kept).
        for (int c = 0; c < 3; ++c) {
          t += ' ';
          append_number(t, static_cast<float>(mesh.colors[vi][static_cast<std::size_t>(c)]) / 255.0f);
        }
      }
      t += '\n';
    });
    write_lines(out, mesh.uvs.size(), [&](std::string& t, std::size_t k) {
      const auto& uv = mesh.uvs[k];
      t += "vt ";
      append_number(t, uv.x());
      t += ' ';
      append_number(t, 1.0f - uv.y());
      t += '\n';
    });
    write_lines(out, mesh.normals.size(), [&](std::string& t, std::size_t k) {
      const auto& n = mesh.normals[k];
      t += "vn ";
      append_number(t, n.x());
      t += ' ';
      append_number(t, n.y());
      t += ' ';
      append_number(t, n.z());
      t += '\n';
    });
    const bool has_uv = !mesh.uvs.empty(), has_n = !mesh.normals.empty();
    for (const Submesh& g : mesh.groups()) {
      if (g.index_count == 0) continue;
      put("usemtl " + material_names[mi].at(g.material) + "\n");
      write_lines(out, g.index_count / 3, [&](std::string& t, std::size_t f) {
        const std::size_t k = g.first_index + 3 * f;
        t += 'f';
        for (std::uint32_t c = 0; c < 3; ++c) {
          const std::uint64_t i = offset + mesh.indices[k + c];
          t += ' ';
          append_number(t, i);
          if (has_uv || has_n) {
            t += '/';
            if (has_uv) append_number(t, i);
            if (has_n) {
              t += '/';
              append_number(t, i);
            }
          }
        }
        t += '\n';
      });
    }
    offset += mesh.positions.size();
  }
}

}  // namespace

void write_obj_meshes(const std::string& path, const std::vector<Mesh>& meshes) { write_obj_span(path, meshes); }

void write_obj_span(const std::string& path, std::span<const Mesh> meshes) {
  check_meshes_for_writing(path, meshes);
  const fs::path obj_path(path);
  const std::string stem = obj_path.stem().string();
  const fs::path dir = obj_path.parent_path();
  const std::string mtl_name = token(stem, "mesh") + ".mtl";

  // Materials shared by name across meshes (LODs); a same-named but different one gets a suffix.
  std::vector<MtlEntry> entries;
  std::vector<std::vector<std::string>> material_names(meshes.size());
  for (std::size_t mi = 0; mi < meshes.size(); ++mi) {
    std::vector<Material> materials = meshes[mi].materials;
    if (materials.empty()) materials.push_back(Material{.name = "default"});
    for (const Material& m : materials) {
      const MtlEntry* match = nullptr;
      for (const MtlEntry& e : entries) {
        if (same_material(e.material, m)) match = &e;
      }
      if (match) {
        material_names[mi].push_back(match->name);
        continue;
      }
      MtlEntry e;
      e.material = m;
      const std::string base = token(m.name, "material");
      e.name = base;
      auto taken = [&](const std::string& name) {
        for (const MtlEntry& other : entries) {
          if (other.name == name) return true;
        }
        return false;
      };
      for (int k = 2; taken(e.name); ++k) e.name = base + "_" + std::to_string(k);
      if (!m.base_color_png.empty()) e.texture = token(stem, "mesh") + "_" + e.name + ".png";
      material_names[mi].push_back(e.name);
      entries.push_back(std::move(e));
    }
  }

  // Sidecars first, the OBJ last; on failure remove what this call wrote, so nothing is left.
  std::vector<fs::path> written;
  try {
    for (const MtlEntry& e : entries) {
      if (e.texture.empty()) continue;
      const fs::path png = dir / e.texture;
      write_file_atomically(png.string(), [&](std::ostream& out) {
        out.write(reinterpret_cast<const char*>(e.material.base_color_png.data()),
                  static_cast<std::streamsize>(e.material.base_color_png.size()));
      });
      written.push_back(png);
    }
    const fs::path mtl = dir / mtl_name;
    const std::string text = mtl_text(entries);
    write_file_atomically(mtl.string(), [&](std::ostream& out) { out.write(text.data(), static_cast<std::streamsize>(text.size())); });
    written.push_back(mtl);
    write_file_atomically(path, [&](std::ostream& out) { write_obj(out, mtl_name, meshes, material_names); });
  } catch (...) {
    for (const auto& f : written) {
      std::error_code ec;
      fs::remove(f, ec);
    }
    throw;
  }
}

}  // namespace treerecon::io

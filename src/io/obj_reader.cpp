// Wavefront OBJ reader: v (optionally with r g b), vt, vn, f with v, v/vt, v//vn or v/vt/vn
// corners (negative = relative), polygons fan-triangulated; `o` starts a mesh, `g` too unless
// inside an `o` object; `usemtl` runs become material ranges, filled from the MTL files named
// by `mtllib` when they exist. Errors name the line.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <unordered_map>

#include "io/formats.h"
#include "io/mesh_checks.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon::io {

namespace {

namespace fs = std::filesystem;

bool space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// Splits a line into whitespace-separated tokens (views into the line).
void split(std::string_view line, std::vector<std::string_view>& out) {
  out.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && space(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !space(line[i])) ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
}

bool parse_double(std::string_view s, double& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool parse_int(std::string_view s, long long& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::string rest_of(const std::vector<std::string_view>& tokens) {
  std::string s;
  for (std::size_t i = 1; i < tokens.size(); ++i) {
    if (i > 1) s += ' ';
    s += tokens[i];
  }
  return s;
}

class LineError {
 public:
  LineError(const std::string& path, std::size_t line) : path_(path), line_(line) {}
  [[noreturn]] void operator()(const std::string& what) const {
    throw InputError(path_, "line " + std::to_string(line_) + ": " + what);
  }

 private:
  const std::string& path_;
  std::size_t line_;
};

template <typename Fn>
void for_each_line(const std::vector<std::uint8_t>& bytes, Fn fn) {
  const char* data = reinterpret_cast<const char*>(bytes.data());
  std::size_t start = 0, line_no = 1;
  while (start < bytes.size()) {
    std::size_t end = start;
    while (end < bytes.size() && data[end] != '\n') ++end;
    std::string_view line(data + start, end - start);
    if (const auto hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
    fn(line, line_no);
    start = end + 1;
    ++line_no;
  }
}

std::unordered_map<std::string, Material> read_mtl(const fs::path& mtl_path) {
  std::unordered_map<std::string, Material> out;
  std::error_code ec;
  if (!fs::is_regular_file(mtl_path, ec)) return out;  // a missing MTL leaves default materials
  const std::string path = mtl_path.string();
  const auto bytes = read_file_bytes(path);
  Material* m = nullptr;
  bool has_pr = false, has_d = false, has_map_d = false;
  std::vector<std::string_view> tok;
  auto finish = [&] {
    if (!m) return;
    if (has_map_d && m->base_color[3] >= 1.0f) {
      m->alpha = Material::Alpha::Mask;
    } else if (m->base_color[3] < 1.0f) {
      m->alpha = Material::Alpha::Blend;
    }
  };
  for_each_line(bytes, [&](std::string_view line, std::size_t line_no) {
    split(line, tok);
    if (tok.empty()) return;
    const LineError fail(path, line_no);
    auto numbers = [&](std::size_t want) {
      std::vector<float> v;
      for (std::size_t i = 1; i < tok.size(); ++i) {
        double d;
        if (v.size() == want || !parse_double(tok[i], d) || !std::isfinite(d)) break;
        v.push_back(static_cast<float>(d));
      }
      if (v.size() < want) {
        std::string what(tok[0]);  // built by appending: GCC 12 -Wrestrict misfires on "'" + string
        what.append(" needs ").append(std::to_string(want)).append(" finite numbers");
        fail(what);
      }
      return v;
    };
    const std::string_view key = tok[0];
    if (key == "newmtl") {
      finish();
      const std::string name = rest_of(tok);
      m = &out[name];
      *m = Material{};
      m->name = name;
      has_pr = has_d = has_map_d = false;
      return;
    }
    if (!m) return;
    auto unit = [](float f) { return std::clamp(f, 0.0f, 1.0f); };
    if (key == "Kd") {
      const auto v = numbers(3);
      for (int c = 0; c < 3; ++c) m->base_color[static_cast<std::size_t>(c)] = unit(v[static_cast<std::size_t>(c)]);
    } else if (key == "d") {
      m->base_color[3] = unit(numbers(1)[0]);
      has_d = true;
    } else if (key == "Tr") {
      if (!has_d) m->base_color[3] = unit(1.0f - numbers(1)[0]);
    } else if (key == "Pr") {
      m->roughness = unit(numbers(1)[0]);
      has_pr = true;
    } else if (key == "Pm") {
      m->metallic = unit(numbers(1)[0]);
    } else if (key == "Ns") {
      // Blender's mapping: roughness = 1 - sqrt(Ns / 1000).
      if (!has_pr) m->roughness = unit(1.0f - std::sqrt(std::max(numbers(1)[0], 0.0f) / 1000.0f));
    } else if (key == "map_Kd" && tok.size() > 1) {
      const fs::path png = mtl_path.parent_path() / std::string(tok.back());  // options precede the name
      std::error_code ec2;
      if (fs::is_regular_file(png, ec2)) {
        auto data = read_file_bytes(png.string());
        if (is_png(data)) m->base_color_png = std::move(data);
      }
    } else if (key == "map_d") {
      has_map_d = true;
    }
  });
  finish();
  return out;
}

struct Corner {
  long long v, t, n;
  bool operator==(const Corner&) const = default;
};

struct CornerHash {
  std::size_t operator()(const Corner& c) const noexcept {
    return std::hash<long long>()(c.v * 1000003LL ^ c.t * 7919LL ^ c.n);
  }
};

constexpr std::uint32_t kNone = 0xFFFFFFFFu;

struct Building {
  Mesh mesh;
  bool from_object = false;
  std::vector<Corner> corners;  // per local vertex

  // Local vertex for a corner, adding it if new. Fast path: a dense table by position index
  // (over the span this mesh uses) holding the first corner seen per position; other corners
  // of a position (seams: same v, other vt/vn) and far-off positions go to a hash map.
  std::uint32_t vertex(const Corner& c) {
    const auto v = static_cast<std::uint64_t>(c.v);
    if (dense_.empty() && corners.empty()) base_ = v;
    if (v >= base_) {
      const std::uint64_t slot = v - base_;
      if (slot >= dense_.size() && slot < 4 * corners.size() + 65536) dense_.resize(slot + 1 + slot / 2, kNone);
      if (slot < dense_.size()) {
        std::uint32_t& d = dense_[slot];
        if (d == kNone) return d = add(c);
        if (corners[d] == c) return d;
      }
    }
    const auto [it, fresh] = index_.emplace(c, 0u);
    if (fresh) it->second = add(c);
    return it->second;
  }

 private:
  std::uint32_t add(const Corner& c) {
    corners.push_back(c);
    return static_cast<std::uint32_t>(corners.size() - 1);
  }
  std::uint64_t base_ = 0;
  std::vector<std::uint32_t> dense_;
  std::unordered_map<Corner, std::uint32_t, CornerHash> index_;
};

}  // namespace

std::vector<Mesh> read_obj_meshes(const std::string& path) {
  const auto bytes = read_file_bytes(path);
  std::vector<Eigen::Vector3d> v;
  std::vector<Rgba8> vc;  // per v, when any has a colour
  bool any_color = false;
  std::vector<Eigen::Vector2f> vt;
  std::vector<Eigen::Vector3f> vn;
  std::vector<Building> meshes;
  std::vector<std::string> mtllibs;
  std::string material;  // current usemtl, "" before the first
  const std::string stem = fs::path(path).stem().string();

  auto start_mesh = [&](const std::string& name, bool from_object) {
    if (!meshes.empty() && meshes.back().mesh.indices.empty() && (from_object || !meshes.back().from_object)) {
      meshes.back().mesh.name = name;  // nothing drawn yet: rename instead of leaving an empty mesh
      meshes.back().from_object = meshes.back().from_object || from_object;
      return;
    }
    meshes.emplace_back();
    meshes.back().mesh.name = name;
    meshes.back().from_object = from_object;
  };

  std::vector<std::string_view> tok;
  std::vector<std::uint32_t> face;
  for_each_line(bytes, [&](std::string_view line, std::size_t line_no) {
    split(line, tok);
    if (tok.empty()) return;
    const LineError fail(path, line_no);
    const std::string_view key = tok[0];
    auto number = [&](std::size_t i, const char* what) {
      double d;
      if (!parse_double(tok[i], d)) fail(std::string(what) + ": '" + std::string(tok[i]) + "' is not a number");
      if (!std::isfinite(d)) fail(std::string(what) + " is not finite");
      return d;
    };
    if (key == "v") {
      if (tok.size() < 4) fail("'v' needs 3 numbers");
      v.emplace_back(number(1, "vertex"), number(2, "vertex"), number(3, "vertex"));
      if (tok.size() >= 7) {
        // x y z r g b: the common vertex-colour extension (MeshLab, CloudCompare), values 0..1.
        Rgba8 c{255, 255, 255, 255};
        for (int k = 0; k < 3; ++k) {
          const double x = std::clamp(number(static_cast<std::size_t>(4 + k), "vertex colour"), 0.0, 1.0);
          c[static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(std::lround(x * 255.0));
        }
        if (!any_color) vc.assign(v.size() - 1, Rgba8{255, 255, 255, 255});
        any_color = true;
        vc.push_back(c);
      } else if (any_color) {
        vc.push_back(Rgba8{255, 255, 255, 255});
      }
    } else if (key == "vt") {
      if (tok.size() < 2) fail("'vt' needs at least 1 number");
      const double u = number(1, "texture coordinate");
      const double w = tok.size() >= 3 ? number(2, "texture coordinate") : 0.0;
      vt.emplace_back(static_cast<float>(u), 1.0f - static_cast<float>(w));  // OBJ v up -> glTF v down
    } else if (key == "vn") {
      if (tok.size() < 4) fail("'vn' needs 3 numbers");
      vn.emplace_back(static_cast<float>(number(1, "normal")), static_cast<float>(number(2, "normal")),
                      static_cast<float>(number(3, "normal")));
    } else if (key == "f") {
      if (tok.size() < 4) fail("a face needs at least 3 corners");
      if (meshes.empty()) start_mesh(stem, false);
      Building& b = meshes.back();
      face.clear();
      for (std::size_t i = 1; i < tok.size(); ++i) {
        const std::string_view corner = tok[i];
        long long ref[3] = {0, 0, 0};
        std::size_t part = 0, begin = 0;
        for (std::size_t k = 0; k <= corner.size(); ++k) {
          if (k < corner.size() && corner[k] != '/') continue;
          if (part > 2) fail("face corner '" + std::string(corner) + "' has more than 3 parts");
          const std::string_view field = corner.substr(begin, k - begin);
          if (!field.empty() || part == 0) {
            if (!parse_int(field, ref[part])) fail("face corner '" + std::string(corner) + "' is not v, v/vt, v//vn or v/vt/vn");
            if (ref[part] == 0) fail("face corner '" + std::string(corner) + "': OBJ indices start at 1");
          }
          ++part;
          begin = k + 1;
        }
        // 1-based; negative counts back from the latest element.
        auto resolve = [&](long long r, std::size_t count, const char* what) -> long long {
          if (r == 0) return -1;
          const long long i0 = r > 0 ? r - 1 : static_cast<long long>(count) + r;
          if (i0 < 0 || i0 >= static_cast<long long>(count)) {
            fail(std::string("face refers to ") + what + " " + std::to_string(r) + ", but " + std::to_string(count) +
                 " are defined so far");
          }
          return i0;
        };
        const Corner c{resolve(ref[0], v.size(), "vertex"), resolve(ref[1], vt.size(), "texture coordinate"),
                       resolve(ref[2], vn.size(), "normal")};
        if (b.corners.size() >= kNone - 1) fail("too many vertices in one mesh");
        face.push_back(b.vertex(c));
      }
      Mesh& m = b.mesh;
      if (!material.empty() || !m.submeshes.empty()) {
        if (m.submeshes.empty() && !m.indices.empty()) {
          m.submeshes.push_back({m.material_index("default"), 0, static_cast<std::uint32_t>(m.indices.size())});
        }
        const std::string want = material.empty() ? "default" : material;
        if (m.submeshes.empty() || m.materials[m.submeshes.back().material].name != want) {
          m.submeshes.push_back({m.material_index(want), static_cast<std::uint32_t>(m.indices.size()), 0});
        }
        m.submeshes.back().index_count += static_cast<std::uint32_t>(3 * (face.size() - 2));
      }
      for (std::size_t k = 1; k + 1 < face.size(); ++k) {
        m.indices.insert(m.indices.end(), {face[0], face[k], face[k + 1]});
      }
    } else if (key == "o") {
      start_mesh(tok.size() > 1 ? rest_of(tok) : stem, true);
    } else if (key == "g") {
      if (meshes.empty() || !meshes.back().from_object) start_mesh(tok.size() > 1 ? rest_of(tok) : stem, false);
    } else if (key == "usemtl") {
      material = rest_of(tok);
    } else if (key == "mtllib") {
      for (std::size_t i = 1; i < tok.size(); ++i) mtllibs.emplace_back(tok[i]);
    }
    // Other statements (s, l, p, vp, curves) do not describe triangles; ignored.
  });

  std::unordered_map<std::string, Material> library;
  for (const auto& lib : mtllibs) {
    for (auto& [name, m] : read_mtl(fs::path(path).parent_path() / lib)) library.emplace(name, std::move(m));
  }

  std::vector<Mesh> result;
  for (Building& b : meshes) {
    Mesh& m = b.mesh;
    if (m.indices.empty()) continue;
    const std::size_t n = b.corners.size();
    // World coordinates in double; far from zero (georeferenced), keep them relative to a
    // whole-metre origin so float positions stay precise.
    Eigen::AlignedBox3d box;
    for (const Corner& c : b.corners) box.extend(v[static_cast<std::size_t>(c.v)]);
    if (box.min().cwiseAbs().maxCoeff() > 1e4 || box.max().cwiseAbs().maxCoeff() > 1e4) {
      m.origin = box.min().array().round().matrix();
    }
    m.up = UpAxis::Z;  // OBJ has no up axis; treerecon writes scans' frame (Z-up) unchanged
    m.positions.reserve(n);
    bool all_t = true, any_t = false, all_n = true, any_n = false;
    for (const Corner& c : b.corners) {
      m.positions.push_back((v[static_cast<std::size_t>(c.v)] - m.origin).cast<float>());
      all_t = all_t && c.t >= 0;
      any_t = any_t || c.t >= 0;
      all_n = all_n && c.n >= 0;
      any_n = any_n || c.n >= 0;
    }
    if (any_t) {
      for (const Corner& c : b.corners) m.uvs.push_back(c.t >= 0 ? vt[static_cast<std::size_t>(c.t)] : Eigen::Vector2f(0, 0));
    }
    if (all_n) {
      for (const Corner& c : b.corners) m.normals.push_back(vn[static_cast<std::size_t>(c.n)]);
    } else if (any_n) {
      m.compute_normals();  // some corners lack normals: smooth ones for all
    }
    if (any_color) {
      for (const Corner& c : b.corners) m.colors.push_back(vc[static_cast<std::size_t>(c.v)]);
    }
    for (Material& mat : m.materials) {
      if (const auto it = library.find(mat.name); it != library.end()) mat = it->second;
    }
    m.validate(path);
    result.push_back(std::move(m));
  }
  if (result.empty()) throw InputError(path, "no faces (not an OBJ mesh?)");
  return result;
}

}  // namespace treerecon::io

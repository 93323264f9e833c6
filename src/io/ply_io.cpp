// PLY point clouds, meshes and skeletons: readers on top of ply_format.h, and binary
// little-endian writers.
#include <algorithm>
#include <cmath>
#include <deque>
#include <filesystem>
#include <sstream>

#include "io/formats.h"
#include "io/ply_format.h"
#include "io/mapped_file.h"
#include "io/readers.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/classified_cloud_io.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace io {

namespace {

std::string fmt_value(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// Index of the first property found under any of `names`, or -1. Lists do not count.
int find_scalar(const ply::Element& e, std::initializer_list<const char*> names) {
  for (const char* n : names) {
    const int i = e.find(n);
    if (i >= 0 && !e.properties[static_cast<std::size_t>(i)].is_list) return i;
  }
  return -1;
}

int require_scalar(const ply::Element& e, const char* name, const std::string& source) {
  const int i = e.find(name);
  if (i < 0) throw InputError(source, e.name + " element has no " + name + " property");
  if (e.properties[static_cast<std::size_t>(i)].is_list) {
    throw InputError(source, e.name + " property " + name + " is a list, expected a number");
  }
  return i;
}

// Colour channel to 8 bits by the property type: integers of 8 bits as they are, 16 bits
// scaled down (>> 8), floats as 0..1.
struct ColorScale {
  double scale = 1.0;
  explicit ColorScale(ply::Type t) {
    switch (t) {
      case ply::Type::Int16:
      case ply::Type::UInt16: scale = 1.0 / 256.0; break;
      case ply::Type::Float32:
      case ply::Type::Float64: scale = 255.0; break;
      default: scale = 1.0;
    }
  }
  std::uint8_t operator()(double v) const {
    v = std::floor(v * scale + (scale == 255.0 ? 0.5 : 0.0));
    if (!(v > 0)) return 0;  // also NaN
    return v >= 255 ? 255 : static_cast<std::uint8_t>(v);
  }
};

std::string nonfinite_name(double a, double b, double c) {
  for (double v : {a, b, c}) {
    if (std::isnan(v)) return "nan";
    if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  }
  return "?";
}

void write_header_line(ply::BinaryWriter& w, const std::string& line) { w.text(line + "\n"); }

std::string stem(const std::string& source) { return std::filesystem::path(source).stem().string(); }

}  // namespace

// ---------------------------------------------------------------------------------------------
// Point clouds

PointCloud parse_ply_point_cloud(const std::uint8_t* data, std::size_t size, const std::string& source,
                                 const ReadOptions& options, ReadStats* stats) {
  ply::Reader r(data, size, source);
  const int vi = r.header().find("vertex");
  if (vi < 0) throw InputError(source, "PLY file has no vertex element");
  const ply::Element& e = r.header().elements[static_cast<std::size_t>(vi)];
  const auto ix = static_cast<std::size_t>(require_scalar(e, "x", source));
  const auto iy = static_cast<std::size_t>(require_scalar(e, "y", source));
  const auto iz = static_cast<std::size_t>(require_scalar(e, "z", source));
  if (e.count == 0) throw InputError(source, "no points (the vertex element is empty)");

  const int nx = find_scalar(e, {"nx", "normal_x"});
  const int ny = find_scalar(e, {"ny", "normal_y"});
  const int nz = find_scalar(e, {"nz", "normal_z"});
  const bool has_normals = nx >= 0 && ny >= 0 && nz >= 0;
  const int cr = find_scalar(e, {"red", "r", "diffuse_red"});
  const int cg = find_scalar(e, {"green", "g", "diffuse_green"});
  const int cb = find_scalar(e, {"blue", "b", "diffuse_blue"});
  const bool has_colors = cr >= 0 && cg >= 0 && cb >= 0;
  const int ii = find_scalar(e, {"intensity", "scalar_intensity"});
  const ColorScale scale_r(has_colors ? e.properties[static_cast<std::size_t>(cr)].type : ply::Type::UInt8);
  const ColorScale scale_g(has_colors ? e.properties[static_cast<std::size_t>(cg)].type : ply::Type::UInt8);
  const ColorScale scale_b(has_colors ? e.properties[static_cast<std::size_t>(cb)].type : ply::Type::UInt8);

  r.seek_element(static_cast<std::size_t>(vi));
  PointCloud cloud;
  const auto reserve = static_cast<std::size_t>(r.reservable());
  cloud.reserve(reserve);
  auto& pos = cloud.positions();
  auto& nor = cloud.normals();
  auto& col = cloud.colors();
  auto& inten = cloud.intensity();
  if (has_normals) nor.reserve(reserve);
  if (has_colors) col.reserve(reserve);
  if (ii >= 0) inten.reserve(reserve);
  advise_huge_pages(pos);
  advise_huge_pages(nor);
  advise_huge_pages(col);
  advise_huge_pages(inten);
  std::size_t dropped = 0;
  bool have_origin = false;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  while (r.next_record()) {
    const Eigen::Vector3d p(r.value(ix), r.value(iy), r.value(iz));
    Eigen::Vector3f n = Eigen::Vector3f::Zero();
    const char* bad = nullptr;
    if (!p.allFinite()) {
      bad = "coordinate";
    } else if (has_normals) {
      n = Eigen::Vector3f(static_cast<float>(r.value(static_cast<std::size_t>(nx))),
                          static_cast<float>(r.value(static_cast<std::size_t>(ny))),
                          static_cast<float>(r.value(static_cast<std::size_t>(nz))));
      if (!n.allFinite()) bad = "normal";
    }
    if (bad) {
      if (options.drop_non_finite) {
        ++dropped;
        continue;
      }
      const Eigen::Vector3d v = p.allFinite() ? n.cast<double>() : p;
      throw InputError(source, "vertex " + std::to_string(r.record_index()) + ": " + bad + " is not finite (" +
                                   nonfinite_name(v.x(), v.y(), v.z()) + ")");
    }
    if (!have_origin) {
      origin = choose_origin(p);
      cloud.set_origin(origin);
      have_origin = true;
    }
    pos.push_back((p - origin).cast<float>());
    if (!pos.back().allFinite()) {
      throw InputError(source, "vertex " + std::to_string(r.record_index()) + ": coordinates too far apart for float");
    }
    if (has_normals) nor.push_back(n);
    if (has_colors) {
      col.push_back({scale_r(r.value(static_cast<std::size_t>(cr))), scale_g(r.value(static_cast<std::size_t>(cg))),
                     scale_b(r.value(static_cast<std::size_t>(cb)))});
    }
    if (ii >= 0) inten.push_back(static_cast<float>(r.value(static_cast<std::size_t>(ii))));
  }
  if (stats) stats->dropped_non_finite = dropped;
  if (cloud.empty()) {
    throw InputError(source, "no points: all " + std::to_string(dropped) + " vertices have non-finite values");
  }
  return cloud;
}

namespace {

// With `classes` (one per point), adds a per-point `property uchar class`.
void write_ply_points(const std::string& path, const PointCloud& cloud, const std::vector<std::uint8_t>* classes) {
  write_file_atomically(path, [&](std::ostream& out) {
    const bool world_double = !cloud.origin().isZero();
    ply::BinaryWriter w(out);
    write_header_line(w, "ply");
    write_header_line(w, "format binary_little_endian 1.0");
    write_header_line(w, "comment written by treerecon " TREERECON_VERSION);
    write_header_line(w, "element vertex " + std::to_string(cloud.size()));
    const char* pt = world_double ? "double" : "float";
    for (const char* c : {"x", "y", "z"}) write_header_line(w, std::string("property ") + pt + " " + c);
    if (cloud.has_normals()) {
      for (const char* c : {"nx", "ny", "nz"}) write_header_line(w, std::string("property float ") + c);
    }
    if (cloud.has_colors()) {
      for (const char* c : {"red", "green", "blue"}) write_header_line(w, std::string("property uchar ") + c);
    }
    if (cloud.has_intensity()) write_header_line(w, "property float intensity");
    if (classes) write_header_line(w, "property uchar class");
    write_header_line(w, "end_header");
    const auto& o = cloud.origin();
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const auto& p = cloud.positions()[i];
      if (world_double) {
        for (int k = 0; k < 3; ++k) w.put(o[k] + static_cast<double>(p[k]));
      } else {
        for (int k = 0; k < 3; ++k) w.put(p[k]);
      }
      if (cloud.has_normals()) {
        const auto& n = cloud.normals()[i];
        for (int k = 0; k < 3; ++k) w.put(n[k]);
      }
      if (cloud.has_colors()) {
        for (auto c : cloud.colors()[i]) w.put(c);
      }
      if (cloud.has_intensity()) w.put(cloud.intensity()[i]);
      if (classes) w.put((*classes)[i]);
    }
    w.flush();
  });
}

}  // namespace

void write_ply_point_cloud(const std::string& path, const PointCloud& cloud) { write_ply_points(path, cloud, nullptr); }


// ---------------------------------------------------------------------------------------------
// Meshes

std::vector<Mesh> parse_ply_meshes(const std::uint8_t* data, std::size_t size, const std::string& source) {
  ply::Reader r(data, size, source);
  const auto& elements = r.header().elements;
  const int vi = r.header().find("vertex");
  if (vi < 0) throw InputError(source, "PLY file has no vertex element");
  const ply::Element& ve = elements[static_cast<std::size_t>(vi)];
  const auto ix = static_cast<std::size_t>(require_scalar(ve, "x", source));
  const auto iy = static_cast<std::size_t>(require_scalar(ve, "y", source));
  const auto iz = static_cast<std::size_t>(require_scalar(ve, "z", source));
  if (ve.count == 0) throw InputError(source, "mesh has no vertices");
  if (ve.count > std::numeric_limits<std::uint32_t>::max()) {
    throw InputError(source, "too many vertices (" + std::to_string(ve.count) + ") for 32-bit indices");
  }
  const int nx = find_scalar(ve, {"nx", "normal_x"});
  const int ny = find_scalar(ve, {"ny", "normal_y"});
  const int nz = find_scalar(ve, {"nz", "normal_z"});
  const bool has_normals = nx >= 0 && ny >= 0 && nz >= 0;
  int tu = find_scalar(ve, {"texture_u", "u", "s", "texture_s"});
  int tv = find_scalar(ve, {"texture_v", "v", "t", "texture_t"});
  const bool has_uvs = tu >= 0 && tv >= 0;
  const int cr = find_scalar(ve, {"red", "diffuse_red"});
  const int cg = find_scalar(ve, {"green", "diffuse_green"});
  const int cb = find_scalar(ve, {"blue", "diffuse_blue"});
  const int ca = find_scalar(ve, {"alpha", "diffuse_alpha"});
  const bool has_colors = cr >= 0 && cg >= 0 && cb >= 0;
  auto type_of = [&](int i) { return i >= 0 ? ve.properties[static_cast<std::size_t>(i)].type : ply::Type::UInt8; };
  const ColorScale sr(type_of(cr)), sg(type_of(cg)), sb(type_of(cb)), sa(type_of(ca));

  const int fi = r.header().find("face");
  int fl = -1;
  if (fi >= 0) {
    const ply::Element& fe = elements[static_cast<std::size_t>(fi)];
    for (const char* n : {"vertex_indices", "vertex_index"}) {
      const int k = fe.find(n);
      if (k >= 0 && fe.properties[static_cast<std::size_t>(k)].is_list) {
        fl = k;
        break;
      }
    }
    if (fl < 0 && fe.count > 0) throw InputError(source, "face element has no vertex_indices list");
  }

  Mesh mesh;
  mesh.name = stem(source);
  const std::uint64_t nverts = ve.count;
  // Elements are stored one after another; read the ones we use in file order.
  for (std::size_t ei = 0; ei < elements.size(); ++ei) {
    if (static_cast<int>(ei) == vi) {
      r.seek_element(ei);
      const auto reserve = static_cast<std::size_t>(r.reservable());
      mesh.positions.reserve(reserve);
      bool have_origin = false;
      while (r.next_record()) {
        const Eigen::Vector3d p(r.value(ix), r.value(iy), r.value(iz));
        if (!p.allFinite()) {
          throw InputError(source, "vertex " + std::to_string(r.record_index()) + ": coordinate is not finite (" +
                                       nonfinite_name(p.x(), p.y(), p.z()) + ")");
        }
        if (!have_origin) {
          mesh.origin = choose_origin(p);
          have_origin = true;
        }
        mesh.positions.push_back((p - mesh.origin).cast<float>());
        if (!mesh.positions.back().allFinite()) {
          throw InputError(source, "vertex " + std::to_string(r.record_index()) + ": coordinates too far apart for float");
        }
        if (has_normals) {
          const Eigen::Vector3f n(static_cast<float>(r.value(static_cast<std::size_t>(nx))),
                                  static_cast<float>(r.value(static_cast<std::size_t>(ny))),
                                  static_cast<float>(r.value(static_cast<std::size_t>(nz))));
          if (!n.allFinite()) {
            throw InputError(source, "vertex " + std::to_string(r.record_index()) + ": normal is not finite");
          }
          mesh.normals.push_back(n);
        }
        if (has_uvs) {
          // PLY (MeshLab) puts v = 0 at the bottom of the image; Mesh follows glTF (v = 0 at the top).
          const Eigen::Vector2f uv(static_cast<float>(r.value(static_cast<std::size_t>(tu))),
                                   1.0f - static_cast<float>(r.value(static_cast<std::size_t>(tv))));
          if (!uv.allFinite()) {
            throw InputError(source, "vertex " + std::to_string(r.record_index()) + ": texture coordinate is not finite");
          }
          mesh.uvs.push_back(uv);
        }
        if (has_colors) {
          mesh.colors.push_back({sr(r.value(static_cast<std::size_t>(cr))), sg(r.value(static_cast<std::size_t>(cg))),
                                 sb(r.value(static_cast<std::size_t>(cb))),
                                 ca >= 0 ? sa(r.value(static_cast<std::size_t>(ca))) : std::uint8_t{255}});
        }
      }
    } else if (static_cast<int>(ei) == fi && fl >= 0) {
      r.seek_element(ei);
      mesh.indices.reserve(static_cast<std::size_t>(r.reservable()) * 3);  // bounded by the bytes left
      while (r.next_record()) {
        const auto idx = r.list(static_cast<std::size_t>(fl));
        if (idx.size() < 3) {
          throw InputError(source, "face " + std::to_string(r.record_index()) + " has " + std::to_string(idx.size()) +
                                       " vertices, need at least 3");
        }
        for (double v : idx) {
          if (!(v >= 0 && v < static_cast<double>(nverts)) || v != std::floor(v)) {
            throw InputError(source, "face " + std::to_string(r.record_index()) + ": vertex index " + fmt_value(v) +
                                         " does not exist (the file has " + std::to_string(nverts) + " vertices)");
          }
        }
        // Fan triangulation (exact for convex polygons, which is what PLY writers emit).
        for (std::size_t k = 1; k + 1 < idx.size(); ++k) {
          mesh.indices.push_back(static_cast<std::uint32_t>(idx[0]));
          mesh.indices.push_back(static_cast<std::uint32_t>(idx[k]));
          mesh.indices.push_back(static_cast<std::uint32_t>(idx[k + 1]));
        }
      }
    }
  }
  mesh.validate(source);
  std::vector<Mesh> out;
  out.push_back(std::move(mesh));
  return out;
}

std::vector<Mesh> read_ply_meshes(const std::string& path) {
  const io::MappedFile bytes(path);
  return parse_ply_meshes(bytes.data(), bytes.size(), path);
}

void write_ply_mesh(const std::string& path, const Mesh& mesh) {
  mesh.validate(path);
  write_file_atomically(path, [&](std::ostream& out) {
    const bool world_double = !mesh.origin.isZero();
    ply::BinaryWriter w(out);
    write_header_line(w, "ply");
    write_header_line(w, "format binary_little_endian 1.0");
    write_header_line(w, "comment written by treerecon " TREERECON_VERSION);
    write_header_line(w, std::string("comment up ") + (mesh.up == UpAxis::Y ? "y" : "z"));
    if (!mesh.name.empty()) {
      std::string name = mesh.name;
      std::replace(name.begin(), name.end(), '\n', ' ');
      std::replace(name.begin(), name.end(), '\r', ' ');
      write_header_line(w, "obj_info name " + name);
    }
    write_header_line(w, "element vertex " + std::to_string(mesh.vertex_count()));
    const char* pt = world_double ? "double" : "float";
    for (const char* c : {"x", "y", "z"}) write_header_line(w, std::string("property ") + pt + " " + c);
    const bool has_normals = !mesh.normals.empty();
    const bool has_uvs = !mesh.uvs.empty();
    const bool has_colors = !mesh.colors.empty();
    if (has_normals) {
      for (const char* c : {"nx", "ny", "nz"}) write_header_line(w, std::string("property float ") + c);
    }
    if (has_uvs) {
      write_header_line(w, "property float texture_u");
      write_header_line(w, "property float texture_v");
    }
    if (has_colors) {
      for (const char* c : {"red", "green", "blue", "alpha"}) write_header_line(w, std::string("property uchar ") + c);
    }
    write_header_line(w, "element face " + std::to_string(mesh.triangle_count()));
    write_header_line(w, "property list uchar uint vertex_indices");
    write_header_line(w, "end_header");
    for (std::size_t i = 0; i < mesh.vertex_count(); ++i) {
      const auto& p = mesh.positions[i];
      if (world_double) {
        for (int k = 0; k < 3; ++k) w.put(mesh.origin[k] + static_cast<double>(p[k]));
      } else {
        for (int k = 0; k < 3; ++k) w.put(p[k]);
      }
      if (has_normals) {
        for (int k = 0; k < 3; ++k) w.put(mesh.normals[i][k]);
      }
      if (has_uvs) {
        w.put(mesh.uvs[i].x());
        w.put(1.0f - mesh.uvs[i].y());  // v = 0 at the bottom in PLY, at the top in Mesh (glTF)
      }
      if (has_colors) {
        for (auto c : mesh.colors[i]) w.put(c);
      }
    }
    for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
      w.put(std::uint8_t{3});
      for (int k = 0; k < 3; ++k) w.put(mesh.indices[3 * t + static_cast<std::size_t>(k)]);
    }
    w.flush();
  });
}

// ---------------------------------------------------------------------------------------------
// Skeletons: vertices x y z [radius] [parent], element edge (vertex1 vertex2).

Skeleton parse_ply_skeleton(const std::uint8_t* data, std::size_t size, const std::string& source) {
  ply::Reader r(data, size, source);
  const auto& elements = r.header().elements;
  const int vi = r.header().find("vertex");
  if (vi < 0) throw InputError(source, "PLY file has no vertex element");
  const ply::Element& ve = elements[static_cast<std::size_t>(vi)];
  const auto ix = static_cast<std::size_t>(require_scalar(ve, "x", source));
  const auto iy = static_cast<std::size_t>(require_scalar(ve, "y", source));
  const auto iz = static_cast<std::size_t>(require_scalar(ve, "z", source));
  const int ir = find_scalar(ve, {"radius", "scalar_radius"});
  const int ip = find_scalar(ve, {"parent", "scalar_parent"});
  if (ve.count == 0) throw InputError(source, "skeleton has no nodes");
  UpAxis up = UpAxis::Z;
  for (const auto& c : r.header().comments) {
    if (c == "up y" || c == "up Y") up = UpAxis::Y;
  }
  const int ei_edge = r.header().find("edge");
  int i1 = -1, i2 = -1;
  if (ei_edge >= 0) {
    const ply::Element& ee = elements[static_cast<std::size_t>(ei_edge)];
    i1 = find_scalar(ee, {"vertex1"});
    i2 = find_scalar(ee, {"vertex2"});
    if ((i1 < 0 || i2 < 0) && ee.count > 0) throw InputError(source, "edge element needs vertex1 and vertex2 properties");
  }
  if (ip < 0 && ei_edge < 0 && ve.count > 1) {
    throw InputError(source, "skeleton PLY needs an edge element (vertex1 vertex2) or a vertex property parent");
  }

  std::vector<Eigen::Vector3d> positions;
  std::vector<double> radii;
  std::vector<int> parents;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> edges;
  const std::uint64_t n = ve.count;
  if (n > static_cast<std::uint64_t>(std::numeric_limits<int>::max())) throw InputError(source, "too many skeleton nodes");
  for (std::size_t ei = 0; ei < elements.size(); ++ei) {
    if (static_cast<int>(ei) == vi) {
      r.seek_element(ei);
      const auto reserve = static_cast<std::size_t>(r.reservable());
      positions.reserve(reserve);
      radii.reserve(reserve);
      while (r.next_record()) {
        positions.emplace_back(r.value(ix), r.value(iy), r.value(iz));
        radii.push_back(ir >= 0 ? r.value(static_cast<std::size_t>(ir)) : 0.0);
        if (ip >= 0) {
          const double p = r.value(static_cast<std::size_t>(ip));
          if (!(p >= -1 && p < static_cast<double>(n)) || p != std::floor(p)) {
            throw InputError(source, "vertex " + std::to_string(r.record_index()) + ": parent " + fmt_value(p) +
                                         " does not exist (the file has " + std::to_string(n) + " vertices)");
          }
          parents.push_back(static_cast<int>(p));
        }
      }
    } else if (static_cast<int>(ei) == ei_edge && i1 >= 0 && i2 >= 0) {
      r.seek_element(ei);
      edges.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(r.reservable(), n)));
      while (r.next_record()) {
        const double a = r.value(static_cast<std::size_t>(i1));
        const double b = r.value(static_cast<std::size_t>(i2));
        for (double v : {a, b}) {
          if (!(v >= 0 && v < static_cast<double>(n)) || v != std::floor(v)) {
            throw InputError(source, "edge " + std::to_string(r.record_index()) + ": vertex " + fmt_value(v) +
                                         " does not exist (the file has " + std::to_string(n) + " vertices)");
          }
        }
        if (a == b) throw InputError(source, "edge " + std::to_string(r.record_index()) + " joins vertex " + fmt_value(a) + " to itself");
        if (edges.size() + 1 > n - 1) {  // a forest on n nodes has at most n - 1 edges
          throw InputError(source, "the edges form a cycle: " + std::to_string(edges.size() + 1) + " edges for " +
                                       std::to_string(n) + " nodes (a tree has " + std::to_string(n - 1) + ")");
        }
        edges.emplace_back(static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b));
      }
    }
  }

  if (ip < 0) {
    // Root = lowest node along the up axis; BFS over the edges gives the parents.
    const int axis = up == UpAxis::Y ? 1 : 2;
    std::size_t root = 0;
    for (std::size_t i = 1; i < positions.size(); ++i) {
      if (positions[i][axis] < positions[root][axis]) root = i;
    }
    std::vector<std::uint32_t> offsets(positions.size() + 1, 0), adj(edges.size() * 2);
    for (const auto& [a, b] : edges) ++offsets[a + 1], ++offsets[b + 1];
    for (std::size_t i = 0; i < positions.size(); ++i) offsets[i + 1] += offsets[i];
    std::vector<std::uint32_t> fill(offsets.begin(), offsets.end() - 1);
    for (const auto& [a, b] : edges) adj[fill[a]++] = b, adj[fill[b]++] = a;
    parents.assign(positions.size(), -2);
    parents[root] = -1;
    std::deque<std::uint32_t> queue{static_cast<std::uint32_t>(root)};
    std::size_t reached = 1;
    while (!queue.empty()) {
      const std::uint32_t u = queue.front();
      queue.pop_front();
      for (std::uint32_t k = offsets[u]; k < offsets[u + 1]; ++k) {
        const std::uint32_t v = adj[k];
        if (static_cast<int>(v) == parents[u]) continue;
        if (parents[v] != -2) {
          throw InputError(source, "the edges form a cycle through vertex " + std::to_string(v));
        }
        parents[v] = static_cast<int>(u);
        ++reached;
        queue.push_back(v);
      }
    }
    if (reached != positions.size()) {
      const auto it = std::find(parents.begin(), parents.end(), -2);
      throw InputError(source, "the skeleton has several separate parts: vertex " +
                                   std::to_string(it - parents.begin()) + " is not connected to the root (vertex " +
                                   std::to_string(root) + ", the lowest)");
    }
  }
  Skeleton s = Skeleton::from_parents(positions, radii, parents, source);
  s.set_up(up);
  return s;
}

Skeleton read_ply_skeleton(const std::string& path) {
  const io::MappedFile bytes(path);
  return parse_ply_skeleton(bytes.data(), bytes.size(), path);
}

void write_ply_skeleton(const std::string& path, const Skeleton& skeleton) {
  skeleton.validate(path);
  write_file_atomically(path, [&](std::ostream& out) {
    ply::BinaryWriter w(out);
    write_header_line(w, "ply");
    write_header_line(w, "format binary_little_endian 1.0");
    write_header_line(w, "comment written by treerecon " TREERECON_VERSION);
    write_header_line(w, "comment treerecon skeleton: edges run parent -> child; parent -1 marks the root");
    write_header_line(w, std::string("comment up ") + (skeleton.up() == UpAxis::Y ? "y" : "z"));
    write_header_line(w, "element vertex " + std::to_string(skeleton.size()));
    write_header_line(w, "property double x");
    write_header_line(w, "property double y");
    write_header_line(w, "property double z");
    write_header_line(w, "property double radius");
    write_header_line(w, "property int parent");
    const std::size_t edges = skeleton.empty() ? 0 : skeleton.size() - 1;
    write_header_line(w, "element edge " + std::to_string(edges));
    write_header_line(w, "property int vertex1");
    write_header_line(w, "property int vertex2");
    write_header_line(w, "end_header");
    for (const auto& node : skeleton.nodes()) {
      for (int k = 0; k < 3; ++k) w.put(node.position[k]);
      w.put(node.radius);
      w.put(static_cast<std::int32_t>(node.parent));
    }
    for (std::size_t i = 0; i < skeleton.size(); ++i) {
      const int p = skeleton.nodes()[i].parent;
      if (p < 0) continue;
      w.put(static_cast<std::int32_t>(p));
      w.put(static_cast<std::int32_t>(i));
    }
    w.flush();
  });
}

}  // namespace io

PointCloud read_ply_point_cloud(const std::string& path) {
  const io::MappedFile bytes(path);
  return io::parse_ply_point_cloud(bytes.data(), bytes.size(), path);
}

void write_classified_point_cloud(const std::string& path, const PointCloud& cloud,
                                  const std::vector<std::uint8_t>& classes) {
  if (file_extension(path) != "ply") throw InputError(path, "classified point clouds are written as .ply");
  if (classes.size() != cloud.size()) {
    throw InputError(path, std::to_string(classes.size()) + " classes for " + std::to_string(cloud.size()) + " points");
  }
  io::write_ply_points(path, cloud, &classes);
}

}  // namespace treerecon

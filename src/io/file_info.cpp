#include "treerecon/io/file_info.h"

#include <algorithm>
#include <fstream>

#include "io/laz_decoder.h"
#include "io/mapped_file.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/skeleton_io.h"

namespace treerecon {

namespace {

nlohmann::json box_json(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  return {{"min", {lo.x(), lo.y(), lo.z()}}, {"max", {hi.x(), hi.y(), hi.z()}},
          {"size", {hi.x() - lo.x(), hi.y() - lo.y(), hi.z() - lo.z()}}};
}

// Which kind of data a PLY holds, from its header's element lines.
std::string ply_kind(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  bool face = false, edge = false;
  for (int i = 0; i < 1000 && std::getline(in, line); ++i) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.rfind("element face ", 0) == 0) face = true;
    if (line.rfind("element edge ", 0) == 0) edge = true;
    if (line == "end_header") break;
  }
  return face ? "mesh" : edge ? "skeleton" : "point cloud";
}

nlohmann::json describe_cloud(const PointCloud& c) {
  nlohmann::json j;
  j["kind"] = "point cloud";
  j["points"] = c.size();
  const Aabb3f b = c.bounds();
  j["bounds"] = c.empty() ? nlohmann::json() : box_json(c.origin() + b.min().cast<double>(), c.origin() + b.max().cast<double>());
  j["origin"] = {c.origin().x(), c.origin().y(), c.origin().z()};
  nlohmann::json props = nlohmann::json::array({"x", "y", "z"});
  if (c.has_normals()) props.push_back("normals");
  if (c.has_colors()) props.push_back("colours");
  if (c.has_intensity()) props.push_back("intensity");
  j["properties"] = props;
  return j;
}

nlohmann::json describe_meshes(const std::vector<Mesh>& meshes) {
  nlohmann::json j;
  j["kind"] = "mesh";
  j["meshes"] = nlohmann::json::array();
  for (const auto& m : meshes) {
    nlohmann::json mj;
    mj["name"] = m.name;
    mj["vertices"] = m.vertex_count();
    mj["triangles"] = m.triangle_count();
    const Aabb3f b = m.bounds();
    if (m.vertex_count() > 0) mj["bounds"] = box_json(m.origin + b.min().cast<double>(), m.origin + b.max().cast<double>());
    nlohmann::json props = nlohmann::json::array({"positions"});
    if (!m.normals.empty()) props.push_back("normals");
    if (!m.uvs.empty()) props.push_back("uvs");
    if (!m.colors.empty()) props.push_back("colours");
    mj["properties"] = props;
    nlohmann::json mats = nlohmann::json::array();
    for (const auto& g : m.groups()) {
      const std::string name = g.material < m.materials.size() ? m.materials[g.material].name : "default";
      mats.push_back({{"material", name}, {"triangles", g.index_count / 3}});
    }
    mj["materials"] = mats;
    j["meshes"].push_back(mj);
  }
  return j;
}

nlohmann::json describe_skeleton(const Skeleton& s) {
  nlohmann::json j;
  j["kind"] = "skeleton";
  j["nodes"] = s.size();
  j["tips"] = s.tip_count();
  j["junctions"] = s.junction_count();
  j["branches"] = s.branches().size();
  j["max_order"] = s.max_order();
  j["total_length"] = s.total_length();
  double rmin = s.empty() ? 0 : s.nodes().front().radius, rmax = rmin;
  for (const auto& n : s.nodes()) {
    rmin = std::min(rmin, n.radius);
    rmax = std::max(rmax, n.radius);
  }
  j["radius"] = {{"min", rmin}, {"max", rmax}};
  const Aabb3d b = s.bounds();
  j["bounds"] = box_json(b.min(), b.max());
  j["up"] = s.up() == UpAxis::Z ? "z" : "y";
  return j;
}

// LAS header facts, and for LAZ what the LASzip VLR says (compressor, chunking, item coders).
nlohmann::json describe_las(const std::string& path) {
  const io::MappedFile bytes(path);
  const io::LasHeader h = io::parse_las_header(bytes.data(), bytes.size(), path);
  nlohmann::json j;
  j["version"] = "1." + std::to_string(h.minor);
  j["point_format"] = h.format;
  j["record_length"] = h.record_length;
  if (h.compressed) {
    const io::LazVlr v = io::find_laz_vlr(bytes.data(), bytes.size(), path, h);
    static const char* kCompressor[] = {"none", "pointwise", "pointwise chunked", "layered chunked"};
    nlohmann::json laz;
    laz["compressor"] = v.compressor >= 0 && v.compressor <= 3 ? kCompressor[v.compressor] : std::to_string(v.compressor);
    laz["chunk_size"] = v.chunk_size == 0xFFFFFFFFu ? nlohmann::json("variable") : nlohmann::json(v.chunk_size);
    laz["laszip_version"] = std::to_string(v.version_major) + "." + std::to_string(v.version_minor) + "r" +
                            std::to_string(v.version_revision);
    nlohmann::json items = nlohmann::json::array();
    for (const io::LazItem& it : v.items) {
      items.push_back(io::laz_item_name(it.type) + " v" + std::to_string(it.version) + " (" + std::to_string(it.size) + " B)");
    }
    laz["items"] = items;
    j["laz"] = laz;
  }
  return j;
}

}  // namespace

nlohmann::json describe_file(const std::string& path) {
  require_readable_file(path);
  const std::string ext = file_extension(path);
  nlohmann::json j;
  if (ext == "glb" || ext == "obj") {
    j = describe_meshes(read_meshes(path));
  } else if (ext == "json") {
    j = describe_skeleton(read_skeleton(path));
  } else if (ext == "ply") {
    const std::string kind = ply_kind(path);
    if (kind == "mesh") j = describe_meshes(read_meshes(path));
    else if (kind == "skeleton") j = describe_skeleton(read_skeleton(path));
    else j = describe_cloud(read_point_cloud(path));
  } else {
    j = describe_cloud(read_point_cloud(path));  // dispatcher names the supported formats
    if (ext == "las" || ext == "laz") j["las"] = describe_las(path);
  }
  j["file"] = path;
  j["format"] = ext;
  return j;
}

}  // namespace treerecon

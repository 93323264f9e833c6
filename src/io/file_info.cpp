#include "treerecon/io/file_info.h"

#include <algorithm>
#include <fstream>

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
  }
  j["file"] = path;
  j["format"] = ext;
  return j;
}

}  // namespace treerecon

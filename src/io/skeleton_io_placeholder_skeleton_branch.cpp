// TEMPORARY (branch `skeleton` only): read_skeleton / write_skeleton for .json, so the
// `skeleton` and `edit` commands link and are tested before the io branch is merged. DELETE
// THIS FILE at merge; the real io module (.json and .ply with an edge element) replaces it.
// Format: {"up": "z", "nodes": [{"id": 0, "parent": -1, "position": [x, y, z], "radius": r}, ...]}
#include <cmath>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/skeleton_io.h"

namespace treerecon {

namespace {

Skeleton read_json_skeleton(const std::string& path) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(bytes.begin(), bytes.end());
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object() || !j.contains("nodes") || !j["nodes"].is_array()) {
    throw InputError(path, "expected an object with a \"nodes\" array");
  }
  const auto& nodes = j["nodes"];
  std::map<long long, int> index;
  std::vector<Eigen::Vector3d> pos;
  std::vector<double> rad;
  std::vector<long long> parent_id;
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const auto& n = nodes[i];
    const std::string at = "node " + std::to_string(i);
    if (!n.is_object() || !n.contains("id") || !n["id"].is_number_integer()) throw InputError(path, at + ": missing integer \"id\"");
    if (!n.contains("parent") || !n["parent"].is_number_integer()) throw InputError(path, at + ": missing integer \"parent\"");
    if (!n.contains("position") || !n["position"].is_array() || n["position"].size() != 3) {
      throw InputError(path, at + ": \"position\" must be [x, y, z]");
    }
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      if (!n["position"][static_cast<std::size_t>(k)].is_number()) throw InputError(path, at + ": position is not numeric");
      p[k] = n["position"][static_cast<std::size_t>(k)].get<double>();
    }
    double r = 0;
    if (n.contains("radius")) {
      if (!n["radius"].is_number()) throw InputError(path, at + ": radius is not a number");
      r = n["radius"].get<double>();
    }
    const long long id = n["id"].get<long long>();
    if (!index.emplace(id, static_cast<int>(i)).second) throw InputError(path, at + ": duplicate id " + std::to_string(id));
    pos.push_back(p);
    rad.push_back(r);
    parent_id.push_back(n["parent"].get<long long>());
  }
  std::vector<int> parents(pos.size());
  for (std::size_t i = 0; i < pos.size(); ++i) {
    if (parent_id[i] == -1) {
      parents[i] = -1;
      continue;
    }
    const auto it = index.find(parent_id[i]);
    if (it == index.end()) {
      throw InputError(path, "node " + std::to_string(i) + ": parent " + std::to_string(parent_id[i]) + " does not exist");
    }
    parents[i] = it->second;
  }
  Skeleton s = Skeleton::from_parents(pos, rad, parents, path);
  if (j.contains("up")) {
    if (j["up"] == "y") s.set_up(UpAxis::Y);
    else if (j["up"] == "z") s.set_up(UpAxis::Z);
    else throw InputError(path, "\"up\" must be \"y\" or \"z\"");
  }
  return s;
}

}  // namespace

Skeleton read_skeleton(const std::string& path) {
  const std::string ext = file_extension(path);
  if (ext == "json") return read_json_skeleton(path);
  if (ext == "ply") throw InputError(path, "PLY skeletons are read by the io branch (this build has a .json-only placeholder)");
  throw InputError(path, "unknown skeleton extension '." + ext + "' (expected .json or .ply)");
}

void write_skeleton(const std::string& path, const Skeleton& s) {
  const std::string ext = file_extension(path);
  if (ext == "ply") throw InputError(path, "PLY skeletons are written by the io branch (this build has a .json-only placeholder)");
  if (ext != "json") throw InputError(path, "unknown skeleton extension '." + ext + "' (expected .json or .ply)");
  s.validate(path);
  nlohmann::json j;
  j["up"] = s.up() == UpAxis::Y ? "y" : "z";
  nlohmann::json nodes = nlohmann::json::array();
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto& n = s.node(static_cast<int>(i));
    nodes.push_back({{"id", i}, {"parent", n.parent}, {"position", {n.position.x(), n.position.y(), n.position.z()}}, {"radius", n.radius}});
  }
  j["nodes"] = std::move(nodes);
  const std::string text = j.dump(1) + "\n";
  write_file_atomically(path, [&](std::ostream& out) { out << text; });
}

}  // namespace treerecon

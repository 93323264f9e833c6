// Skeleton JSON: {"up": "z", "nodes": [{"id": 0, "parent": -1, "position": [x, y, z], "radius": r}]}.
// Ids are any distinct integers; error messages name nodes by the file's ids ("node 7"), or by
// their place in the array ("nodes[3]") when the id itself is at fault.
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <unordered_map>

#include <nlohmann/json.hpp>

#include "io/formats.h"
#include "io/number_text.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon::io {

namespace {

using nlohmann::json;

// nlohmann's what() starts with "[json.exception.parse_error.101] "; keep the readable rest.
std::string strip_exception_prefix(const std::string& what) {
  if (!what.empty() && what.front() == '[') {
    const auto end = what.find("] ");
    if (end != std::string::npos) return what.substr(end + 2);
  }
  return what;
}

// 1-based line of the first occurrence of `token` in `text`, or 0.
std::size_t line_of(const std::string& text, const std::string& token) {
  const auto pos = text.find(token);
  if (token.empty() || pos == std::string::npos) return 0;
  return 1 + static_cast<std::size_t>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(pos), '\n'));
}

json parse_document(const std::string& path, const std::string& text) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    throw InputError(path, "not JSON (byte " + std::to_string(e.byte) + "): " + strip_exception_prefix(e.what()));
  } catch (const json::out_of_range& e) {
    // 406: a number beyond double range (1e999), which would be infinite.
    std::string detail = strip_exception_prefix(e.what());
    const auto q1 = detail.find('\''), q2 = detail.rfind('\'');
    if (e.id == 406 && q1 != std::string::npos && q2 > q1) {
      const std::string token = detail.substr(q1 + 1, q2 - q1 - 1);
      const std::size_t line = line_of(text, token);
      throw InputError(path, (line ? "line " + std::to_string(line) + ": " : std::string()) + "number " + token +
                                 " is too large (not finite)");
    }
    throw InputError(path, "not usable JSON: " + detail);
  } catch (const json::exception& e) {
    throw InputError(path, "not usable JSON: " + strip_exception_prefix(e.what()));
  }
}

// An integer id or parent; JSON writers sometimes emit 3.0 for 3, which we accept.
bool as_integer(const json& v, std::int64_t& out) {
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) return false;
    out = static_cast<std::int64_t>(u);
    return true;
  }
  if (v.is_number_integer()) {
    out = v.get<std::int64_t>();
    return true;
  }
  if (v.is_number_float()) {
    const double d = v.get<double>();
    if (std::floor(d) != d || std::abs(d) > 9.0e15) return false;
    out = static_cast<std::int64_t>(d);
    return true;
  }
  return false;
}

std::string node_name(std::int64_t id) { return "node " + std::to_string(id); }

}  // namespace

Skeleton read_json_skeleton(const std::string& path) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  const std::string text(bytes.begin(), bytes.end());
  const json doc = parse_document(path, text);
  if (!doc.is_object()) throw InputError(path, "expected a JSON object with a \"nodes\" array");

  UpAxis up = UpAxis::Z;
  if (const auto it = doc.find("up"); it != doc.end()) {
    const std::string u = it->is_string() ? it->get<std::string>() : std::string();
    if (u == "z" || u == "Z") {
      up = UpAxis::Z;
    } else if (u == "y" || u == "Y") {
      up = UpAxis::Y;
    } else {
      throw InputError(path, "\"up\" must be \"z\" or \"y\"");
    }
  }
  const auto nodes_it = doc.find("nodes");
  if (nodes_it == doc.end()) throw InputError(path, "no \"nodes\" array");
  const json& nodes = *nodes_it;
  if (!nodes.is_array()) throw InputError(path, "\"nodes\" must be an array");
  if (nodes.empty()) throw InputError(path, "\"nodes\" is empty: a skeleton needs at least one node");
  if (nodes.size() > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
    throw InputError(path, "too many nodes");
  }

  const std::size_t n = nodes.size();
  std::vector<std::int64_t> ids(n), parent_ids(n);
  std::vector<Eigen::Vector3d> positions(n);
  std::vector<double> radii(n);
  std::unordered_map<std::int64_t, int> index_of;
  index_of.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const json& node = nodes[i];
    const std::string at = "nodes[" + std::to_string(i) + "]";
    if (!node.is_object()) throw InputError(path, at + " is not an object");
    const auto id_it = node.find("id");
    if (id_it == node.end()) throw InputError(path, at + ": no \"id\"");
    std::int64_t id = 0;
    if (!as_integer(*id_it, id)) throw InputError(path, at + ": \"id\" must be an integer");
    if (id == -1) throw InputError(path, at + ": id -1 is reserved for the root's parent");
    const auto [prev, inserted] = index_of.emplace(id, static_cast<int>(i));
    if (!inserted) {
      throw InputError(path, at + ": duplicate id " + std::to_string(id) + " (also nodes[" +
                                 std::to_string(prev->second) + "])");
    }
    ids[i] = id;
    const std::string who = node_name(id);

    const auto pos_it = node.find("position");
    if (pos_it == node.end()) throw InputError(path, who + ": no \"position\"");
    if (!pos_it->is_array() || pos_it->size() != 3 ||
        !std::all_of(pos_it->begin(), pos_it->end(), [](const json& v) { return v.is_number(); })) {
      throw InputError(path, who + ": \"position\" must be 3 numbers [x, y, z]");
    }
    positions[i] = {(*pos_it)[0].get<double>(), (*pos_it)[1].get<double>(), (*pos_it)[2].get<double>()};

    const auto rad_it = node.find("radius");
    if (rad_it == node.end()) throw InputError(path, who + ": no \"radius\"");
    if (!rad_it->is_number()) throw InputError(path, who + ": \"radius\" must be a number");
    radii[i] = rad_it->get<double>();
    if (radii[i] < 0) throw InputError(path, who + ": negative radius " + number_text(radii[i]));

    const auto par_it = node.find("parent");
    if (par_it == node.end()) throw InputError(path, who + ": no \"parent\" (use -1 for the root)");
    if (!as_integer(*par_it, parent_ids[i])) throw InputError(path, who + ": \"parent\" must be an integer");
  }

  // Parent ids -> indices; exactly one root.
  std::vector<int> parents(n, -1);
  int root = -1;
  for (std::size_t i = 0; i < n; ++i) {
    if (parent_ids[i] == -1) {
      if (root != -1) {
        throw InputError(path, "several roots: " + node_name(ids[static_cast<std::size_t>(root)]) + " and " +
                                   node_name(ids[i]) + " both have parent -1");
      }
      root = static_cast<int>(i);
      continue;
    }
    const auto it = index_of.find(parent_ids[i]);
    if (it == index_of.end()) {
      throw InputError(path, node_name(ids[i]) + ": parent " + std::to_string(parent_ids[i]) + " does not exist");
    }
    if (it->second == static_cast<int>(i)) throw InputError(path, node_name(ids[i]) + " is its own parent");
    parents[i] = it->second;
  }

  // Nodes unreachable from the root hang below a cycle; walk up from the first one to find it.
  std::vector<std::vector<int>> children(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (parents[i] >= 0) children[static_cast<std::size_t>(parents[i])].push_back(static_cast<int>(i));
  }
  std::vector<bool> reached(n, false);
  if (root >= 0) {
    std::vector<int> stack{root};
    reached[static_cast<std::size_t>(root)] = true;
    while (!stack.empty()) {
      const int v = stack.back();
      stack.pop_back();
      for (int c : children[static_cast<std::size_t>(v)]) {
        if (!reached[static_cast<std::size_t>(c)]) {
          reached[static_cast<std::size_t>(c)] = true;
          stack.push_back(c);
        }
      }
    }
  }
  const auto unreached = std::find(reached.begin(), reached.end(), false);
  if (unreached != reached.end()) {
    std::vector<int> step(n, -1);  // position of each node on the walk
    std::vector<int> walk;
    int v = static_cast<int>(unreached - reached.begin());
    while (step[static_cast<std::size_t>(v)] < 0) {
      step[static_cast<std::size_t>(v)] = static_cast<int>(walk.size());
      walk.push_back(v);
      v = parents[static_cast<std::size_t>(v)];  // never -1 here: the root is reached
    }
    std::string cycle;
    const auto first = static_cast<std::size_t>(step[static_cast<std::size_t>(v)]);
    for (std::size_t k = first; k < walk.size(); ++k) {
      if (k - first == 10) {
        cycle += "... -> ";
        break;
      }
      cycle += std::to_string(ids[static_cast<std::size_t>(walk[k])]) + " -> ";
    }
    cycle += std::to_string(ids[static_cast<std::size_t>(v)]);
    const std::string what = "the parent links form a cycle: " + cycle + " (node -> parent)";
    if (root < 0) throw InputError(path, "no root (no node has parent -1): " + what);
    throw InputError(path, what);
  }

  Skeleton s = Skeleton::from_parents(positions, radii, parents, path);
  s.set_up(up);
  return s;
}

void write_json_skeleton(const std::string& path, const Skeleton& skeleton) {
  skeleton.validate(path);
  write_file_atomically(path, [&](std::ostream& out) {
    std::string text = "{\n  \"up\": \"";
    text += skeleton.up() == UpAxis::Z ? "z" : "y";
    text += "\",\n  \"nodes\": [\n";
    const auto& nodes = skeleton.nodes();
    for (std::size_t i = 0; i < nodes.size(); ++i) {
      const SkeletonNode& node = nodes[i];
      text += "    {\"id\": ";
      append_number(text, static_cast<long long>(i));
      text += ", \"parent\": ";
      append_number(text, node.parent);
      text += ", \"position\": [";
      for (int k = 0; k < 3; ++k) {
        if (k) text += ", ";
        append_number(text, node.position[k]);
      }
      text += "], \"radius\": ";
      append_number(text, node.radius);
      text += i + 1 < nodes.size() ? "},\n" : "}\n";
      if (text.size() > (1u << 20)) {
        out.write(text.data(), static_cast<std::streamsize>(text.size()));
        text.clear();
      }
    }
    text += "  ]\n}\n";
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
  });
}

}  // namespace treerecon::io

#include "treerecon/skeleton/edit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <queue>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon {

namespace {

[[noreturn]] void fail(const std::string& what) { throw InputError("edit", what); }

std::string name(int id) { return "node " + std::to_string(id); }

DraftNode& at(SkeletonDraft& d, int id) { return d.nodes[static_cast<std::size_t>(id)]; }
const DraftNode& at(const SkeletonDraft& d, int id) { return d.nodes[static_cast<std::size_t>(id)]; }

void check(const SkeletonDraft& d, int id) {
  if (id < 0 || static_cast<std::size_t>(id) >= d.nodes.size() || !at(d, id).alive) fail(name(id) + " does not exist");
}

void check_point(const Eigen::Vector3d& p, const std::string& what) {
  if (!p.allFinite()) fail(what + " is not a finite point");
}

int part_root(const SkeletonDraft& d, int id) {
  while (at(d, id).parent >= 0) id = at(d, id).parent;
  return id;
}

bool is_end(const SkeletonDraft& d, int id) {
  const auto& n = at(d, id);
  return n.parent < 0 ? n.children.size() <= 1 : n.children.empty();
}

void require_end(const SkeletonDraft& d, int id) {
  if (!is_end(d, id)) {
    const auto& n = at(d, id);
    const std::size_t degree = n.children.size() + (n.parent >= 0 ? 1 : 0);
    fail(name(id) + " is not an end point (it has " + std::to_string(degree) + " neighbours)");
  }
}

void unlink(SkeletonDraft& d, int id) {
  const int p = at(d, id).parent;
  if (p < 0) return;
  auto& ch = at(d, p).children;
  ch.erase(std::remove(ch.begin(), ch.end(), id), ch.end());
  at(d, id).parent = -1;
}

void link(SkeletonDraft& d, int child, int parent) {
  at(d, child).parent = parent;
  at(d, parent).children.push_back(child);
}

// Makes `id` the root of its part by reversing the parent links on its path to the old root.
void reroot(SkeletonDraft& d, int id) {
  std::vector<int> path{id};
  while (at(d, path.back()).parent >= 0) path.push_back(at(d, path.back()).parent);
  for (std::size_t k = path.size() - 1; k > 0; --k) {
    unlink(d, path[k - 1]);
    link(d, path[k], path[k - 1]);
  }
}

void remove_subtree(SkeletonDraft& d, int id) {
  unlink(d, id);
  std::vector<int> stack{id};
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    auto& n = at(d, v);
    n.alive = false;
    for (int c : n.children) stack.push_back(c);
    n.children.clear();
  }
}

int add_node(SkeletonDraft& d, const Eigen::Vector4d& p) {
  DraftNode n;
  n.position = p.head<3>();
  n.radius = p[3];
  d.nodes.push_back(n);
  return static_cast<int>(d.nodes.size()) - 1;
}

}  // namespace

SkeletonDraft make_draft(const Skeleton& s) {
  SkeletonDraft d;
  d.root = s.root();
  d.up = s.up();
  d.nodes.resize(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto& n = s.node(static_cast<int>(i));
    d.nodes[i].position = n.position;
    d.nodes[i].radius = n.radius;
    d.nodes[i].parent = n.parent;
    d.nodes[i].children = n.children;
  }
  return d;
}

Skeleton draft_to_skeleton(const SkeletonDraft& d) {
  for (std::size_t i = 0; i < d.nodes.size(); ++i) {
    const auto& n = d.nodes[i];
    if (n.alive && n.parent < 0 && static_cast<int>(i) != d.root) {
      fail(name(static_cast<int>(i)) + " and the nodes beyond it were cut off by split and are not connected again; "
           "connect or delete them");
    }
  }
  if (d.root < 0 || !at(d, d.root).alive) fail("the skeleton has no nodes left");
  Skeleton s;
  std::vector<int> id(d.nodes.size(), -1);
  std::vector<int> stack{d.root};
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    const auto& n = at(d, v);
    id[static_cast<std::size_t>(v)] = s.add_node(n.position, n.radius, n.parent < 0 ? -1 : id[static_cast<std::size_t>(n.parent)]);
    for (auto it = n.children.rbegin(); it != n.children.rend(); ++it) stack.push_back(*it);
  }
  s.set_up(d.up);
  return s;
}

SkeletonDraft drag_node(const SkeletonDraft& in, int node, const Eigen::Vector3d& to) {
  check(in, node);
  check_point(to, "\"to\"");
  SkeletonDraft d = in;
  at(d, node).position = to;
  return d;
}

SkeletonDraft bend(const SkeletonDraft& in, int node, const Eigen::Vector3d& to, double falloff) {
  check(in, node);
  check_point(to, "\"to\"");
  if (!(falloff > 0) || !std::isfinite(falloff)) fail("falloff must be a positive distance in metres");
  SkeletonDraft d = in;
  const Eigen::Vector3d offset = to - in.nodes[static_cast<std::size_t>(node)].position;
  // Dijkstra along the tree from `node`, up to `falloff`.
  std::vector<double> s(d.nodes.size(), std::numeric_limits<double>::infinity());
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> heap;
  s[static_cast<std::size_t>(node)] = 0;
  heap.push({0.0, node});
  while (!heap.empty()) {
    const auto [dist, v] = heap.top();
    heap.pop();
    if (dist > s[static_cast<std::size_t>(v)]) continue;
    std::vector<int> nb = at(in, v).children;
    if (at(in, v).parent >= 0) nb.push_back(at(in, v).parent);
    for (int u : nb) {
      const double nd = dist + (at(in, u).position - at(in, v).position).norm();
      if (nd < falloff && nd < s[static_cast<std::size_t>(u)]) {
        s[static_cast<std::size_t>(u)] = nd;
        heap.push({nd, u});
      }
    }
  }
  for (std::size_t i = 0; i < d.nodes.size(); ++i) {
    if (!std::isfinite(s[i])) continue;
    const double w = 0.5 * (1.0 + std::cos(std::numbers::pi * s[i] / falloff));
    d.nodes[i].position += w * offset;
  }
  return d;
}

SkeletonDraft connect(const SkeletonDraft& in, int a, int b) {
  check(in, a);
  check(in, b);
  if (a == b) fail("cannot connect " + name(a) + " to itself");
  require_end(in, a);
  require_end(in, b);
  const int ra = part_root(in, a), rb = part_root(in, b);
  if (ra == rb) {
    fail("connecting " + std::to_string(a) + " and " + std::to_string(b) +
         " would create a cycle (both are in the same tree; split one of them off first)");
  }
  SkeletonDraft d = in;
  if (rb == d.root) std::swap(a, b);  // b's part is the one that moves
  reroot(d, b);
  link(d, b, a);
  return d;
}

SkeletonDraft extend(const SkeletonDraft& in, int node, const std::vector<Eigen::Vector4d>& points) {
  check(in, node);
  require_end(in, node);
  if (points.empty()) fail("\"points\" is empty");
  for (std::size_t k = 0; k < points.size(); ++k) {
    if (!points[k].allFinite()) fail("point " + std::to_string(k + 1) + " is not finite");
    if (points[k][3] < 0) fail("point " + std::to_string(k + 1) + " has a negative radius");
  }
  SkeletonDraft d = in;
  int prev = node;
  for (const auto& p : points) {
    const int id = add_node(d, p);
    link(d, id, prev);
    prev = id;
  }
  // From a root the new chain leads outward: the last point becomes the part's root.
  if (at(in, node).parent < 0) {
    reroot(d, prev);
    if (d.root == node) d.root = prev;
  }
  return d;
}

SkeletonDraft split(const SkeletonDraft& in, int node) {
  check(in, node);
  if (at(in, node).parent < 0) fail(name(node) + " is a root: there is no curve above it to cut");
  SkeletonDraft d = in;
  unlink(d, node);
  return d;
}

SkeletonDraft trim(const SkeletonDraft& in, int node) {
  check(in, node);
  SkeletonDraft d = in;
  const std::vector<int> kids = at(d, node).children;
  for (int c : kids) remove_subtree(d, c);
  return d;
}

SkeletonDraft delete_curve(const SkeletonDraft& in, int node) {
  check(in, node);
  int cur = node;
  while (at(in, cur).parent >= 0 && at(in, at(in, cur).parent).children.size() == 1) cur = at(in, cur).parent;
  if (at(in, cur).parent < 0 && cur == in.root) {
    fail(name(node) + " is on the stem below the first junction: deleting its curve would delete the whole skeleton "
         "(use trim)");
  }
  SkeletonDraft d = in;
  remove_subtree(d, cur);
  return d;
}

namespace {

int get_node(const nlohmann::json& e, const char* key) {
  if (!e.contains(key)) fail(std::string("missing \"") + key + "\"");
  const auto& v = e[key];
  if (!v.is_number_integer()) fail(std::string("\"") + key + "\" must be a node id (an integer)");
  const auto id = v.get<long long>();
  if (id < 0 || id > std::numeric_limits<int>::max()) fail(name(static_cast<int>(std::clamp<long long>(id, -1, 0))) + " does not exist");
  return static_cast<int>(id);
}

Eigen::Vector3d get_point(const nlohmann::json& e, const char* key) {
  if (!e.contains(key)) fail(std::string("missing \"") + key + "\"");
  const auto& v = e[key];
  if (!v.is_array() || v.size() != 3) fail(std::string("\"") + key + "\" must be [x, y, z]");
  Eigen::Vector3d p;
  for (std::size_t k = 0; k < 3; ++k) {
    if (!v[k].is_number()) fail(std::string("\"") + key + "\" must be [x, y, z]");
    p[static_cast<int>(k)] = v[k].get<double>();
  }
  return p;
}

}  // namespace

SkeletonDraft apply_edits(const Skeleton& skeleton, const nlohmann::json& script, const std::string& script_name) {
  if (!script.is_object() || !script.contains("edits") || !script["edits"].is_array()) {
    throw InputError(script_name, "expected {\"edits\": [...]}");
  }
  SkeletonDraft d = make_draft(skeleton);
  const auto& edits = script["edits"];
  for (std::size_t i = 0; i < edits.size(); ++i) {
    const auto& e = edits[i];
    const std::string label = "edit " + std::to_string(i + 1);
    if (!e.is_object() || !e.contains("op") || !e["op"].is_string()) {
      throw InputError(script_name, label + ": missing \"op\"");
    }
    const std::string op = e["op"].get<std::string>();
    try {
      if (op == "drag") {
        d = drag_node(d, get_node(e, "node"), get_point(e, "to"));
      } else if (op == "bend") {
        if (!e.contains("falloff") || !e["falloff"].is_number()) fail("missing \"falloff\" (metres)");
        d = bend(d, get_node(e, "node"), get_point(e, "to"), e["falloff"].get<double>());
      } else if (op == "connect") {
        d = connect(d, get_node(e, "a"), get_node(e, "b"));
      } else if (op == "extend") {
        const int node = get_node(e, "node");
        check(d, node);
        if (!e.contains("points") || !e["points"].is_array()) fail("missing \"points\" ([[x, y, z, radius], ...])");
        std::vector<Eigen::Vector4d> pts;
        for (const auto& p : e["points"]) {
          if (!p.is_array() || (p.size() != 3 && p.size() != 4)) fail("each point must be [x, y, z] or [x, y, z, radius]");
          Eigen::Vector4d q(0, 0, 0, at(d, node).radius);  // radius defaults to the end node's
          for (std::size_t k = 0; k < p.size(); ++k) {
            if (!p[k].is_number()) fail("each point must be [x, y, z] or [x, y, z, radius]");
            q[static_cast<int>(k)] = p[k].get<double>();
          }
          pts.push_back(q);
        }
        d = extend(d, node, pts);
      } else if (op == "split") {
        d = split(d, get_node(e, "node"));
      } else if (op == "trim") {
        d = trim(d, get_node(e, "node"));
      } else if (op == "delete") {
        d = delete_curve(d, get_node(e, "node"));
      } else {
        throw InputError(script_name, label + ": unknown op '" + op +
                                          "' (expected drag, bend, connect, extend, split, trim or delete)");
      }
    } catch (const InputError& err) {
      if (err.file() == script_name) throw;
      throw InputError(script_name, label + " (" + op + "): " + err.detail());
    }
  }
  return d;
}

Skeleton apply_edit_script(const Skeleton& skeleton, const nlohmann::json& script, const std::string& script_name) {
  const SkeletonDraft d = apply_edits(skeleton, script, script_name);
  try {
    return draft_to_skeleton(d);
  } catch (const InputError& err) {
    throw InputError(script_name, "after the last edit: " + err.detail());
  }
}

Skeleton apply_edit_file(const Skeleton& skeleton, const std::string& script_path) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(script_path);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(bytes.begin(), bytes.end());
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(script_path, std::string("not valid JSON: ") + e.what());
  }
  return apply_edit_script(skeleton, j, script_path);
}

}  // namespace treerecon

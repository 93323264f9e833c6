#include "treerecon/core/skeleton.h"

#include <algorithm>
#include <cmath>

#include "treerecon/core/error.h"

namespace treerecon {

namespace {
std::string node_name(std::size_t i) { return "node " + std::to_string(i); }
}  // namespace

Skeleton Skeleton::from_parents(const std::vector<Eigen::Vector3d>& positions,
                                const std::vector<double>& radii, const std::vector<int>& parents,
                                const std::string& source) {
  const std::size_t n = positions.size();
  if (n == 0) throw InputError(source, "skeleton has no nodes");
  if (radii.size() != n || parents.size() != n) {
    throw InputError(source, "positions, radii and parents differ in length");
  }
  int root = -1;
  for (std::size_t i = 0; i < n; ++i) {
    if (!positions[i].allFinite()) throw InputError(source, node_name(i) + ": position is not finite");
    if (!std::isfinite(radii[i])) throw InputError(source, node_name(i) + ": radius is not finite");
    if (radii[i] < 0) {
      throw InputError(source, node_name(i) + ": negative radius " + std::to_string(radii[i]));
    }
    const int p = parents[i];
    if (p == -1) {
      if (root != -1) {
        throw InputError(source, "several roots: " + node_name(static_cast<std::size_t>(root)) +
                                     " and " + node_name(i) + " both have parent -1");
      }
      root = static_cast<int>(i);
    } else if (p < 0 || static_cast<std::size_t>(p) >= n) {
      throw InputError(source, node_name(i) + ": parent " + std::to_string(p) + " does not exist");
    } else if (static_cast<std::size_t>(p) == i) {
      throw InputError(source, node_name(i) + " is its own parent");
    }
  }
  if (root == -1) throw InputError(source, "no root (no node has parent -1): the graph has a cycle");

  Skeleton s;
  s.nodes_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    s.nodes_[i].position = positions[i];
    s.nodes_[i].radius = radii[i];
    s.nodes_[i].parent = parents[i];
    if (parents[i] >= 0) s.nodes_[static_cast<std::size_t>(parents[i])].children.push_back(static_cast<int>(i));
  }
  s.root_ = root;
  // Every node must be reachable from the root; the unreachable ones sit on a cycle.
  const std::vector<int> order = s.preorder();
  if (order.size() != n) {
    std::vector<bool> seen(n, false);
    for (int id : order) seen[static_cast<std::size_t>(id)] = true;
    const auto it = std::find(seen.begin(), seen.end(), false);
    throw InputError(source, "cycle in the parent links through " +
                                 node_name(static_cast<std::size_t>(it - seen.begin())));
  }
  return s;
}

int Skeleton::add_node(const Eigen::Vector3d& position, double radius, int parent) {
  if (parent == -1) {
    if (root_ != -1) throw InternalError("Skeleton::add_node", "a second root");
  } else if (parent < 0 || static_cast<std::size_t>(parent) >= nodes_.size()) {
    throw InternalError("Skeleton::add_node", "parent " + std::to_string(parent) + " does not exist");
  }
  const int id = static_cast<int>(nodes_.size());
  SkeletonNode node;
  node.position = position;
  node.radius = radius;
  node.parent = parent;
  nodes_.push_back(std::move(node));
  if (parent == -1) {
    root_ = id;
  } else {
    nodes_[static_cast<std::size_t>(parent)].children.push_back(id);
  }
  return id;
}

void Skeleton::validate(const std::string& source) const {
  if (nodes_.empty()) throw InputError(source, "skeleton has no nodes");
  std::vector<Eigen::Vector3d> pos;
  std::vector<double> rad;
  std::vector<int> par;
  pos.reserve(nodes_.size());
  for (const auto& n : nodes_) {
    pos.push_back(n.position);
    rad.push_back(n.radius);
    par.push_back(n.parent);
  }
  // Rebuilding from the parent array runs every check; children must agree with it.
  const Skeleton rebuilt = from_parents(pos, rad, par, source);
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    auto a = nodes_[i].children;
    auto b = rebuilt.nodes_[i].children;
    std::sort(a.begin(), a.end());
    std::sort(b.begin(), b.end());
    if (a != b) throw InputError(source, node_name(i) + ": child list disagrees with the parent links");
  }
}

std::vector<int> Skeleton::preorder() const {
  std::vector<int> order;
  if (root_ < 0) return order;
  order.reserve(nodes_.size());
  std::vector<int> stack{root_};
  std::vector<bool> seen(nodes_.size(), false);
  while (!stack.empty()) {
    const int id = stack.back();
    stack.pop_back();
    if (seen[static_cast<std::size_t>(id)]) continue;  // guards against corrupt child lists
    seen[static_cast<std::size_t>(id)] = true;
    order.push_back(id);
    const auto& ch = node(id).children;
    for (auto it = ch.rbegin(); it != ch.rend(); ++it) stack.push_back(*it);
  }
  return order;
}

std::vector<Branch> Skeleton::axes() const {
  std::vector<Branch> result;
  if (root_ < 0) return result;
  // Subtree length, children before parents (reverse preorder).
  const std::vector<int> order = preorder();
  std::vector<double> subtree(nodes_.size(), 0.0);
  for (auto it = order.rbegin(); it != order.rend(); ++it) {
    const auto& n = node(*it);
    for (int c : n.children) {
      subtree[static_cast<std::size_t>(*it)] +=
          subtree[static_cast<std::size_t>(c)] + (node(c).position - n.position).norm();
    }
  }
  auto main_child = [&](int id) {
    const auto& ch = node(id).children;
    int best = ch.front();
    auto key = [&](int c) {
      return subtree[static_cast<std::size_t>(c)] + (node(c).position - node(id).position).norm();
    };
    for (int c : ch) {
      const double kc = key(c), kb = key(best);
      if (kc > kb + 1e-12 || (std::abs(kc - kb) <= 1e-12 && node(c).radius > node(best).radius)) best = c;
    }
    return best;
  };
  struct Start {
    int from;        // first node of the axis (a junction, or the root)
    int first_child; // -1 for the root axis
    int order;
    int parent_branch;
  };
  std::vector<Start> pending{{root_, -1, 0, -1}};
  while (!pending.empty()) {
    const Start s = pending.back();
    pending.pop_back();
    Branch b;
    b.order = s.order;
    b.parent_branch = s.parent_branch;
    b.nodes.push_back(s.from);
    int cur = s.first_child;
    if (cur >= 0) b.nodes.push_back(cur);
    else cur = s.from;
    const int index = static_cast<int>(result.size());
    while (!node(cur).children.empty()) {
      const int next = main_child(cur);
      for (int c : node(cur).children) {
        if (c != next) pending.push_back({cur, c, s.order + 1, index});
      }
      b.nodes.push_back(next);
      cur = next;
    }
    result.push_back(std::move(b));
  }
  return result;
}

std::vector<Branch> Skeleton::branches() const {
  std::vector<Branch> result;
  if (root_ < 0) return result;
  // Order of each edge (child node) from the axes.
  std::vector<int> edge_order(nodes_.size(), 0);
  for (const auto& a : axes()) {
    for (std::size_t k = 1; k < a.nodes.size(); ++k) edge_order[static_cast<std::size_t>(a.nodes[k])] = a.order;
  }
  struct Start {
    int from;
    int child;
    int parent_branch;
  };
  std::vector<Start> pending;
  if (node(root_).children.empty()) {
    Branch b;
    b.nodes = {root_};
    result.push_back(b);
    return result;
  }
  for (auto it = node(root_).children.rbegin(); it != node(root_).children.rend(); ++it) {
    pending.push_back({root_, *it, -1});
  }
  while (!pending.empty()) {
    const Start s = pending.back();
    pending.pop_back();
    Branch b;
    b.parent_branch = s.parent_branch;
    b.order = edge_order[static_cast<std::size_t>(s.child)];
    b.nodes = {s.from, s.child};
    int cur = s.child;
    while (node(cur).children.size() == 1) {
      cur = node(cur).children.front();
      b.nodes.push_back(cur);
    }
    const int index = static_cast<int>(result.size());
    result.push_back(std::move(b));
    const auto& ch = node(cur).children;
    for (auto it = ch.rbegin(); it != ch.rend(); ++it) pending.push_back({cur, *it, index});
  }
  return result;
}

int Skeleton::tip_count() const {
  int n = 0;
  for (const auto& node : nodes_) n += node.children.empty() ? 1 : 0;
  return n;
}

int Skeleton::junction_count() const {
  int n = 0;
  for (const auto& node : nodes_) n += node.children.size() >= 2 ? 1 : 0;
  return n;
}

double Skeleton::total_length() const {
  double len = 0;
  for (const auto& n : nodes_) {
    if (n.parent >= 0) len += (n.position - node(n.parent).position).norm();
  }
  return len;
}

int Skeleton::max_order() const {
  int m = 0;
  for (const auto& a : axes()) m = std::max(m, a.order);
  return m;
}

Aabb3d Skeleton::bounds() const {
  Aabb3d box;
  for (const auto& n : nodes_) box.extend(n.position);
  return box;
}

}  // namespace treerecon

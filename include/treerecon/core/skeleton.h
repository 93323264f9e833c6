#pragma once
// A rooted branch skeleton: nodes with a position and a radius, each with one parent (the root
// has parent -1). Built either node by node (which cannot create a cycle) or from a parent
// array read from a file (validated: one root, no cycles, finite values, radius >= 0).
#include <string>
#include <vector>

#include "treerecon/core/types.h"

namespace treerecon {

struct SkeletonNode {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double radius = 0.0;
  int parent = -1;
  std::vector<int> children;
};

// A chain of node ids, first to last, following parent -> child links.
struct Branch {
  std::vector<int> nodes;
  int order = 0;           // 0 for the stem; +1 for each lateral branching
  int parent_branch = -1;  // index into the same list, -1 for the first
};

class Skeleton {
 public:
  Skeleton() = default;

  // Builds from parallel arrays; parent[i] is an index into the arrays or -1 for the root.
  // Throws InputError naming `source` and the node at fault.
  static Skeleton from_parents(const std::vector<Eigen::Vector3d>& positions,
                               const std::vector<double>& radii, const std::vector<int>& parents,
                               const std::string& source);

  // Adds a node; parent must be an existing node, or -1 for the root (only once).
  int add_node(const Eigen::Vector3d& position, double radius, int parent);

  std::size_t size() const noexcept { return nodes_.size(); }
  bool empty() const noexcept { return nodes_.empty(); }
  const std::vector<SkeletonNode>& nodes() const noexcept { return nodes_; }
  const SkeletonNode& node(int i) const { return nodes_[static_cast<std::size_t>(i)]; }
  SkeletonNode& node(int i) { return nodes_[static_cast<std::size_t>(i)]; }
  int root() const noexcept { return root_; }

  UpAxis up() const noexcept { return up_; }
  void set_up(UpAxis up) noexcept { up_ = up; }

  // Checks one root, parent/child links agree, no cycles, finite positions, radius >= 0.
  void validate(const std::string& source) const;

  // Node ids in depth-first order from the root (parents before children).
  std::vector<int> preorder() const;

  // Chains between junctions (nodes with 2+ children), the root and tips. Each chain starts
  // at its junction (or the root) and ends at the next junction or tip. Orders follow the
  // axes below.
  std::vector<Branch> branches() const;

  // Axes (Gravelius ordering): from the root, each junction continues the current axis into
  // the child whose subtree holds the most length (ties: the larger radius); the other
  // children start new axes of order + 1, whose first node is the junction. Axes cover
  // every edge once. Used by the tube mesher so the stem is one smooth tube.
  std::vector<Branch> axes() const;

  int tip_count() const;
  int junction_count() const;
  double total_length() const;
  int max_order() const;
  Aabb3d bounds() const;

 private:
  std::vector<SkeletonNode> nodes_;
  int root_ = -1;
  UpAxis up_ = UpAxis::Z;
};

}  // namespace treerecon

#pragma once
// Skeleton editing: the operations of the skeleton editor as pure functions, and a JSON script
// that applies them in order (`treerecon edit`, docs/skeleton.md "Editing").
//
// An edit works on a SkeletonDraft: the skeleton's nodes under stable ids (the node indices of
// the skeleton it was made from; nodes added later get the next free ids) plus parts that
// `split` cut off, which float until `connect` attaches them again or `delete` removes them.
// A Skeleton is one rooted tree, so a draft with floating parts cannot become a Skeleton.
// Every function validates its arguments and throws InputError("edit", "<what is wrong>").
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "treerecon/core/skeleton.h"

namespace treerecon {

struct DraftNode {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double radius = 0.0;
  int parent = -1;  // -1: the root of the main tree or of a floating part
  std::vector<int> children;
  bool alive = true;
};

struct SkeletonDraft {
  std::vector<DraftNode> nodes;  // index = stable id
  int root = -1;                 // root of the main tree
  UpAxis up = UpAxis::Z;
};

SkeletonDraft make_draft(const Skeleton& skeleton);
// Renumbers nodes 0.. in depth-first order. Throws InputError("edit", ...) while parts float.
Skeleton draft_to_skeleton(const SkeletonDraft& draft);

// Moves one node.
SkeletonDraft drag_node(const SkeletonDraft& d, int node, const Eigen::Vector3d& to);
// Moves `node` to `to`; nodes of the same tree within path distance `falloff` (metres, along
// the skeleton) move by the same offset times w = (1 + cos(pi s / falloff)) / 2 (s = their
// path distance), so the curve bends smoothly.
SkeletonDraft bend(const SkeletonDraft& d, int node, const Eigen::Vector3d& to, double falloff);
// Joins two end points (tips, or a root with at most one child) of *different* trees: the
// tree that does not hold the main root (or b's, if neither does) is re-rooted at its end
// point and hung below the other end point. Two ends of the same tree would close a cycle.
SkeletonDraft connect(const SkeletonDraft& d, int a, int b);
// Appends a chain of new nodes (x, y, z, radius) after the end point `node`. Extending the
// main root moves the root to the last new point.
SkeletonDraft extend(const SkeletonDraft& d, int node, const std::vector<Eigen::Vector4d>& points);
// Cuts the curve between `node` and its parent: `node` and everything beyond float as a
// separate part until connected or deleted.
SkeletonDraft split(const SkeletonDraft& d, int node);
// Removes everything beyond `node`; `node` becomes a tip.
SkeletonDraft trim(const SkeletonDraft& d, int node);
// Removes the curve holding `node`, from the junction where it starts to its tip, with every
// sub-branch. The junction stays. A floating part is deleted whole if the curve reaches its
// root; for the main tree that is an error (it would delete the stem).
SkeletonDraft delete_curve(const SkeletonDraft& d, int node);

// {"edits": [{"op": "drag", "node": 12, "to": [x, y, z]}, ...]} applied in order. Errors are
// InputError(script, "edit 3 (connect): node 99 does not exist"), edits counted from 1;
// nothing is returned partially.
// The same, stopping at the draft (which may hold floating parts): the interactive editor
// (`treerecon view`) shows it after every edit.
SkeletonDraft apply_edits(const Skeleton& skeleton, const nlohmann::json& script, const std::string& script_name);
Skeleton apply_edit_script(const Skeleton& skeleton, const nlohmann::json& script, const std::string& script_name);
// Reads and parses the script file, then applies it.
Skeleton apply_edit_file(const Skeleton& skeleton, const std::string& script_path);

}  // namespace treerecon

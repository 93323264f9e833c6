#pragma once
// Branches as splines for engine-side spline meshes: the skeleton's axes (Skeleton::axes():
// point lists merged where they share connecting points, so the stem is one spline), each a
// list of control points with radii.
//
// SPLINES.json:
//   {"format": "treerecon-splines", "version": 1, "up": "Y", "units": "m",
//    "splines": [{"order": 0, "parent": -1, "parent_point": -1,
//                 "points": [[x, y, z, r], ...]}, ...]}
// order: 0 for the stem, +1 per branching; parent: index of the spline this one starts on (-1
// for the stem); parent_point: index into the parent's points of the shared first point.
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "treerecon/core/skeleton.h"

namespace treerecon {

struct Spline {
  int order = 0;
  int parent = -1;
  int parent_point = -1;
  std::vector<Eigen::Vector4d> points;  // x, y, z, radius
};

std::vector<Spline> skeleton_splines(const Skeleton& skeleton);
nlohmann::json splines_to_json(const std::vector<Spline>& splines);
// Written atomically; throws IoError.
void write_splines(const std::string& path, const Skeleton& skeleton);

}  // namespace treerecon

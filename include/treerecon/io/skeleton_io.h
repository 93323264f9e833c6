#pragma once
// Skeleton files.
//   .json {"nodes": [{"id": 0, "parent": -1, "position": [x, y, z], "radius": r}, ...]}
//         ids are any distinct integers; parent -1 marks the root. Optional top-level
//         "up": "z" (default) or "y".
//   .ply  vertices x y z radius (radius optional, 0 when absent) and an `edge` element
//         (vertex1 vertex2), which CloudCompare and MeshLab display. The root is the lowest
//         node along the up axis unless a vertex property `parent` is present.
#include <string>

#include "treerecon/core/skeleton.h"

namespace treerecon {

Skeleton read_skeleton(const std::string& path);
void write_skeleton(const std::string& path, const Skeleton& skeleton);

}  // namespace treerecon

// TEMPORARY, branch `writers` only: stand-ins for the PLY functions that the `readers` branch
// implements, so this branch links on its own. Delete this file when merging; it must not ship.
#include "io/formats.h"

#include "treerecon/core/error.h"

namespace treerecon::io {

std::vector<Mesh> read_ply_meshes(const std::string&) { throw InternalError("ply", "pending merge"); }
Skeleton read_ply_skeleton(const std::string&) { throw InternalError("ply", "pending merge"); }
void write_ply_point_cloud(const std::string&, const PointCloud&) { throw InternalError("ply", "pending merge"); }
void write_ply_mesh(const std::string&, const Mesh&) { throw InternalError("ply", "pending merge"); }
void write_ply_skeleton(const std::string&, const Skeleton&) { throw InternalError("ply", "pending merge"); }

}  // namespace treerecon::io

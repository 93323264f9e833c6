#pragma once
// Mesh writers (and readers for `treerecon info`). The format follows the extension:
//   .glb  glTF 2.0 binary through tinygltf, one PBR material per Mesh material (bark, leaves),
//         each Mesh as its own node (LODs named <name>_LOD0.. in one file). glTF is Y-up: a
//         Z-up mesh is rotated in the root node, so the tree stands upright in Blender/engines.
//   .obj  OBJ + MTL beside it; one `o` object per Mesh, `usemtl` per material. Input frame kept.
//   .ply  binary PLY with normals, UVs and vertex colours; holds one mesh. Input frame kept.
// Large origins are kept in double precision (glb: root translation; obj/ply: written in
// double coordinates when the origin is not zero).
#include <string>
#include <vector>

#include "treerecon/core/mesh.h"

namespace treerecon {

void write_mesh(const std::string& path, const Mesh& mesh);
// Several meshes (for example levels of detail) in one file; .ply accepts only one.
void write_meshes(const std::string& path, const std::vector<Mesh>& meshes);

// Reads .ply, .obj or .glb into meshes (one per object / glTF mesh).
std::vector<Mesh> read_meshes(const std::string& path);

}  // namespace treerecon

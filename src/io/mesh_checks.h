#pragma once
// Checks shared by the mesh writers (internal to the io module).
#include <span>
#include <string>
#include <vector>

#include "treerecon/core/mesh.h"

namespace treerecon::io {

// Throws InputError naming `path` (and the mesh, when there are several or it has a name) if a
// mesh cannot be written faithfully: Mesh::validate failures, no triangles, non-finite origin,
// normals or UVs, material factors outside [0, 1], textures that are not PNG, or a material
// range naming a material that does not exist.
void check_meshes_for_writing(const std::string& path, std::span<const Mesh> meshes);

// "mesh 'tree_LOD1': " when a label helps, else "".
std::string mesh_label(std::span<const Mesh> meshes, std::size_t i);

// The writers behind write_glb_meshes / write_obj_meshes, on a span so that write_mesh(mesh)
// does not copy the mesh into a vector.
void write_glb_span(const std::string& path, std::span<const Mesh> meshes);
void write_obj_span(const std::string& path, std::span<const Mesh> meshes);

// True if `bytes` start with the 8-byte PNG signature.
bool is_png(const std::vector<std::uint8_t>& bytes);

}  // namespace treerecon::io

#pragma once
// Per-format readers and writers behind the dispatchers in point_cloud_io.cpp, mesh_io.cpp
// and skeleton_io.cpp (which choose by file extension). Internal to the io module.
#include <string>
#include <vector>

#include "treerecon/core/mesh.h"
#include "treerecon/core/point_cloud.h"
#include "treerecon/core/skeleton.h"

namespace treerecon::io {

// PLY (ply_*.cpp). Reading accepts ASCII and binary little/big endian with any property types.
std::vector<Mesh> read_ply_meshes(const std::string& path);
Skeleton read_ply_skeleton(const std::string& path);
void write_ply_point_cloud(const std::string& path, const PointCloud& cloud);
void write_ply_mesh(const std::string& path, const Mesh& mesh);
void write_ply_skeleton(const std::string& path, const Skeleton& skeleton);

// XYZ text (xyz_*.cpp).
void write_xyz_point_cloud(const std::string& path, const PointCloud& cloud);

// OBJ + MTL (obj_*.cpp).
std::vector<Mesh> read_obj_meshes(const std::string& path);
void write_obj_meshes(const std::string& path, const std::vector<Mesh>& meshes);

// glTF 2.0 binary (gltf_*.cpp).
std::vector<Mesh> read_glb_meshes(const std::string& path);
void write_glb_meshes(const std::string& path, const std::vector<Mesh>& meshes);

// Skeleton JSON (skeleton_json.cpp).
Skeleton read_json_skeleton(const std::string& path);
void write_json_skeleton(const std::string& path, const Skeleton& skeleton);

}  // namespace treerecon::io

#include "treerecon/io/mesh_io.h"

#include "io/formats.h"
#include "io/mesh_checks.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon {

namespace {

constexpr const char* kSupported = "supported: .glb, .obj, .ply";

[[noreturn]] void unknown_extension(const std::string& path, const std::string& ext) {
  if (ext.empty()) throw InputError(path, std::string("no file extension to choose a mesh format; ") + kSupported);
  throw InputError(path, "unknown mesh extension '." + ext + "'; " + kSupported);
}

void write_span(const std::string& path, std::span<const Mesh> meshes) {
  const std::string ext = file_extension(path);
  if (ext != "glb" && ext != "obj" && ext != "ply") unknown_extension(path, ext);
  if (ext == "ply" && meshes.size() > 1) {
    throw InputError(path, "PLY holds one mesh; write .glb or .obj for levels of detail");
  }
  io::check_meshes_for_writing(path, meshes);
  if (ext == "glb") {
    io::write_glb_span(path, meshes);
  } else if (ext == "obj") {
    io::write_obj_span(path, meshes);
  } else {
    io::write_ply_mesh(path, meshes.front());
  }
}

}  // namespace

void write_mesh(const std::string& path, const Mesh& mesh) { write_span(path, std::span<const Mesh>(&mesh, 1)); }

void write_meshes(const std::string& path, const std::vector<Mesh>& meshes) { write_span(path, meshes); }

std::vector<Mesh> read_meshes(const std::string& path) {
  const std::string ext = file_extension(path);
  if (ext == "glb") return io::read_glb_meshes(path);
  if (ext == "obj") return io::read_obj_meshes(path);
  if (ext == "ply") return io::read_ply_meshes(path);
  unknown_extension(path, ext);
}

}  // namespace treerecon

#include "treerecon/io/skeleton_io.h"

#include "io/formats.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon {

namespace {

constexpr const char* kSupported = "supported: .json, .ply";

[[noreturn]] void unknown_extension(const std::string& path, const std::string& ext) {
  if (ext.empty()) throw InputError(path, std::string("no file extension to choose a skeleton format; ") + kSupported);
  throw InputError(path, "unknown skeleton extension '." + ext + "'; " + kSupported);
}

}  // namespace

Skeleton read_skeleton(const std::string& path) {
  const std::string ext = file_extension(path);
  if (ext == "json") return io::read_json_skeleton(path);
  if (ext == "ply") return io::read_ply_skeleton(path);
  unknown_extension(path, ext);
}

void write_skeleton(const std::string& path, const Skeleton& skeleton) {
  const std::string ext = file_extension(path);
  if (ext != "json" && ext != "ply") unknown_extension(path, ext);
  // Validate before touching the disk, so a bad skeleton leaves no file (ids written = indices).
  skeleton.validate(path);
  if (ext == "json") {
    io::write_json_skeleton(path, skeleton);
  } else {
    io::write_ply_skeleton(path, skeleton);
  }
}

}  // namespace treerecon

// read_point_cloud / write_point_cloud: choose the format by extension.
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/las_writer.h"

#include <cmath>

#include "io/formats.h"
#include "io/mapped_file.h"
#include "io/readers.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon {

namespace io {

Eigen::Vector3d choose_origin(const Eigen::Vector3d& first) {
  if (!first.allFinite() || first.cwiseAbs().maxCoeff() <= 1e4) return Eigen::Vector3d::Zero();
  return Eigen::Vector3d(std::round(first.x()), std::round(first.y()), std::round(first.z()));
}

}  // namespace io

namespace {

enum class CloudFormat { Ply, Xyz, Las };

constexpr const char* kReadable = ".ply .xyz .txt .asc .csv .las .laz";

CloudFormat format_for_reading(const std::string& path) {
  const std::string ext = file_extension(path);
  if (ext == "ply") return CloudFormat::Ply;
  if (ext == "xyz" || ext == "txt" || ext == "asc" || ext == "csv") return CloudFormat::Xyz;
  if (ext == "las" || ext == "laz") return CloudFormat::Las;  // LAZ: the compression bit tells
  throw InputError(path, (ext.empty() ? std::string("no file extension") : "unknown point-cloud extension '." + ext + "'") +
                             " (supported: " + kReadable + ")");
}

}  // namespace

PointCloud read_point_cloud(const std::string& path, const ReadOptions& options, ReadStats* stats) {
  const CloudFormat format = format_for_reading(path);
  const io::MappedFile bytes(path);
  switch (format) {
    case CloudFormat::Ply: return io::parse_ply_point_cloud(bytes.data(), bytes.size(), path, options, stats);
    case CloudFormat::Xyz: return io::parse_xyz_point_cloud(bytes.data(), bytes.size(), path, options, stats);
    case CloudFormat::Las: return io::parse_las_point_cloud(bytes.data(), bytes.size(), path, options, stats);
  }
  throw InternalError(path, "unhandled point-cloud format");
}

PointCloud read_point_cloud(const std::string& path) { return read_point_cloud(path, ReadOptions{}); }

void write_point_cloud(const std::string& path, const PointCloud& cloud) {
  const std::string ext = file_extension(path);
  if (ext == "ply") return io::write_ply_point_cloud(path, cloud);
  if (ext == "xyz" || ext == "txt" || ext == "asc" || ext == "csv") return io::write_xyz_point_cloud(path, cloud);
  if (ext == "las") return write_las_point_cloud(path, cloud);
  throw InputError(path, (ext.empty() ? std::string("no file extension") : "cannot write point clouds as '." + ext + "'") +
                             " (supported: .ply .xyz .txt .asc .csv .las)");
}

}  // namespace treerecon

#include "treerecon/core/point_cloud.h"

#include <cmath>

#include "treerecon/core/error.h"

namespace treerecon {

void PointCloud::reserve(std::size_t n) { positions_.reserve(n); }

void PointCloud::clear() {
  positions_.clear();
  normals_.clear();
  colors_.clear();
  intensity_.clear();
}

void PointCloud::add_world(const Eigen::Vector3d& p) {
  positions_.push_back((p - origin_).cast<float>());
}

void PointCloud::set_origin(const Eigen::Vector3d& origin) {
  const Eigen::Vector3d shift = origin_ - origin;
  for (auto& p : positions_) p = (p.cast<double>() + shift).cast<float>();
  origin_ = origin;
}

Aabb3f PointCloud::bounds() const {
  Aabb3f box;
  for (const auto& p : positions_) box.extend(p);
  return box;
}

void PointCloud::filter(const std::vector<bool>& keep) {
  if (keep.size() != positions_.size()) {
    throw InternalError("PointCloud::filter", "mask size does not match the point count");
  }
  auto compact = [&keep](auto& v) {
    if (v.empty()) return;
    std::size_t out = 0;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (keep[i]) v[out++] = v[i];
    }
    v.resize(out);
  };
  compact(positions_);
  compact(normals_);
  compact(colors_);
  compact(intensity_);
}

void PointCloud::validate(const std::string& source) const {
  const std::size_t n = positions_.size();
  auto check_len = [&](std::size_t len, const char* what) {
    if (len != 0 && len != n) {
      throw InputError(source, std::string(what) + " count " + std::to_string(len) +
                                   " does not match the point count " + std::to_string(n));
    }
  };
  check_len(normals_.size(), "normal");
  check_len(colors_.size(), "colour");
  check_len(intensity_.size(), "intensity");
  if (!origin_.allFinite()) throw InputError(source, "origin is not finite");
  for (std::size_t i = 0; i < n; ++i) {
    if (!positions_[i].allFinite()) {
      throw InputError(source, "point " + std::to_string(i) + " has a non-finite coordinate");
    }
  }
}

}  // namespace treerecon

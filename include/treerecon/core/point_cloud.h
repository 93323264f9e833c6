#pragma once
// A point cloud. Positions are float, relative to a double-precision origin, so georeferenced
// coordinates (UTM easting ~ 5e5, northing ~ 5e6) keep sub-millimetre precision.
#include <string>
#include <vector>

#include "treerecon/core/types.h"

namespace treerecon {

class PointCloud {
 public:
  PointCloud() = default;

  std::size_t size() const noexcept { return positions_.size(); }
  bool empty() const noexcept { return positions_.empty(); }
  void reserve(std::size_t n);
  void clear();

  // Appends a point given in world coordinates (origin + relative).
  void add_world(const Eigen::Vector3d& p);

  const Eigen::Vector3d& origin() const noexcept { return origin_; }
  // Changes the origin and shifts positions so world coordinates stay the same.
  void set_origin(const Eigen::Vector3d& origin);
  Eigen::Vector3d world(std::size_t i) const { return origin_ + positions_[i].cast<double>(); }

  std::vector<Eigen::Vector3f>& positions() noexcept { return positions_; }
  const std::vector<Eigen::Vector3f>& positions() const noexcept { return positions_; }
  // Optional attributes: empty, or one entry per point.
  std::vector<Eigen::Vector3f>& normals() noexcept { return normals_; }
  const std::vector<Eigen::Vector3f>& normals() const noexcept { return normals_; }
  std::vector<Rgb8>& colors() noexcept { return colors_; }
  const std::vector<Rgb8>& colors() const noexcept { return colors_; }
  std::vector<float>& intensity() noexcept { return intensity_; }
  const std::vector<float>& intensity() const noexcept { return intensity_; }

  bool has_normals() const noexcept { return !normals_.empty(); }
  bool has_colors() const noexcept { return !colors_.empty(); }
  bool has_intensity() const noexcept { return !intensity_.empty(); }

  UpAxis up() const noexcept { return up_; }
  void set_up(UpAxis up) noexcept { up_ = up; }

  // Bounds of the relative positions (add origin() for world bounds).
  Aabb3f bounds() const;

  // Keeps the points whose flag is true, with their attributes, in order.
  void filter(const std::vector<bool>& keep);

  // Throws InputError (naming `source` and the first bad point) if an attribute has the wrong
  // length or a coordinate is not finite.
  void validate(const std::string& source) const;

 private:
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3f> positions_;
  std::vector<Eigen::Vector3f> normals_;
  std::vector<Rgb8> colors_;
  std::vector<float> intensity_;
  UpAxis up_ = UpAxis::Z;
};

}  // namespace treerecon

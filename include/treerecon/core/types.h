#pragma once
#include <array>
#include <cstdint>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace treerecon {

// Which axis points up in a data set. Scans (LAS, most PLY/XYZ) are Z-up; the single-view
// pipeline and glTF are Y-up.
enum class UpAxis : std::uint8_t { Y, Z };

using Rgb8 = std::array<std::uint8_t, 3>;
using Rgba8 = std::array<std::uint8_t, 4>;
using Aabb3f = Eigen::AlignedBox3f;
using Aabb3d = Eigen::AlignedBox3d;

}  // namespace treerecon

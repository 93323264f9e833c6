#pragma once
// Ray casting against tree meshes with Intel Embree 3 (Wald et al. 2014, "Embree: a kernel
// framework for efficient CPU ray tracing"): closest hits with the surface kind hit (bark,
// leaves, ground), for the simulated scanners and the shaded photos. Hits are exact
// ray-triangle intersections (Embree's robust mode), so results do not depend on the BVH or
// on the number of threads.
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "treerecon/core/mesh.h"

namespace treerecon::synth {

enum class Surface : std::uint8_t { None, Bark, Leaves, Ground };

struct CastRay {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // world
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();  // unit
  double t_max = std::numeric_limits<double>::infinity();
};

struct CastHit {
  double t = std::numeric_limits<double>::infinity();  // distance along the unit direction
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();     // unit geometric normal facing the ray
  Surface surface = Surface::None;
  std::uint32_t triangle = 0;                           // within its mesh group
  std::uint32_t tag = 0;                                // the tag its geometry was added with
  bool hit() const noexcept { return surface != Surface::None; }
};

class RayCaster {
 public:
  RayCaster();
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  // Adds the triangles of `meshes`; submeshes whose material is "leaves" are Surface::Leaves
  // (skipped unless include_leaves), everything else Surface::Bark.
  // Hits on them report `tag` (e.g. which tree of a plot was hit).
  void add_meshes(const std::vector<Mesh>& meshes, bool include_leaves = true, std::uint32_t tag = 0);
  // A square of side 2 * half_size at height z (Z-up world) centred on (cx, cy).
  void add_ground(double z, double half_size, double cx = 0.0, double cy = 0.0);
  // Any triangles (world coordinates, 3 indices each) of the given surface kind.
  void add_triangles(const std::vector<Eigen::Vector3d>& world, const std::vector<std::uint32_t>& indices,
                     Surface surface, std::uint32_t tag = 0);
  // Builds the BVH; call once after adding geometry and before casting.
  void commit();

  std::size_t triangle_count() const noexcept;

  CastHit intersect(const CastRay& ray) const;
  bool occluded(const CastRay& ray) const;
  // Parallel over rays (TBB); hits[i] answers rays[i].
  void intersect(const std::vector<CastRay>& rays, std::vector<CastHit>& hits) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace treerecon::synth

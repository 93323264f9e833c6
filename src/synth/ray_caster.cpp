#include "treerecon/synth/ray_caster.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <string>

#include "treerecon/core/error.h"

namespace treerecon::synth {

struct RayCaster::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  bool committed = false;
  bool have_origin = false;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // scene frame = world - origin (float precision near the tree)
  std::vector<Surface> surface_of;                   // by Embree geometry id
  std::vector<std::uint32_t> tag_of;                 // by Embree geometry id
  std::size_t triangles = 0;

  void check(const char* what) const {
    const RTCError e = rtcGetDeviceError(device);
    if (e != RTC_ERROR_NONE) throw InternalError("embree", std::string(what) + " failed (error " + std::to_string(e) + ")");
  }

  void add(const std::vector<Eigen::Vector3d>& world, const std::vector<std::uint32_t>& idx, Surface s, std::uint32_t tag = 0) {
    if (idx.empty()) return;
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), world.size()));
    auto* ix = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), idx.size() / 3));
    check("allocating geometry buffers");
    for (std::size_t i = 0; i < world.size(); ++i) {
      const Eigen::Vector3d p = world[i] - origin;
      v[3 * i] = static_cast<float>(p.x());
      v[3 * i + 1] = static_cast<float>(p.y());
      v[3 * i + 2] = static_cast<float>(p.z());
    }
    for (std::size_t i = 0; i < idx.size(); ++i) ix[i] = idx[i];
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    check("attaching geometry");
    if (surface_of.size() <= id) surface_of.resize(id + 1, Surface::None);
    surface_of[id] = s;
    if (tag_of.size() <= id) tag_of.resize(id + 1, 0);
    tag_of[id] = tag;
    triangles += idx.size() / 3;
    committed = false;
  }

  RTCRayHit make(const CastRay& r) const {
    RTCRayHit rh{};
    const Eigen::Vector3d o = r.origin - origin;
    rh.ray.org_x = static_cast<float>(o.x());
    rh.ray.org_y = static_cast<float>(o.y());
    rh.ray.org_z = static_cast<float>(o.z());
    rh.ray.dir_x = static_cast<float>(r.direction.x());
    rh.ray.dir_y = static_cast<float>(r.direction.y());
    rh.ray.dir_z = static_cast<float>(r.direction.z());
    rh.ray.tnear = 0.0f;
    rh.ray.tfar = static_cast<float>(std::min(r.t_max, 1e30));
    rh.ray.mask = 0xFFFFFFFFu;
    rh.ray.flags = 0;
    rh.ray.time = 0.0f;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    return rh;
  }

  CastHit result(const RTCRayHit& rh, const CastRay& r) const {
    CastHit h;
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
    h.t = rh.ray.tfar;
    h.surface = surface_of[rh.hit.geomID];
    h.triangle = rh.hit.primID;
    h.tag = tag_of[rh.hit.geomID];
    Eigen::Vector3d n(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
    const double len = n.norm();
    n = len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d(-r.direction);
    if (n.dot(r.direction) > 0) n = -n;
    h.normal = n;
    return h;
  }

  void require_committed() const {
    if (!committed) throw InternalError("RayCaster", "cast before commit()");
  }
};

RayCaster::RayCaster() : impl_(std::make_unique<Impl>()) {
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) throw InternalError("embree", "cannot create a device (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  impl_->check("creating the scene");
}

RayCaster::~RayCaster() {
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  if (impl_->device) rtcReleaseDevice(impl_->device);
}

void RayCaster::add_meshes(const std::vector<Mesh>& meshes, bool include_leaves, std::uint32_t tag) {
  for (const Mesh& m : meshes) {
    if (!impl_->have_origin) {
      impl_->origin = m.origin;
      impl_->have_origin = true;
    }
    std::vector<Eigen::Vector3d> world(m.positions.size());
    for (std::size_t i = 0; i < world.size(); ++i) world[i] = m.origin + m.positions[i].cast<double>();
    for (const Submesh& g : m.groups()) {
      const bool leaves = g.material < m.materials.size() && m.materials[g.material].name == "leaves";
      if (leaves && !include_leaves) continue;
      if (static_cast<std::size_t>(g.first_index) + g.index_count > m.indices.size()) {
        throw InputError(m.name.empty() ? "mesh" : m.name, "submesh outside the index list");
      }
      std::vector<std::uint32_t> idx(m.indices.begin() + g.first_index, m.indices.begin() + g.first_index + g.index_count);
      for (std::uint32_t i : idx) {
        if (i >= world.size()) throw InputError(m.name.empty() ? "mesh" : m.name, "index " + std::to_string(i) + " out of range");
      }
      idx.resize(idx.size() / 3 * 3);
      impl_->add(world, idx, leaves ? Surface::Leaves : Surface::Bark, tag);
    }
  }
}

void RayCaster::add_ground(double z, double half_size, double cx, double cy) {
  const std::vector<Eigen::Vector3d> v = {{cx - half_size, cy - half_size, z},
                                          {cx + half_size, cy - half_size, z},
                                          {cx + half_size, cy + half_size, z},
                                          {cx - half_size, cy + half_size, z}};
  impl_->add(v, {0, 1, 2, 0, 2, 3}, Surface::Ground);
}

void RayCaster::add_triangles(const std::vector<Eigen::Vector3d>& world, const std::vector<std::uint32_t>& indices,
                              Surface surface, std::uint32_t tag) {
  for (std::uint32_t i : indices) {
    if (i >= world.size()) throw InputError("triangles", "index " + std::to_string(i) + " out of range");
  }
  std::vector<std::uint32_t> idx(indices.begin(), indices.begin() + static_cast<std::ptrdiff_t>(indices.size() / 3 * 3));
  impl_->add(world, idx, surface, tag);
}

void RayCaster::commit() {
  rtcCommitScene(impl_->scene);
  impl_->check("building the BVH");
  impl_->committed = true;
}

std::size_t RayCaster::triangle_count() const noexcept { return impl_->triangles; }

CastHit RayCaster::intersect(const CastRay& ray) const {
  impl_->require_committed();
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh = impl_->make(ray);
  rtcIntersect1(impl_->scene, &ctx, &rh);
  return impl_->result(rh, ray);
}

bool RayCaster::occluded(const CastRay& ray) const {
  impl_->require_committed();
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay r = impl_->make(ray).ray;
  rtcOccluded1(impl_->scene, &ctx, &r);
  return r.tfar < 0.0f;  // Embree sets tfar = -inf on a hit
}

void RayCaster::intersect(const std::vector<CastRay>& rays, std::vector<CastHit>& hits) const {
  impl_->require_committed();
  hits.assign(rays.size(), CastHit{});
  constexpr std::size_t packet = 16;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, (rays.size() + packet - 1) / packet, 64),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      RTCIntersectContext ctx;
                      rtcInitIntersectContext(&ctx);
                      ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
                      for (std::size_t b = range.begin(); b != range.end(); ++b) {
                        const std::size_t lo = b * packet, hi = std::min(rays.size(), lo + packet);
                        for (std::size_t i = lo; i < hi; ++i) {
                          RTCRayHit rh = impl_->make(rays[i]);
                          rtcIntersect1(impl_->scene, &ctx, &rh);
                          hits[i] = impl_->result(rh, rays[i]);
                        }
                      }
                    });
}

}  // namespace treerecon::synth

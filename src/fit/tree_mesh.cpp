#include "treerecon/fit/tree_mesh.h"

#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/topologyDescriptor.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numbers>
#include <unordered_map>

#include <tbb/parallel_sort.h>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/error.h"
#include "treerecon/core/union_find.h"

namespace treerecon {

namespace {

// Welded id per vertex: identical float positions share an id (ids in first-seen order).
std::vector<std::uint32_t> weld(const Mesh& m, std::size_t& count) {
  const std::size_t n = m.positions.size();
  std::vector<std::uint32_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = static_cast<std::uint32_t>(i);
  auto less = [&](std::uint32_t a, std::uint32_t b) {
    const Eigen::Vector3f& p = m.positions[a];
    const Eigen::Vector3f& q = m.positions[b];
    if (p.x() != q.x()) return p.x() < q.x();
    if (p.y() != q.y()) return p.y() < q.y();
    if (p.z() != q.z()) return p.z() < q.z();
    return a < b;
  };
  tbb::parallel_sort(order.begin(), order.end(), less);  // a total order: any sort gives the same
  std::vector<std::uint32_t> first(n);  // representative (smallest index) per vertex
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t i = order[k];
    first[i] = (k > 0 && m.positions[order[k - 1]] == m.positions[i]) ? first[order[k - 1]] : i;
  }
  // Compact ids in vertex order so the result does not depend on the sort.
  std::vector<std::uint32_t> id(n, UINT32_MAX);
  count = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (first[i] == i) id[i] = static_cast<std::uint32_t>(count++);
  }
  for (std::size_t i = 0; i < n; ++i) id[i] = id[first[i]];
  return id;
}

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
}

struct EdgeUse {
  std::uint64_t key = 0;
  int count = 0;
  int forward = 0;  // uses as min -> max
};

// The undirected edges of the triangles (welded ids) with their use counts, sorted by key:
// every use as a (key, direction) pair, sorted (in parallel) and counted in runs, which is
// several times faster than a hash map on large meshes and gives the same counts.
class EdgeUses {
 public:
  EdgeUses(const Mesh& m, const std::vector<std::uint32_t>& w) {
    std::vector<std::uint64_t> uses;  // key << 1 | forward
    uses.reserve(m.indices.size());
    for (std::size_t t = 0; t + 2 < m.indices.size(); t += 3) {
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t a = w[m.indices[t + static_cast<std::size_t>(k)]];
        const std::uint32_t b = w[m.indices[t + static_cast<std::size_t>((k + 1) % 3)]];
        if (a == b) continue;  // degenerate triangle edge
        // The key is below 2^63 (ids below 2^31): room for the direction bit.
        uses.push_back(edge_key(a, b) << 1 | (a < b ? 1u : 0u));
      }
    }
    tbb::parallel_sort(uses.begin(), uses.end());
    for (std::size_t i = 0; i < uses.size(); ++i) {
      const std::uint64_t key = uses[i] >> 1;
      if (edges_.empty() || edges_.back().key != key) edges_.push_back({key, 0, 0});
      ++edges_.back().count;
      edges_.back().forward += static_cast<int>(uses[i] & 1u);
    }
  }
  const std::vector<EdgeUse>& edges() const { return edges_; }
  // The edge a-b, which must be one of the triangles'.
  const EdgeUse& at(std::uint32_t a, std::uint32_t b) const {
    const std::uint64_t key = edge_key(a, b);
    return *std::lower_bound(edges_.begin(), edges_.end(), key, [](const EdgeUse& e, std::uint64_t k) { return e.key < k; });
  }

 private:
  std::vector<EdgeUse> edges_;
};

}  // namespace

MeshTopology mesh_topology(const Mesh& m) {
  MeshTopology t;
  const std::vector<std::uint32_t> w = weld(m, t.vertices);
  const EdgeUses edges(m, w);
  for (const EdgeUse& u : edges.edges()) {
    if (u.count == 1) ++t.boundary_edges;
    else if (u.count > 2) ++t.non_manifold_edges;
    else if (u.forward != 1) ++t.inconsistent_edges;
  }
  UnionFind uf(t.vertices);
  std::vector<char> used(t.vertices, 0);
  for (std::size_t i = 0; i + 2 < m.indices.size(); i += 3) {
    const std::uint32_t a = w[m.indices[i]], b = w[m.indices[i + 1]], c = w[m.indices[i + 2]];
    uf.unite(a, b);
    uf.unite(b, c);
    used[a] = used[b] = used[c] = 1;
  }
  for (std::size_t v = 0; v < t.vertices; ++v) t.components += used[v] && uf.find(static_cast<std::uint32_t>(v)) == v;
  return t;
}

std::size_t close_boundaries(Mesh& m) {
  std::size_t nw = 0;
  const std::vector<std::uint32_t> w = weld(m, nw);
  std::vector<std::uint32_t> rep(nw, UINT32_MAX);
  for (std::size_t i = 0; i < w.size(); ++i) {
    if (rep[w[i]] == UINT32_MAX) rep[w[i]] = static_cast<std::uint32_t>(i);
  }
  const EdgeUses edges(m, w);
  // Boundary edges as directed a -> b (as their one triangle runs); the cap runs b -> a.
  std::unordered_map<std::uint32_t, std::uint32_t> next;
  std::vector<std::uint32_t> starts;
  for (std::size_t t = 0; t + 2 < m.indices.size(); t += 3) {
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = w[m.indices[t + static_cast<std::size_t>(k)]];
      const std::uint32_t b = w[m.indices[t + static_cast<std::size_t>((k + 1) % 3)]];
      if (a == b) continue;
      if (edges.at(a, b).count != 1) continue;
      if (next.emplace(a, b).second) starts.push_back(a);
    }
  }
  const bool has_uv = !m.uvs.empty(), has_n = !m.normals.empty(), has_c = !m.colors.empty();
  std::size_t loops = 0;
  std::vector<char> done(nw, 0);
  const std::size_t index_end = m.indices.size();
  for (std::uint32_t s : starts) {
    if (done[s]) continue;
    std::vector<std::uint32_t> loop;
    std::uint32_t v = s;
    while (!done[v]) {
      done[v] = 1;
      loop.push_back(v);
      const auto it = next.find(v);
      if (it == next.end()) break;
      v = it->second;
    }
    if (v != s || loop.size() < 3) continue;  // an open chain (non-manifold input): leave it
    Eigen::Vector3d c = Eigen::Vector3d::Zero(), newell = Eigen::Vector3d::Zero();
    for (std::size_t k = 0; k < loop.size(); ++k) {
      const Eigen::Vector3d p = m.positions[rep[loop[k]]].cast<double>();
      const Eigen::Vector3d q = m.positions[rep[loop[(k + 1) % loop.size()]]].cast<double>();
      c += p;
      newell += p.cross(q);
    }
    c /= static_cast<double>(loop.size());
    // A shallow cone (a tenth of the loop's radius) instead of a flat fan: laterals leaving one
    // junction have loops with the same centroid, which would otherwise weld into one vertex.
    double ring = 0;
    for (std::uint32_t lv : loop) ring += (m.positions[rep[lv]].cast<double>() - c).norm();
    ring /= static_cast<double>(loop.size());
    if (newell.norm() > 0) c -= 0.1 * ring * newell.normalized();
    // The loop runs as its triangles do; the cap runs the other way, so its normal is -newell.
    const Eigen::Vector3f nrm = newell.norm() > 0 ? Eigen::Vector3f((-newell.normalized()).cast<float>())
                                                  : Eigen::Vector3f::UnitZ();
    auto add_vertex = [&](const Eigen::Vector3f& p, std::uint32_t like) {
      m.positions.push_back(p);
      if (has_n) m.normals.push_back(nrm);
      if (has_uv) m.uvs.push_back(m.uvs[like]);
      if (has_c) m.colors.push_back(m.colors[like]);
      return static_cast<std::uint32_t>(m.positions.size() - 1);
    };
    const std::uint32_t centre = add_vertex(c.cast<float>(), rep[loop[0]]);
    const std::uint32_t first = static_cast<std::uint32_t>(m.positions.size());
    for (std::uint32_t lv : loop) add_vertex(m.positions[rep[lv]], rep[lv]);
    for (std::size_t k = 0; k < loop.size(); ++k) {
      const std::uint32_t a = first + static_cast<std::uint32_t>(k);
      const std::uint32_t b = first + static_cast<std::uint32_t>((k + 1) % loop.size());
      m.indices.insert(m.indices.end(), {b, a, centre});
    }
    ++loops;
  }
  // The caps join the last submesh (one material: bark).
  if (!m.submeshes.empty() && m.indices.size() > index_end) {
    m.submeshes.back().index_count += static_cast<std::uint32_t>(m.indices.size() - index_end);
  }
  return loops;
}

namespace {

namespace osd = OpenSubdiv::OPENSUBDIV_VERSION;

struct Vec3Primvar {
  float v[3];
  void Clear(void* = nullptr) { v[0] = v[1] = v[2] = 0.0f; }
  void AddWithWeight(const Vec3Primvar& s, float w) {
    v[0] += w * s.v[0];
    v[1] += w * s.v[1];
    v[2] += w * s.v[2];
  }
};

struct Vec2Primvar {
  float v[2];
  void Clear(void* = nullptr) { v[0] = v[1] = 0.0f; }
  void AddWithWeight(const Vec2Primvar& s, float w) {
    v[0] += w * s.v[0];
    v[1] += w * s.v[1];
  }
};

}  // namespace

Mesh subdivide_catmull_clark(const Mesh& in, int levels) {
  if (levels < 0 || levels > 4) throw InputError("--subdivide", "levels must be in [0, 4], got " + std::to_string(levels));
  if (levels == 0 || in.indices.empty()) return in;
  std::size_t nw = 0;
  const std::vector<std::uint32_t> w = weld(in, nw);
  std::vector<std::uint32_t> rep(nw, UINT32_MAX);
  for (std::size_t i = 0; i < w.size(); ++i) {
    if (rep[w[i]] == UINT32_MAX) rep[w[i]] = static_cast<std::uint32_t>(i);
  }
  // Degenerate triangles (two corners welded together) would break the topology: drop them.
  std::vector<int> verts, fvar;
  for (std::size_t t = 0; t + 2 < in.indices.size(); t += 3) {
    const std::uint32_t a = w[in.indices[t]], b = w[in.indices[t + 1]], c = w[in.indices[t + 2]];
    if (a == b || b == c || a == c) continue;
    for (int k = 0; k < 3; ++k) {
      verts.push_back(static_cast<int>(w[in.indices[t + static_cast<std::size_t>(k)]]));
      fvar.push_back(static_cast<int>(in.indices[t + static_cast<std::size_t>(k)]));
    }
  }
  const int faces = static_cast<int>(verts.size() / 3);
  std::vector<int> per_face(static_cast<std::size_t>(faces), 3);
  const bool has_uv = !in.uvs.empty();
  osd::Far::TopologyDescriptor desc;
  desc.numVertices = static_cast<int>(nw);
  desc.numFaces = faces;
  desc.numVertsPerFace = per_face.data();
  desc.vertIndicesPerFace = verts.data();
  osd::Far::TopologyDescriptor::FVarChannel channel;
  if (has_uv) {
    channel.numValues = static_cast<int>(in.uvs.size());
    channel.valueIndices = fvar.data();
    desc.numFVarChannels = 1;
    desc.fvarChannels = &channel;
  }
  osd::Sdc::Options sdc;
  sdc.SetVtxBoundaryInterpolation(osd::Sdc::Options::VTX_BOUNDARY_EDGE_ONLY);
  sdc.SetFVarLinearInterpolation(osd::Sdc::Options::FVAR_LINEAR_BOUNDARIES);
  using Factory = osd::Far::TopologyRefinerFactory<osd::Far::TopologyDescriptor>;
  std::unique_ptr<osd::Far::TopologyRefiner> refiner(
      Factory::Create(desc, Factory::Options(osd::Sdc::SCHEME_CATMARK, sdc)));
  if (!refiner) throw InputError(in.name.empty() ? "mesh" : in.name, "OpenSubdiv rejected the mesh topology");
  refiner->RefineUniform(osd::Far::TopologyRefiner::UniformOptions(levels));
  std::vector<Vec3Primvar> pv(static_cast<std::size_t>(refiner->GetNumVerticesTotal()));
  for (std::size_t v = 0; v < nw; ++v) {
    const Eigen::Vector3f& p = in.positions[rep[v]];
    pv[v] = {{p.x(), p.y(), p.z()}};
  }
  std::vector<Vec2Primvar> uv(has_uv ? static_cast<std::size_t>(refiner->GetNumFVarValuesTotal(0)) : 0);
  for (std::size_t i = 0; has_uv && i < in.uvs.size(); ++i) uv[i] = {{in.uvs[i].x(), in.uvs[i].y()}};
  osd::Far::PrimvarRefiner primvar(*refiner);
  Vec3Primvar* src = pv.data();
  Vec2Primvar* usrc = uv.data();
  for (int level = 1; level <= levels; ++level) {
    Vec3Primvar* dst = src + refiner->GetLevel(level - 1).GetNumVertices();
    primvar.Interpolate(level, src, dst);
    src = dst;
    if (has_uv) {
      Vec2Primvar* udst = usrc + refiner->GetLevel(level - 1).GetNumFVarValues(0);
      primvar.InterpolateFaceVarying(level, usrc, udst, 0);
      usrc = udst;
    }
  }
  const osd::Far::TopologyLevel& last = refiner->GetLevel(levels);
  Mesh out;
  out.name = in.name;
  out.origin = in.origin;
  out.up = in.up;
  out.materials = in.materials;
  // One output vertex per (vertex, uv value) pair; normals per position (smooth across seams).
  const int nlv = last.GetNumVertices();
  std::vector<Eigen::Vector3f> pos(static_cast<std::size_t>(nlv));
  for (int v = 0; v < nlv; ++v) pos[static_cast<std::size_t>(v)] = Eigen::Vector3f(src[v].v[0], src[v].v[1], src[v].v[2]);
  std::vector<Eigen::Vector3f> vnormal(static_cast<std::size_t>(nlv), Eigen::Vector3f::Zero());
  std::unordered_map<std::uint64_t, std::uint32_t> slot;
  std::vector<int> out_vertex_of;  // output vertex -> level vertex
  auto vertex = [&](int v, int f) {
    const std::uint64_t key = (static_cast<std::uint64_t>(v) << 32) | static_cast<std::uint32_t>(has_uv ? f : 0);
    const auto [it, fresh] = slot.emplace(key, static_cast<std::uint32_t>(out.positions.size()));
    if (fresh) {
      out.positions.push_back(pos[static_cast<std::size_t>(v)]);
      if (has_uv) out.uvs.emplace_back(usrc[f].v[0], usrc[f].v[1]);
      out_vertex_of.push_back(v);
    }
    return it->second;
  };
  for (int f = 0; f < last.GetNumFaces(); ++f) {
    const auto fv = last.GetFaceVertices(f);
    const auto fu = has_uv ? last.GetFaceFVarValues(f, 0) : fv;
    const int n = fv.size();
    std::array<std::uint32_t, 4> c{};
    for (int k = 0; k < n && k < 4; ++k) c[static_cast<std::size_t>(k)] = vertex(fv[k], fu[k]);
    // Catmull-Clark gives quads after the first level; split along the shorter diagonal.
    if (n == 4) {
      const float d02 = (pos[static_cast<std::size_t>(fv[0])] - pos[static_cast<std::size_t>(fv[2])]).squaredNorm();
      const float d13 = (pos[static_cast<std::size_t>(fv[1])] - pos[static_cast<std::size_t>(fv[3])]).squaredNorm();
      if (d02 <= d13) out.indices.insert(out.indices.end(), {c[0], c[1], c[2], c[0], c[2], c[3]});
      else out.indices.insert(out.indices.end(), {c[0], c[1], c[3], c[1], c[2], c[3]});
    } else if (n == 3) {
      out.indices.insert(out.indices.end(), {c[0], c[1], c[2]});
    }
    // Area-weighted face normal (Newell) onto the level vertices.
    Eigen::Vector3f nn = Eigen::Vector3f::Zero();
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector3f& p = pos[static_cast<std::size_t>(fv[k])];
      const Eigen::Vector3f& q = pos[static_cast<std::size_t>(fv[(k + 1) % n])];
      nn += p.cross(q);
    }
    for (int k = 0; k < n; ++k) vnormal[static_cast<std::size_t>(fv[k])] += nn;
  }
  out.normals.resize(out.positions.size());
  for (std::size_t i = 0; i < out.positions.size(); ++i) {
    const Eigen::Vector3f& nn = vnormal[static_cast<std::size_t>(out_vertex_of[i])];
    out.normals[i] = nn.norm() > 0 ? Eigen::Vector3f(nn.normalized()) : Eigen::Vector3f::UnitZ();
  }
  out.submeshes.push_back({0, 0, static_cast<std::uint32_t>(out.indices.size())});
  return out;
}

Mesh tree_mesh(const Skeleton& skeleton, const TreeMeshOptions& o) {
  if (o.subdivide < 0 || o.subdivide > 4) throw InputError("--subdivide", "levels must be in [0, 4], got " + std::to_string(o.subdivide));
  Skeleton sk = skeleton;
  if (o.subdivide > 0 && !sk.empty()) {
    // Enlarge each node's ring by the B-spline shrinkage of its axis' S-gon, so the limit
    // surface passes at the fitted radius.
    for (const Branch& axis : sk.axes()) {
      const std::size_t first = axis.parent_branch >= 0 ? 1 : 0;
      double r_max = 0;
      for (std::size_t k = first; k < axis.nodes.size(); ++k) r_max = std::max(r_max, skeleton.node(axis.nodes[k]).radius);
      const int s = radial_segments(r_max, o.tubes);
      const double f = 6.0 / (4.0 + 2.0 * std::cos(2.0 * std::numbers::pi / s));
      for (std::size_t k = first; k < axis.nodes.size(); ++k) sk.node(axis.nodes[k]).radius = skeleton.node(axis.nodes[k]).radius * f;
    }
  }
  Mesh m = mesh_skeleton(sk, o.tubes);
  close_boundaries(m);
  if (o.subdivide > 0) m = subdivide_catmull_clark(m, o.subdivide);
  return m;
}

Mesh error_map_mesh(const FitResult& fit, const TubeOptions& tubes, double* max_difference) {
  TubeOptions t = tubes;
  t.bark_texture = false;
  Mesh m = mesh_skeleton(fit.skeleton, t);
  close_boundaries(m);
  const Skeleton& sk = fit.skeleton;
  double dmax = 0;
  for (const FitSlice& s : fit.slices) {
    if (s.sampled) dmax = std::max(dmax, std::abs(s.direct_radius - s.swept_radius));
  }
  if (max_difference) *max_difference = dmax;
  std::vector<Eigen::Vector3f> nodes(sk.size());
  for (std::size_t i = 0; i < sk.size(); ++i) nodes[i] = (sk.node(static_cast<int>(i)).position - m.origin).cast<float>();
  KdTree tree(nodes);
  m.colors.resize(m.positions.size());
  std::vector<std::uint32_t> idx;
  std::vector<float> sq;
  for (std::size_t v = 0; v < m.positions.size(); ++v) {
    // The slice whose surface is nearest: least | |p - node| - r | among a few near nodes.
    const std::size_t k = tree.knn(m.positions[v], 6, idx, sq);
    std::size_t best = idx.empty() ? 0 : idx[0];
    double best_err = INFINITY;
    for (std::size_t j = 0; j < k; ++j) {
      const double err = std::abs(std::sqrt(static_cast<double>(sq[j])) - sk.node(static_cast<int>(idx[j])).radius);
      if (err < best_err) {
        best_err = err;
        best = idx[j];
      }
    }
    const FitSlice& s = fit.slices[best];
    if (!s.sampled) {
      m.colors[v] = {255, 255, 255, 255};
      continue;
    }
    const double u = dmax > 0 ? std::clamp(std::abs(s.direct_radius - s.swept_radius) / dmax, 0.0, 1.0) : 0.0;
    m.colors[v] = {static_cast<std::uint8_t>(std::lround(255 * u)), 0, static_cast<std::uint8_t>(std::lround(255 * (1 - u))), 255};
  }
  return m;
}

}  // namespace treerecon

#include "treerecon/eval/accuracy.h"

#include <algorithm>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <unordered_map>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/core/random.h"
#include "treerecon/core/union_find.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/io/qsm_io.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/mesh/tube_mesher.h"
#include "treerecon/skeleton/compare.h"

namespace treerecon {

namespace {

// The inverse of the glTF writer's Z-up -> Y-up turn (x, y, z) -> (x, z, -y).
Eigen::Vector3d y_up_to_z_up(const Eigen::Vector3d& p) { return {p.x(), -p.z(), p.y()}; }

void make_z_up(Mesh& m) {
  if (m.up == UpAxis::Z) return;
  m.origin = y_up_to_z_up(m.origin);
  for (auto& p : m.positions) p = y_up_to_z_up(p.cast<double>()).cast<float>();
  for (auto& n : m.normals) n = y_up_to_z_up(n.cast<double>()).cast<float>();
  m.up = UpAxis::Z;
}

void make_z_up(Skeleton& s) {
  if (s.up() == UpAxis::Z) return;
  for (std::size_t i = 0; i < s.size(); ++i) {
    auto& n = s.node(static_cast<int>(i));
    n.position = y_up_to_z_up(n.position);
  }
  s.set_up(UpAxis::Z);
}

// read_meshes returns glTF meshes as stored, without node transforms, marked Y-up. Our glTF
// writer stores Z-up meshes unchanged under a root node rotated -90 degrees about X; such
// files are Z-up as stored. Other node transforms are not applied (as in the reader).
std::vector<Mesh> read_meshes_z_up(const std::string& path) {
  std::vector<Mesh> meshes = read_meshes(path);
  if (file_extension(path) == "glb") {
    const std::vector<std::uint8_t> bytes = read_file_bytes(path);
    bool z_up_root = false;
    if (bytes.size() >= 20) {
      std::uint32_t len = 0;
      std::memcpy(&len, bytes.data() + 12, 4);
      if (len <= bytes.size() - 20) {
        const nlohmann::json j = nlohmann::json::parse(bytes.begin() + 20, bytes.begin() + 20 + len, nullptr, false);
        if (j.is_object() && j.contains("nodes") && j["nodes"].is_array()) {
          for (const auto& n : j["nodes"]) {
            if (!n.is_object() || !n.contains("rotation") || !n["rotation"].is_array() || n["rotation"].size() != 4) continue;
            const auto& r = n["rotation"];
            bool all = true;
            const double want[4] = {-std::sqrt(0.5), 0.0, 0.0, std::sqrt(0.5)};
            for (std::size_t k = 0; k < 4; ++k) all = all && r[k].is_number() && std::abs(r[k].get<double>() - want[k]) < 1e-6;
            z_up_root = z_up_root || all;
          }
        }
      }
    }
    if (z_up_root) {
      for (Mesh& m : meshes) m.up = UpAxis::Z;
    }
  }
  for (Mesh& m : meshes) make_z_up(m);
  return meshes;
}

bool is_leaf_group(const Mesh& m, const Submesh& g) {
  return g.material < m.materials.size() && m.materials[g.material].name == "leaves";
}

// The meshes without their "leaves" submeshes (vertices kept; unused ones are harmless).
std::vector<Mesh> without_leaves(const std::vector<Mesh>& meshes) {
  std::vector<Mesh> out;
  for (const Mesh& m : meshes) {
    Mesh b;
    b.name = m.name;
    b.origin = m.origin;
    b.up = m.up;
    b.positions = m.positions;
    for (const Submesh& g : m.groups()) {
      if (is_leaf_group(m, g)) continue;
      const std::size_t end = std::min<std::size_t>(m.indices.size(), static_cast<std::size_t>(g.first_index) + g.index_count);
      b.indices.insert(b.indices.end(), m.indices.begin() + std::min<std::size_t>(g.first_index, end), m.indices.begin() + end);
    }
    if (!b.indices.empty()) out.push_back(std::move(b));
  }
  return out;
}

std::size_t triangles(const std::vector<Mesh>& meshes) {
  std::size_t n = 0;
  for (const Mesh& m : meshes) n += m.triangle_count();
  return n;
}

// Area-proportional random samples on the meshes (world coordinates), deterministic in seed.
PointCloud sample_meshes(const std::vector<Mesh>& meshes, double spacing, std::size_t max_samples, std::uint64_t seed) {
  double area = 0;
  for (const Mesh& m : meshes) area += m.surface_area();
  PointCloud cloud;
  if (area <= 0) return cloud;
  double density = 1.0 / (spacing * spacing);
  if (area * density > static_cast<double>(max_samples)) density = static_cast<double>(max_samples) / area;
  Rng rng(seed);
  for (const Mesh& m : meshes) {
    for (std::size_t k = 0; k + 2 < m.indices.size(); k += 3) {
      const Eigen::Vector3d a = m.origin + m.positions[m.indices[k]].cast<double>();
      const Eigen::Vector3d b = m.origin + m.positions[m.indices[k + 1]].cast<double>();
      const Eigen::Vector3d c = m.origin + m.positions[m.indices[k + 2]].cast<double>();
      const double ta = 0.5 * (b - a).cross(c - a).norm();
      if (!std::isfinite(ta)) continue;
      const double expect = ta * density;
      auto count = static_cast<std::size_t>(expect);
      if (rng.uniform() < expect - static_cast<double>(count)) ++count;
      for (std::size_t i = 0; i < count; ++i) {
        double u = rng.uniform(), v = rng.uniform();
        if (u + v > 1) {
          u = 1 - u;
          v = 1 - v;
        }
        cloud.add_world(a + u * (b - a) + v * (c - a));
      }
    }
  }
  return cloud;
}

struct AxisSample {
  Eigen::Vector3f p;
  double radius;
  double length;       // axis length the sample stands for
  std::uint32_t cyl;
};

std::vector<AxisSample> sample_axes(const CylinderModel& model, double step) {
  std::vector<AxisSample> out;
  const auto& cyls = model.cylinders();
  for (std::size_t i = 0; i < cyls.size(); ++i) {
    const QsmCylinder& c = cyls[i];
    if (!(c.length > 0)) continue;
    const auto n = static_cast<std::size_t>(std::max(1.0, std::ceil(c.length / step)));
    for (std::size_t k = 0; k < n; ++k) {
      const double s = (static_cast<double>(k) + 0.5) * c.length / static_cast<double>(n);
      out.push_back({(c.start + c.axis * s).cast<float>(), c.radius, c.length / static_cast<double>(n),
                     static_cast<std::uint32_t>(i)});
    }
  }
  return out;
}

// For each query sample: the cylinder of `target` nearest among the cylinders of its k
// nearest target samples (exact segment distance), or -1 beyond `tolerance`.
struct AxisMatch {
  int cyl = -1;
  double distance = std::numeric_limits<double>::infinity();
};

std::vector<AxisMatch> match_axes(const std::vector<AxisSample>& query, const std::vector<AxisSample>& target,
                                  const CylinderModel& target_model, double tolerance) {
  std::vector<AxisMatch> out(query.size());
  if (target.empty()) return out;
  std::vector<Eigen::Vector3f> pts(target.size());
  for (std::size_t i = 0; i < target.size(); ++i) pts[i] = target[i].p;
  const KdTree tree(pts);
  std::vector<std::uint32_t> idx;
  std::vector<float> d2;
  const auto& cyls = target_model.cylinders();
  for (std::size_t i = 0; i < query.size(); ++i) {
    const Eigen::Vector3d p = query[i].p.cast<double>();
    tree.knn(query[i].p, 4, idx, d2);
    for (std::uint32_t j : idx) {
      const QsmCylinder& c = cyls[target[j].cyl];
      const double d = point_segment_distance(p, c.start, c.end());
      if (d < out[i].distance) out[i] = {static_cast<int>(target[j].cyl), d};
    }
    if (out[i].distance > tolerance) out[i].cyl = -1;
  }
  return out;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  double hi = v[m];
  if (v.size() % 2 == 1) return hi;
  const double lo = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m));
  return 0.5 * (lo + hi);
}

nlohmann::json opt(const std::optional<double>& v) {
  return v && std::isfinite(*v) ? nlohmann::json(*v) : nlohmann::json(nullptr);
}

Mask mask_from_image(const std::string& path) {
  const LoadedImage img = load_image(path);
  Mask m(img.rgb.width, img.rgb.height);
  for (std::size_t i = 0; i < m.pixels.size(); ++i) {
    const int g = (img.rgb.pixels[3 * i] + img.rgb.pixels[3 * i + 1] + img.rgb.pixels[3 * i + 2]) / 3;
    m.pixels[i] = g >= 128 ? 255 : 0;
  }
  return m;
}

}  // namespace

std::string to_string(ReconstructionKind kind) {
  switch (kind) {
    case ReconstructionKind::Mesh: return "mesh";
    case ReconstructionKind::Skeleton: return "skeleton";
    case ReconstructionKind::Cylinders: return "cylinders";
  }
  return "?";
}

GroundTruth load_ground_truth(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(dir, ec)) throw IoError(dir, "no such folder (give a tree folder written by `treerecon synth`)");
  if (!fs::is_directory(dir, ec)) throw InputError(dir, "not a folder (give a tree folder written by `treerecon synth`)");
  const auto at = [&dir](const std::string& name) { return (fs::path(dir) / name).string(); };
  for (const char* name : {"skeleton.json", "cylinders.csv", "tree.glb"}) {
    if (!fs::exists(at(name))) {
      throw IoError(at(name), "missing: a ground-truth folder holds skeleton.json, cylinders.csv and tree.glb "
                              "(is this a tree folder of a `treerecon synth` dataset?)");
    }
  }
  GroundTruth t;
  t.dir = dir;
  t.skeleton = read_skeleton(at("skeleton.json"));
  make_z_up(t.skeleton);
  if (t.skeleton.size() < 2) throw InputError(at("skeleton.json"), "the truth skeleton has fewer than 2 nodes");
  t.cylinders = read_qsm(at("cylinders.csv"));
  t.cylinders.validate(at("cylinders.csv"));
  if (t.cylinders.empty()) throw InputError(at("cylinders.csv"), "no cylinders");
  t.summary = t.cylinders.summary();
  t.meshes = read_meshes_z_up(at("tree.glb"));
  if (triangles(t.meshes) == 0) throw InputError(at("tree.glb"), "the truth mesh has no triangles");
  const bool has_mask = fs::exists(at("mask.png")), has_camera = fs::exists(at("camera.json"));
  if (has_mask != has_camera) {
    throw IoError(at(has_mask ? "camera.json" : "mask.png"), "missing: mask.png and camera.json go together");
  }
  if (has_mask) {
    t.mask = mask_from_image(at("mask.png"));
    const auto bytes = read_file_bytes(at("camera.json"));
    nlohmann::json j = nlohmann::json::parse(bytes.begin(), bytes.end(), nullptr, false);
    if (j.is_discarded()) throw InputError(at("camera.json"), "not valid JSON");
    t.camera = PinholeCamera::from_json(j, at("camera.json"));
    if (t.camera->width != t.mask->width || t.camera->height != t.mask->height) {
      throw InputError(at("camera.json"), "camera size " + std::to_string(t.camera->width) + "x" +
                                              std::to_string(t.camera->height) + " differs from mask.png's " +
                                              std::to_string(t.mask->width) + "x" + std::to_string(t.mask->height));
    }
  }
  return t;
}

Mesh mesh_cylinders(const CylinderModel& model) {
  Mesh m;
  m.name = "cylinders";
  m.up = model.up();
  m.material_index("bark");
  constexpr int sides = 12;
  for (const QsmCylinder& c : model.cylinders()) {
    if (!(c.length > 0) || !(c.radius > 0)) continue;
    const Eigen::Vector3d a = c.axis.normalized();
    const Eigen::Vector3d u = a.unitOrthogonal(), v = a.cross(u);
    const auto base = static_cast<std::uint32_t>(m.positions.size());
    for (int end = 0; end < 2; ++end) {
      const Eigen::Vector3d o = c.start + a * (end ? c.length : 0.0);
      for (int s = 0; s < sides; ++s) {
        const double phi = 2 * M_PI * s / sides;
        m.positions.push_back((o + c.radius * (std::cos(phi) * u + std::sin(phi) * v)).cast<float>());
      }
      m.positions.push_back(o.cast<float>());  // cap centre
    }
    const std::uint32_t top = base + sides + 1;
    for (std::uint32_t s = 0; s < sides; ++s) {
      const std::uint32_t n = (s + 1) % sides;
      m.indices.insert(m.indices.end(), {base + s, base + n, top + n, base + s, top + n, top + s});
      m.indices.insert(m.indices.end(), {base + sides, base + n, base + s});  // bottom cap, facing -axis
      m.indices.insert(m.indices.end(), {top + sides, top + s, top + n});     // top cap, facing +axis
    }
  }
  return m;
}

Reconstruction reconstruction_from_meshes(std::vector<Mesh> meshes, const std::string& path) {
  Reconstruction r;
  r.kind = ReconstructionKind::Mesh;
  r.path = path;
  for (Mesh& m : meshes) make_z_up(m);
  if (triangles(meshes) == 0) throw InputError(path, "the mesh has no triangles");
  r.meshes = std::move(meshes);
  return r;
}

Reconstruction reconstruction_from_skeleton(Skeleton skeleton, const std::string& path) {
  make_z_up(skeleton);
  if (skeleton.size() < 2) throw InputError(path, "the skeleton has fewer than 2 nodes");
  Reconstruction r;
  r.kind = ReconstructionKind::Skeleton;
  r.path = path;
  r.cylinders = CylinderModel::from_skeleton(skeleton);
  TubeOptions to;
  to.bark_texture = false;
  r.meshes.push_back(mesh_skeleton(skeleton, to));
  r.skeleton = std::move(skeleton);
  return r;
}

Reconstruction reconstruction_from_cylinders(CylinderModel cylinders, const std::string& path) {
  cylinders.validate(path);
  if (cylinders.empty()) throw InputError(path, "no cylinders");
  Reconstruction r;
  r.kind = ReconstructionKind::Cylinders;
  r.path = path;
  r.meshes.push_back(mesh_cylinders(cylinders));
  r.cylinders = std::move(cylinders);
  return r;
}

Reconstruction load_reconstruction(const std::string& path) {
  require_readable_file(path);
  const std::string ext = file_extension(path);
  if (ext == "csv") return reconstruction_from_cylinders(read_qsm(path), path);
  if (ext == "json") return reconstruction_from_skeleton(read_skeleton(path), path);
  if (ext == "glb" || ext == "obj") return reconstruction_from_meshes(read_meshes_z_up(path), path);
  if (ext == "ply") {
    // A PLY with faces is a mesh; one with vertices and edges only is a skeleton.
    std::vector<Mesh> meshes = read_meshes(path);
    if (triangles(meshes) > 0) return reconstruction_from_meshes(std::move(meshes), path);
    return reconstruction_from_skeleton(read_skeleton(path), path);
  }
  throw InputError(path, "unknown reconstruction format '." + ext +
                             "' (a mesh .glb .obj .ply, a skeleton .json .ply or a cylinder table .csv)");
}

double mesh_enclosed_volume(const std::vector<Mesh>& meshes) {
  double v = 0;
  for (const Mesh& m : without_leaves(meshes)) {
    for (std::size_t k = 0; k + 2 < m.indices.size(); k += 3) {
      const Eigen::Vector3d a = m.positions[m.indices[k]].cast<double>();
      const Eigen::Vector3d b = m.positions[m.indices[k + 1]].cast<double>();
      const Eigen::Vector3d c = m.positions[m.indices[k + 2]].cast<double>();
      v += a.dot(b.cross(c)) / 6.0;  // signed tetrahedra against the mesh origin
    }
  }
  return std::abs(v);
}

std::optional<double> mesh_section_diameter(const std::vector<Mesh>& meshes, const Eigen::Vector3d& point,
                                            const Eigen::Vector3d& normal, double search) {
  const Eigen::Vector3d nz = normal.normalized();
  const Eigen::Vector3d ux = nz.unitOrthogonal(), uy = nz.cross(ux);
  const double x = 0, y = 0, height = 0;
  // Each triangle crossing the plane gives one section segment; segments that cross the same
  // mesh edge are joined, so every closed tube gives one loop. The loop whose centroid is
  // nearest (x, y) is the stem's (branches and overlapping tube starts give other loops).
  std::vector<Eigen::Vector2d> pts;
  std::vector<std::uint64_t> edge_key;  // per point: the mesh edge it lies on
  const std::vector<Mesh> bark = without_leaves(meshes);
  for (std::size_t mi = 0; mi < bark.size(); ++mi) {
    const Mesh& m = bark[mi];
    for (std::size_t k = 0; k + 2 < m.indices.size(); k += 3) {
      Eigen::Vector2d tp[3];
      std::uint64_t tk[3];
      int n = 0;
      bool near = true;
      for (int i = 0; i < 3; ++i) {
        const std::uint32_t ia = m.indices[k + static_cast<std::size_t>(i)], ib = m.indices[k + static_cast<std::size_t>((i + 1) % 3)];
        // Plane coordinates: (u, v) in the plane, z the signed distance from it.
        const Eigen::Vector3d pa = m.origin + m.positions[ia].cast<double>() - point;
        const Eigen::Vector3d pb = m.origin + m.positions[ib].cast<double>() - point;
        const Eigen::Vector3d a(pa.dot(ux), pa.dot(uy), pa.dot(nz)), b(pb.dot(ux), pb.dot(uy), pb.dot(nz));
        if ((a.z() - height) * (b.z() - height) >= 0 || a.z() == b.z()) continue;
        const Eigen::Vector3d q = a + (b - a) * ((height - a.z()) / (b.z() - a.z()));
        near = near && std::hypot(q.x() - x, q.y() - y) <= search;
        tp[n] = q.head<2>();
        tk[n] = (static_cast<std::uint64_t>(mi) << 58) ^ (static_cast<std::uint64_t>(std::min(ia, ib)) << 29) ^ std::max(ia, ib);
        ++n;
      }
      if (n != 2 || !near) continue;  // a vertex exactly on the plane: the neighbours close the loop
      for (int i = 0; i < 2; ++i) {
        pts.push_back(tp[i]);
        edge_key.push_back(tk[i]);
      }
    }
  }
  if (pts.size() < 6) return std::nullopt;
  // Points come in pairs per triangle (a plane cuts two edges); join the pair, and join
  // points on the same edge.
  UnionFind uf(pts.size());
  for (std::size_t i = 0; i + 1 < pts.size(); i += 2) uf.unite(static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(i + 1));
  std::unordered_map<std::uint64_t, std::uint32_t> first_on_edge;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const auto [it, fresh] = first_on_edge.emplace(edge_key[i], static_cast<std::uint32_t>(i));
    if (!fresh) uf.unite(it->second, static_cast<std::uint32_t>(i));
  }
  std::unordered_map<std::uint32_t, std::pair<Eigen::Vector2d, std::size_t>> loops;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    auto& l = loops.try_emplace(uf.find(static_cast<std::uint32_t>(i)), Eigen::Vector2d::Zero(), 0).first->second;
    l.first += pts[i];
    ++l.second;
  }
  std::uint32_t best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (const auto& [root, l] : loops) {
    if (l.second < 6) continue;
    const double d = (l.first / static_cast<double>(l.second) - Eigen::Vector2d(x, y)).norm();
    if (d < best_d || (d == best_d && root < best)) {
      best_d = d;
      best = root;
    }
  }
  if (!std::isfinite(best_d)) return std::nullopt;
  std::vector<Eigen::Vector2d> loop;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (uf.find(static_cast<std::uint32_t>(i)) == best) loop.push_back(pts[i]);
  }
  // Kasa fit: x^2 + y^2 + D x + E y + F = 0 in the least-squares sense.
  Eigen::MatrixXd A(static_cast<Eigen::Index>(loop.size()), 3);
  Eigen::VectorXd rhs(static_cast<Eigen::Index>(loop.size()));
  for (std::size_t i = 0; i < loop.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    const double px = loop[i].x() - x, py = loop[i].y() - y;
    A(r, 0) = px;
    A(r, 1) = py;
    A(r, 2) = 1;
    rhs(r) = -(px * px + py * py);
  }
  const Eigen::Vector3d sol = A.colPivHouseholderQr().solve(rhs);
  const double r2 = 0.25 * (sol(0) * sol(0) + sol(1) * sol(1)) - sol(2);
  if (!(r2 > 0)) return std::nullopt;
  return 2 * std::sqrt(r2);
}

AccuracyResult evaluate(const Reconstruction& rec, const GroundTruth& truth, const AccuracyOptions& o) {
  AccuracyResult res;
  res.kind = rec.kind;

  // Axes: radius errors by class, precision and recall.
  if (rec.cylinders) {
    const std::vector<AxisSample> ts = sample_axes(truth.cylinders, o.step);
    const std::vector<AxisSample> rs = sample_axes(*rec.cylinders, o.step);
    const std::vector<AxisMatch> t2r = match_axes(ts, rs, *rec.cylinders, o.tolerance);
    const std::vector<AxisMatch> r2t = match_axes(rs, ts, truth.cylinders, o.tolerance);
    double recall_len = 0, recall_hit = 0, prec_len = 0, prec_hit = 0;
    for (std::size_t i = 0; i < ts.size(); ++i) {
      if (ts[i].radius < o.min_radius) continue;
      recall_len += ts[i].length;
      if (t2r[i].cyl >= 0) recall_hit += ts[i].length;
    }
    for (std::size_t i = 0; i < rs.size(); ++i) {
      prec_len += rs[i].length;
      if (r2t[i].cyl >= 0) prec_hit += rs[i].length;
    }
    res.recall = recall_len > 0 ? recall_hit / recall_len : 0.0;
    res.precision = prec_len > 0 ? prec_hit / prec_len : 0.0;
    for (std::size_t c = 0; c < o.radius_classes.size(); ++c) {
      RadiusClassError e;
      e.r_min = o.radius_classes[c];
      e.r_max = c + 1 < o.radius_classes.size() ? o.radius_classes[c + 1] : std::numeric_limits<double>::infinity();
      std::vector<double> abs_err, rel_err;
      double w = 0, sum_abs = 0, sum_signed = 0, sum_rel = 0, sum_signed_rel = 0;
      for (std::size_t i = 0; i < ts.size(); ++i) {
        const double r = ts[i].radius;
        if (r < e.r_min || r >= e.r_max) continue;
        ++e.samples;
        if (t2r[i].cyl < 0) continue;
        ++e.matched;
        const double d = rec.cylinders->cylinders()[static_cast<std::size_t>(t2r[i].cyl)].radius - r;
        const double wi = ts[i].length;
        w += wi;
        sum_abs += wi * std::abs(d);
        sum_signed += wi * d;
        abs_err.push_back(std::abs(d));
        if (r > 0) {
          sum_rel += wi * std::abs(d) / r;
          sum_signed_rel += wi * d / r;
          rel_err.push_back(std::abs(d) / r);
        }
      }
      if (w > 0) {
        e.mean_abs = sum_abs / w;
        e.mean_signed = sum_signed / w;
        e.mean_rel = sum_rel / w;
        e.mean_signed_rel = sum_signed_rel / w;
        e.median_abs = median(abs_err);
        e.median_rel = median(rel_err);
      }
      res.radius.push_back(e);
    }
    const TreeSummary s = rec.cylinders->summary();
    res.volume_method = "cylinders";
    res.truth_volume = truth.summary.total_volume;
    res.volume = s.total_volume;
    res.truth_volume_by_order = truth.summary.volume_by_order;
    res.volume_by_order = s.volume_by_order;
    if (std::isfinite(truth.summary.dbh)) res.truth_dbh = truth.summary.dbh;
    if (std::isfinite(s.dbh)) res.dbh = s.dbh;
  } else {
    res.volume_method = "mesh";
    res.truth_volume = mesh_enclosed_volume(truth.meshes);
    res.volume = mesh_enclosed_volume(rec.meshes);
    if (std::isfinite(truth.summary.dbh)) {
      res.truth_dbh = truth.summary.dbh;
      // The truth's DBH point: 1.3 m along the stem from its base (as TreeSummary), and the
      // stem's direction there; the mesh is cut perpendicular to the stem.
      Eigen::Vector3d p = truth.skeleton.node(truth.skeleton.root()).position, n = Eigen::Vector3d::UnitZ();
      double along = 0;
      for (const QsmCylinder& cy : truth.cylinders.cylinders()) {
        if (cy.branch != 0) continue;
        if (along + cy.length >= 1.3) {
          p = cy.start + cy.axis * (1.3 - along);
          n = cy.axis;
          break;
        }
        along += cy.length;
      }
      // Against the truth mesh cut the same way: tube radii vary along an edge where the
      // cylinder's radius is the edge mean, so the two truths differ by a few per cent.
      const double search = 0.15 + truth.summary.dbh;
      if (const auto td = mesh_section_diameter(truth.meshes, p, n, search)) res.truth_dbh = *td;
      res.dbh = mesh_section_diameter(rec.meshes, p, n, search);
    }
  }

  // Surfaces both ways, bark only, each direction exact point-to-triangle distances.
  const std::vector<Mesh> truth_bark = without_leaves(truth.meshes), rec_bark = without_leaves(rec.meshes);
  SurfaceDistanceOptions so = o.surface;
  const PointCloud rec_pts = sample_meshes(rec_bark, so.sample_spacing, so.max_samples, so.seed);
  const PointCloud truth_pts = sample_meshes(truth_bark, so.sample_spacing, so.max_samples, so.seed + 1);
  const SurfaceDistances acc = surface_distances(truth_bark, rec_pts, so);    // reconstruction -> truth
  const SurfaceDistances comp = surface_distances(rec_bark, truth_pts, so);   // truth -> reconstruction
  res.surface = acc;
  res.surface.surface_mean = comp.points_mean;
  res.surface.surface_median = comp.points_median;
  res.surface.surface_p95 = comp.points_p95;
  res.surface.surface_max = comp.points_max;
  res.missed_share = acc.surface_far_share;
  res.invented_share = comp.surface_far_share;
  res.far_threshold = so.far_threshold;

  if (truth.mask && truth.camera) res.iou = mask_iou(rasterize_silhouette(rec.meshes, *truth.camera), *truth.mask);
  return res;
}

nlohmann::json AccuracyResult::to_json() const {
  nlohmann::json j;
  j["kind"] = to_string(kind);
  nlohmann::json classes = nlohmann::json::array();
  for (const RadiusClassError& e : radius) {
    nlohmann::json c;
    c["r_min_m"] = e.r_min;
    c["r_max_m"] = std::isfinite(e.r_max) ? nlohmann::json(e.r_max) : nlohmann::json(nullptr);
    c["samples"] = e.samples;
    c["matched"] = e.matched;
    c["mean_abs_m"] = e.mean_abs;
    c["median_abs_m"] = e.median_abs;
    c["mean_signed_m"] = e.mean_signed;
    c["mean_rel"] = e.mean_rel;
    c["median_rel"] = e.median_rel;
    c["mean_signed_rel"] = e.mean_signed_rel;
    classes.push_back(c);
  }
  j["radius_classes"] = classes;
  j["precision"] = opt(precision);
  j["recall"] = opt(recall);
  j["volume"] = {{"method", volume_method},
                 {"truth_m3", truth_volume},
                 {"reconstruction_m3", volume},
                 {"error_m3", volume_error()},
                 {"rel_error", volume_rel_error()},
                 {"truth_by_order_m3", truth_volume_by_order},
                 {"reconstruction_by_order_m3", volume_by_order}};
  nlohmann::json by_order = nlohmann::json::array();
  const std::size_t orders = std::max(truth_volume_by_order.size(), volume_by_order.size());
  for (std::size_t k = 0; k < orders && !volume_method.empty() && volume_method == "cylinders"; ++k) {
    const double t = k < truth_volume_by_order.size() ? truth_volume_by_order[k] : 0.0;
    const double r = k < volume_by_order.size() ? volume_by_order[k] : 0.0;
    by_order.push_back({{"order", k}, {"error_m3", r - t}, {"rel_error", t > 0 ? nlohmann::json((r - t) / t) : nlohmann::json(nullptr)}});
  }
  j["volume"]["by_order"] = by_order;
  j["dbh"] = {{"truth_m", opt(truth_dbh)},
              {"reconstruction_m", opt(dbh)},
              {"error_m", truth_dbh && dbh ? nlohmann::json(*dbh - *truth_dbh) : nlohmann::json(nullptr)},
              {"rel_error", truth_dbh && dbh && *truth_dbh > 0 ? nlohmann::json((*dbh - *truth_dbh) / *truth_dbh)
                                                               : nlohmann::json(nullptr)}};
  j["surface"] = {{"reconstruction_to_truth_m",
                   {{"mean", surface.points_mean}, {"median", surface.points_median}, {"p95", surface.points_p95}, {"max", surface.points_max}}},
                  {"truth_to_reconstruction_m",
                   {{"mean", surface.surface_mean}, {"median", surface.surface_median}, {"p95", surface.surface_p95}, {"max", surface.surface_max}}},
                  {"truth_missed_share", missed_share},
                  {"invented_share", invented_share},
                  {"far_threshold_m", far_threshold}};
  j["silhouette_iou"] = opt(iou);
  return j;
}

}  // namespace treerecon

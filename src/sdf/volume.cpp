// The volume's signed distance function and its file format.
#include "treerecon/sdf/volume.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/core/random.h"

namespace treerecon {

namespace {
constexpr std::size_t kBlock = 8;
constexpr double kInf = std::numeric_limits<double>::infinity();

// Polynomial smooth minimum (Quilez, "smooth minimum", 2013): equals min(a, b) when the two
// differ by more than k; its gradient is a convex combination of theirs, so it keeps the bound.
inline double smin(double a, double b, double k) {
  if (k <= 0) return std::min(a, b);
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - h * h * k * 0.25;
}
}  // namespace

std::string to_string(PrimitiveKind kind) {
  switch (kind) {
    case PrimitiveKind::Cylinder: return "cylinder";
    case PrimitiveKind::Sphere: return "sphere";
    case PrimitiveKind::Box: return "box";
  }
  return "cylinder";
}

Volume::Volume(std::vector<VolumePrimitive> primitives, PrimitiveKind kind, double blend, Asymmetry asymmetry,
               const std::string& where)
    : primitives_(std::move(primitives)), kind_(kind), blend_(blend), asymmetry_(asymmetry) {
  prepare(where);
}

void Volume::prepare(const std::string& where) {
  if (!std::isfinite(blend_) || blend_ < 0) throw InputError(where, "blend: must be a finite value >= 0");
  if (primitives_.empty()) throw InputError(where, "primitives: the volume has no primitives");
  if (!std::isfinite(asymmetry_.amplitude) || asymmetry_.amplitude < 0 || asymmetry_.amplitude > 0.5)
    throw InputError(where, "asymmetry/amplitude: must be in [0, 0.5]");
  derived_.clear();
  for (std::size_t i = 0; i < primitives_.size(); ++i) {
    const auto& p = primitives_[i];
    const std::string at = "primitives/" + std::to_string(i) + ": ";
    if (!std::isfinite(p.y0) || !std::isfinite(p.y1) || !std::isfinite(p.left) || !std::isfinite(p.right))
      throw InputError(where, at + "non-finite value");
    if (!(p.y1 > p.y0)) throw InputError(where, at + "y1 must be above y0");
    if (p.left < 0 || p.right < 0 || !(p.left + p.right > 0))
      throw InputError(where, at + "left and right must be >= 0 and not both 0");
    if (i > 0 && p.y0 < primitives_[i - 1].y1 - 1e-9 * std::max(1.0, std::abs(p.y0)))
      throw InputError(where, at + "overlaps the primitive below (primitives go up in height)");
    Derived d;
    d.c = 0.5 * (p.right - p.left);
    d.a = 0.5 * (p.right + p.left);
    d.ym = 0.5 * (p.y0 + p.y1);
    d.hh = 0.5 * (p.y1 - p.y0);
    if (kind_ == PrimitiveKind::Sphere) {
      d.ylo = d.ym - d.a;
      d.yhi = d.ym + d.a;
    } else {
      d.ylo = p.y0;
      d.yhi = p.y1;
    }
    derived_.push_back(d);
  }
  // Blocks with the prefix maximum of yhi (monotone, for the binary search) and the suffix
  // minimum of ylo (so a scan can stop once everything further is too far above or below).
  blocks_.clear();
  for (std::size_t b = 0; b < derived_.size(); b += kBlock) {
    Block blk{kInf, -kInf, 0.0, static_cast<std::uint32_t>(b),
              static_cast<std::uint32_t>(std::min(derived_.size(), b + kBlock))};
    for (std::size_t i = blk.first; i < blk.last; ++i) {
      blk.ylo = std::min(blk.ylo, derived_[i].ylo);
      blk.yhi = std::max(blk.yhi, derived_[i].yhi);
      const double reach = kind_ == PrimitiveKind::Box ? std::abs(derived_[i].c) + derived_[i].a * std::sqrt(2.0)
                                                       : std::abs(derived_[i].c) + derived_[i].a;
      blk.reach = std::max(blk.reach, reach);
    }
    blocks_.push_back(blk);
  }
  const std::size_t n = derived_.size();
  reach_of_.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    reach_of_[i] = kind_ == PrimitiveKind::Box ? std::abs(derived_[i].c) + derived_[i].a * std::sqrt(2.0)
                                               : std::abs(derived_[i].c) + derived_[i].a;
  yhi_prefix_.assign(n, 0);
  ylo_suffix_.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) yhi_prefix_[i] = i == 0 ? derived_[i].yhi : std::max(yhi_prefix_[i - 1], derived_[i].yhi);
  for (std::size_t i = n; i-- > 0;) ylo_suffix_[i] = i + 1 == n ? derived_[i].ylo : std::min(ylo_suffix_[i + 1], derived_[i].ylo);
  reach_ = 0;
  ylo_ = kInf;
  yhi_ = -kInf;
  for (const auto& b : blocks_) {
    reach_ = std::max(reach_, b.reach);
    ylo_ = std::min(ylo_, b.ylo);
    yhi_ = std::max(yhi_, b.yhi);
  }
  // Disturbance P(p) = A min(|z|, s) m(p), m in [0, 1] a sum of plane waves (wavelength 0.6 of
  // the height). P >= 0 and P = 0 on z = 0, so the front silhouette is unchanged. Its gradient
  // is at most A (1 + s |grad m|), which the field is divided by to stay a distance bound.
  waves_.clear();
  lip_ = 1.0;
  if (asymmetry_.amplitude > 0) {
    Rng rng(asymmetry_.seed);
    const double k = 2.0 * M_PI / (0.6 * std::max(1e-6, yhi_ - ylo_));
    for (int i = 0; i < 4; ++i) {
      const double u = rng.uniform(-1, 1), t = rng.uniform(0, 2 * M_PI), s = std::sqrt(1 - u * u);
      waves_.push_back({k * s * std::cos(t), k * u, k * s * std::sin(t), rng.uniform(0, 2 * M_PI)});
    }
    asym_s_ = reach_;
    const double grad_m = 0.5 * k;  // |grad of 0.5 + 0.5 mean(sin)| <= 0.5 k
    lip_ = 1.0 + asymmetry_.amplitude * (1.0 + asym_s_ * grad_m);
  }
}

std::vector<std::array<double, 4>> Volume::waves() const {
  std::vector<std::array<double, 4>> out;
  for (const auto& w : waves_) out.push_back({w.kx, w.ky, w.kz, w.phase});
  return out;
}

double Volume::primitive_distance(std::size_t i, double x, double y, double z) const {
  const Derived& d = derived_[i];
  const double dx = x - d.c;
  switch (kind_) {
    case PrimitiveKind::Cylinder: {
      // Capped cylinder, exact (Quilez, sdCappedCylinder).
      const double qx = std::sqrt(dx * dx + z * z) - d.a;
      const double qy = std::abs(y - d.ym) - d.hh;
      const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0);
      return std::min(std::max(qx, qy), 0.0) + std::sqrt(ox * ox + oy * oy);
    }
    case PrimitiveKind::Sphere: {
      const double dy = y - d.ym;
      return std::sqrt(dx * dx + dy * dy + z * z) - d.a;
    }
    case PrimitiveKind::Box: {
      const double qx = std::abs(dx) - d.a, qy = std::abs(y - d.ym) - d.hh, qz = std::abs(z) - d.a;
      const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0), oz = std::max(qz, 0.0);
      return std::min(std::max(qx, std::max(qy, qz)), 0.0) + std::sqrt(ox * ox + oy * oy + oz * oz);
    }
  }
  return kInf;
}

double Volume::raw_distance(double x, double y, double z) const {
  // The nearest primitive and, if it is within the blend radius k of it, the second nearest:
  // smin(d1, d2) = d1 when d2 >= d1 + k, so primitives whose lower bound (from their bounding
  // cylinder around the axis) reaches min(d2, d1 + k) cannot change the result. Primitives are
  // visited outward in height from the query, and a direction stops once the vertical gap alone
  // reaches that threshold (prefix/suffix extents keep this valid for overlapping spheres).
  const double rho = std::sqrt(x * x + z * z);
  double d1 = kInf, d2 = kInf;
  const std::size_t n = derived_.size();
  if (n == 0) return kInf;  // a default-constructed volume is empty
  const auto threshold = [&] { return std::min(d2, d1 + blend_); };
  const auto visit = [&](std::size_t i) {
    const Derived& d = derived_[i];
    const double gy = std::max({d.ylo - y, y - d.yhi, 0.0});
    const double gr = std::max(rho - reach_of_[i], 0.0);
    const double lb2 = gy * gy + gr * gr;
    if (lb2 > 0) {
      const double t = threshold();
      if (t < 0 || lb2 >= t * t) return;  // outside its cylinder the bound holds
    }
    const double v = primitive_distance(i, x, y, z);
    if (v < d1) {
      d2 = d1;
      d1 = v;
    } else if (v < d2) {
      d2 = v;
    }
  };
  const std::size_t start = static_cast<std::size_t>(std::min<std::ptrdiff_t>(
      static_cast<std::ptrdiff_t>(n) - 1, std::lower_bound(yhi_prefix_.begin(), yhi_prefix_.end(), y) - yhi_prefix_.begin()));
  for (std::size_t i = start; i < n; ++i) {
    const double gap = ylo_suffix_[i] - y;
    if (gap > 0 && gap >= threshold()) break;
    visit(i);
  }
  for (std::size_t i = start; i-- > 0;) {
    const double gap = y - yhi_prefix_[i];
    if (gap > 0 && gap >= threshold()) break;
    visit(i);
  }
  return d2 == kInf ? d1 : smin(d1, d2, blend_);
}

double Volume::distance(const Eigen::Vector3d& p) const {
  const double f = raw_distance(p.x(), p.y(), p.z());
  if (waves_.empty()) return f;
  double m = 0;
  for (const auto& w : waves_) m += std::sin(w.kx * p.x() + w.ky * p.y() + w.kz * p.z() + w.phase);
  m = 0.5 + 0.5 * m / static_cast<double>(waves_.size());
  const double P = asymmetry_.amplitude * std::min(std::abs(p.z()), asym_s_) * m;
  return (f + P) / lip_;
}

void Volume::distance(const std::vector<Eigen::Vector3d>& points, std::vector<double>& out) const {
  out.resize(points.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size(), 4096), [&](const auto& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) out[i] = distance(points[i]);
  });
}

Eigen::Vector3d Volume::gradient(const Eigen::Vector3d& p, double h) const {
  Eigen::Vector3d g;
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    e[i] = h;
    g[i] = (distance(p + e) - distance(p - e)) / (2 * h);
  }
  return g;
}

double Volume::bound_distance(const Eigen::Vector3d& p) const {
  const double rho = std::hypot(p.x(), p.z());
  const double gy = std::max({ylo_ - p.y(), p.y() - yhi_, 0.0});
  const double gr = std::max(rho - reach_, 0.0);
  return (std::sqrt(gy * gy + gr * gr) - 0.25 * blend_) / lip_;
}

Aabb3d Volume::bounds() const {
  double l = 0, r = 0, a = 0;
  for (const auto& d : derived_) {
    l = std::max(l, d.a - d.c);
    r = std::max(r, d.a + d.c);
    a = std::max(a, kind_ == PrimitiveKind::Box ? d.a : d.a);
  }
  const double g = 0.25 * blend_;  // the smooth minimum grows the union by at most k / 4
  return Aabb3d(Eigen::Vector3d(-l - g, ylo_ - g, -a - g), Eigen::Vector3d(r + g, yhi_ + g, a + g));
}

// --- VOLUME.json ---

nlohmann::json Volume::to_json() const {
  nlohmann::json j;
  j["version"] = 1;
  j["frame"] = "y-up metres";
  j["source"] = {{"path", source.path},         {"mode", source.mode},
                 {"width", source.width},       {"height", source.height},
                 {"axis_px", source.axis_px},   {"root_row_px", source.root_row_px},
                 {"marker_row_px", source.marker_row_px}};
  j["scale_m_per_px"] = scale_m_per_px;
  j["root"] = {0.0, 0.0, 0.0};
  j["axis"] = {0.0, 1.0, 0.0};
  j["marker"] = {0.0, marker_height, 0.0};
  j["trunk_radius"] = trunk_radius_m;
  j["primitive"] = to_string(kind_);
  j["blend"] = blend_;
  j["asymmetry"] = {{"seed", asymmetry_.seed}, {"amplitude", asymmetry_.amplitude}};
  j["silhouette_complete"] = silhouette_complete;
  j["cut_sides"] = cut_sides;
  nlohmann::json prims = nlohmann::json::array();
  for (const auto& p : primitives_) prims.push_back({{"y0", p.y0}, {"y1", p.y1}, {"left", p.left}, {"right", p.right}});
  j["primitives"] = std::move(prims);
  return j;
}

namespace {
double get_number(const nlohmann::json& j, const char* key, const std::string& path, const std::string& source) {
  if (!j.contains(key)) throw InputError(source, path + key + ": missing");
  const auto& v = j.at(key);
  if (!v.is_number()) throw InputError(source, path + key + ": not a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw InputError(source, path + key + ": not finite");
  return d;
}
}  // namespace

Volume Volume::from_json(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) throw InputError(source, "/: not a JSON object");
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"].get<int>() != 1)
    throw InputError(source, "/version: must be 1");
  if (j.contains("frame") && j["frame"] != "y-up metres") throw InputError(source, "/frame: must be \"y-up metres\"");
  PrimitiveKind kind = PrimitiveKind::Cylinder;
  if (j.contains("primitive")) {
    const auto& k = j["primitive"];
    if (k == "cylinder") kind = PrimitiveKind::Cylinder;
    else if (k == "sphere") kind = PrimitiveKind::Sphere;
    else if (k == "box") kind = PrimitiveKind::Box;
    else throw InputError(source, "/primitive: must be cylinder, sphere or box");
  }
  const double blend = get_number(j, "blend", "/", source);
  Asymmetry asym{1, 0.0};
  if (j.contains("asymmetry")) {
    const auto& a = j["asymmetry"];
    if (!a.is_object()) throw InputError(source, "/asymmetry: not an object");
    if (a.contains("seed")) {
      if (!a["seed"].is_number_unsigned()) throw InputError(source, "/asymmetry/seed: not an unsigned integer");
      asym.seed = a["seed"].get<std::uint64_t>();
    }
    asym.amplitude = get_number(a, "amplitude", "/asymmetry/", source);
  }
  if (!j.contains("primitives") || !j["primitives"].is_array()) throw InputError(source, "/primitives: missing or not an array");
  std::vector<VolumePrimitive> prims;
  const auto& arr = j["primitives"];
  for (std::size_t i = 0; i < arr.size(); ++i) {
    const std::string at = "/primitives/" + std::to_string(i) + "/";
    if (!arr[i].is_object()) throw InputError(source, at + ": not an object");
    prims.push_back({get_number(arr[i], "y0", at, source), get_number(arr[i], "y1", at, source),
                     get_number(arr[i], "left", at, source), get_number(arr[i], "right", at, source)});
  }
  Volume v(std::move(prims), kind, blend, asym, source);
  if (j.contains("marker")) {
    const auto& m = j["marker"];
    if (!m.is_array() || m.size() != 3 || !m[1].is_number()) throw InputError(source, "/marker: must be [x, y, z]");
    v.marker_height = m[1].get<double>();
  }
  if (j.contains("trunk_radius")) v.trunk_radius_m = get_number(j, "trunk_radius", "/", source);
  if (j.contains("scale_m_per_px")) v.scale_m_per_px = get_number(j, "scale_m_per_px", "/", source);
  if (j.contains("silhouette_complete")) {
    if (!j["silhouette_complete"].is_boolean()) throw InputError(source, "/silhouette_complete: not a boolean");
    v.silhouette_complete = j["silhouette_complete"].get<bool>();
  }
  if (j.contains("cut_sides") && j["cut_sides"].is_array())
    for (const auto& s : j["cut_sides"])
      if (s.is_string()) v.cut_sides.push_back(s.get<std::string>());
  if (j.contains("source") && j["source"].is_object()) {
    const auto& s = j["source"];
    v.source.path = s.value("path", "");
    v.source.mode = s.value("mode", "");
    v.source.width = s.value("width", 0);
    v.source.height = s.value("height", 0);
    v.source.axis_px = s.value("axis_px", 0.0);
    v.source.root_row_px = s.value("root_row_px", 0.0);
    v.source.marker_row_px = s.value("marker_row_px", 0.0);
    if (v.source.width < 0 || v.source.height < 0 || v.source.width > 100000 || v.source.height > 100000)
      throw InputError(source, "/source: image size out of range");
  }
  return v;
}

void save_volume(const std::string& path, const Volume& volume) {
  const std::string text = volume.to_json().dump(1) + "\n";
  write_file_atomically(path, [&](std::ostream& out) { out << text; });
}

Volume load_volume(const std::string& path) {
  const auto bytes = read_file_bytes(path);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(bytes.begin(), bytes.end());
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
  return Volume::from_json(j, path);
}

}  // namespace treerecon

// Tube mesher: generalized cylinders along skeleton axes. See docs/tube-meshing.md.
#include "treerecon/mesh/tube_mesher.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "treerecon/core/error.h"

namespace treerecon {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kMergeDistance = 1e-6;  // metres: consecutive nodes closer than this merge

// The minimal rotation taking unit a to unit b (Rodrigues with k = a x b, no trig), applied
// to v. Antiparallel a, b: a half turn about v itself (v is perpendicular to a), so v stays.
Eigen::Vector3d rotate_minimal(const Eigen::Vector3d& v, const Eigen::Vector3d& a,
                               const Eigen::Vector3d& b) {
  const double c = a.dot(b);
  if (c <= -1.0 + 1e-12) return v;
  const Eigen::Vector3d k = a.cross(b);
  return v * c + k.cross(v) + k * (k.dot(v) / (1.0 + c));
}

// A normal for the first ring of the root axis: world X projected off the tangent, or world Y
// when the tangent is close to X. Continuous except at that switch, so near-vertical trunks
// always get the same seam direction.
Eigen::Vector3d stable_perpendicular(const Eigen::Vector3d& t) {
  const Eigen::Vector3d e = std::abs(t.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return (e - e.dot(t) * t).normalized();
}

Eigen::Vector3d perpendicular_part(const Eigen::Vector3d& v, const Eigen::Vector3d& t) {
  const Eigen::Vector3d p = v - v.dot(t) * t;
  const double len = p.norm();
  return len > 1e-9 ? Eigen::Vector3d(p / len) : stable_perpendicular(t);
}

std::vector<Eigen::Vector3d> tangents(const std::vector<Eigen::Vector3d>& p) {
  const std::size_t n = p.size();
  std::vector<Eigen::Vector3d> chord(n > 1 ? n - 1 : 0);
  Eigen::Vector3d last = Eigen::Vector3d::UnitZ();
  // Find a first valid direction so leading coincident points inherit it.
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const Eigen::Vector3d d = p[i + 1] - p[i];
    if (d.norm() > 1e-12) {
      last = d.normalized();
      break;
    }
  }
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const Eigen::Vector3d d = p[i + 1] - p[i];
    const double len = d.norm();
    if (len > 1e-12) last = d / len;
    chord[i] = last;
  }
  std::vector<Eigen::Vector3d> t(n, last);
  if (n < 2) return t;
  t[0] = chord[0];
  t[n - 1] = chord[n - 2];
  for (std::size_t i = 1; i + 1 < n; ++i) {
    // Central difference of the unit chords: the ring plane bisects the bend, so rings of
    // unevenly spaced nodes do not tilt towards the longer segment.
    const Eigen::Vector3d s = chord[i - 1] + chord[i];
    const double len = s.norm();
    t[i] = len > 1e-9 ? Eigen::Vector3d(s / len) : chord[i - 1];
  }
  return t;
}

// Hanson-Ma transport of n0 along the tangents.
std::vector<TubeFrame> transport(const std::vector<Eigen::Vector3d>& t, const Eigen::Vector3d& n0) {
  std::vector<TubeFrame> f(t.size());
  if (t.empty()) return f;
  f[0].tangent = t[0];
  f[0].normal = perpendicular_part(n0, t[0]);
  for (std::size_t i = 1; i < t.size(); ++i) {
    f[i].tangent = t[i];
    f[i].normal = perpendicular_part(rotate_minimal(f[i - 1].normal, t[i - 1], t[i]), t[i]);
  }
  return f;
}

// One axis after merging coincident nodes; samples index the merged chain.
struct PreparedAxis {
  std::vector<int> node;
  std::vector<Eigen::Vector3d> p;
  std::vector<double> r;
  int parent = -1;         // parent axis, -1 for the root axis
  int parent_sample = -1;  // the junction's sample on the parent axis
  double r_max = 0;
};

struct Prepared {
  std::vector<PreparedAxis> axes;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  std::vector<int> lateral_rank;  // per axis: rank among laterals by thickness (thinnest 0)
  int lateral_count = 0;
  double extent = 0;  // bounding box diagonal, metres
  UpAxis up = UpAxis::Z;
};

Prepared prepare(const Skeleton& skeleton, const TubeOptions& options) {
  Prepared prep;
  prep.up = skeleton.up();
  if (skeleton.empty()) return prep;
  skeleton.validate("skeleton");
  // Float positions keep sub-millimetre precision within 1 km of the origin; farther
  // (georeferenced) skeletons are stored relative to the root.
  const Aabb3d box = skeleton.bounds();
  prep.extent = box.diagonal().norm();
  if (box.min().cwiseAbs().maxCoeff() > 1000.0 || box.max().cwiseAbs().maxCoeff() > 1000.0) {
    prep.origin = skeleton.node(skeleton.root()).position;
  }
  const std::vector<Branch> axes = skeleton.axes();
  const std::size_t n_nodes = skeleton.size();
  std::vector<int> node_axis(n_nodes, -1), node_sample(n_nodes, -1);
  prep.axes.resize(axes.size());
  for (std::size_t a = 0; a < axes.size(); ++a) {
    const Branch& b = axes[a];
    PreparedAxis& pa = prep.axes[a];
    if (b.parent_branch >= 0) {
      const int j = b.nodes.front();
      pa.parent = node_axis[static_cast<std::size_t>(j)];
      pa.parent_sample = node_sample[static_cast<std::size_t>(j)];
      if (pa.parent < 0) throw InternalError("tube mesher", "axis " + std::to_string(a) + " before its parent");
    }
    for (std::size_t k = 0; k < b.nodes.size(); ++k) {
      const int id = b.nodes[k];
      const SkeletonNode& nd = skeleton.node(id);
      const Eigen::Vector3d q = nd.position - prep.origin;
      const double r = std::max(nd.radius, options.tiny_radius);
      const bool merge = !pa.p.empty() && (q - pa.p.back()).norm() < kMergeDistance;
      if (!merge) {
        pa.node.push_back(id);
        pa.p.push_back(q);
        pa.r.push_back(r);
      }
      if (k > 0 || b.parent_branch < 0) {
        node_axis[static_cast<std::size_t>(id)] = static_cast<int>(a);
        node_sample[static_cast<std::size_t>(id)] = static_cast<int>(pa.p.size()) - 1;
      }
    }
    // The base ring of a lateral is replaced later; its thickness is that of the first own node.
    const std::size_t first_own = (b.parent_branch >= 0 && pa.r.size() > 1) ? 1 : 0;
    for (std::size_t k = first_own; k < pa.r.size(); ++k) pa.r_max = std::max(pa.r_max, pa.r[k]);
  }
  // Thinnest laterals first (ties by index) for the LOD twig drop.
  std::vector<int> laterals;
  for (std::size_t a = 1; a < prep.axes.size(); ++a) laterals.push_back(static_cast<int>(a));
  std::stable_sort(laterals.begin(), laterals.end(), [&](int x, int y) {
    return prep.axes[static_cast<std::size_t>(x)].r_max < prep.axes[static_cast<std::size_t>(y)].r_max;
  });
  prep.lateral_rank.assign(prep.axes.size(), -1);
  for (std::size_t k = 0; k < laterals.size(); ++k) prep.lateral_rank[static_cast<std::size_t>(laterals[k])] = static_cast<int>(k);
  prep.lateral_count = static_cast<int>(laterals.size());
  return prep;
}

// The level of detail: full is the exact mesh; otherwise detail in [0, 1] drives segments,
// curve simplification and twig dropping together (one scalar, so a bisection can hit a
// triangle budget).
struct Detail {
  bool full = true;
  double d = 1.0;
};

double simplify_tolerance(double d) { return 3.0 * (1.0 - d) / (d + 0.1); }  // in local radii
double drop_fraction(double d) { return d >= 0.25 ? 0.0 : 0.9 * (0.25 - d) / 0.25; }

int segments_for(const PreparedAxis& a, const TubeOptions& o, const Detail& det) {
  const int full = radial_segments(a.r_max, o);
  if (det.full) return full;
  return std::clamp(static_cast<int>(std::lround(full * (0.3 + 0.7 * det.d))), 3, full);
}

int dome_rings_for(double tip_radius, const TubeOptions& o, const Detail& det) {
  if (o.tip_cap != TubeOptions::TipCap::Round || tip_radius < 0.25 * o.reference_radius) return 0;
  if (det.full) return o.tip_dome_rings;
  return static_cast<int>(std::floor(o.tip_dome_rings * det.d + 0.5));
}

// Douglas-Peucker (Douglas and Peucker 1973) on position and radius, tolerance relative to the
// local radius (thin twigs may lose more than thick limbs), capped at max_error metres so a
// thick limb never loses a bend; forced samples (junctions, ends) are always kept. Returns
// kept sample indices.
std::vector<int> simplify(const PreparedAxis& a, const std::vector<char>& forced, double tol, double max_error) {
  const int n = static_cast<int>(a.p.size());
  std::vector<char> keep(static_cast<std::size_t>(n), 0);
  keep.front() = keep.back() = 1;
  for (int i = 0; i < n; ++i) keep[static_cast<std::size_t>(i)] |= forced[static_cast<std::size_t>(i)];
  std::vector<std::pair<int, int>> stack;
  int prev = 0;
  for (int i = 1; i < n; ++i) {
    if (keep[static_cast<std::size_t>(i)]) {
      if (i - prev > 1) stack.emplace_back(prev, i);
      prev = i;
    }
  }
  while (!stack.empty()) {
    const auto [lo, hi] = stack.back();
    stack.pop_back();
    const Eigen::Vector3d& p0 = a.p[static_cast<std::size_t>(lo)];
    const Eigen::Vector3d d = a.p[static_cast<std::size_t>(hi)] - p0;
    const double len2 = d.squaredNorm();
    double worst = 1.0;
    int at = -1;
    for (int k = lo + 1; k < hi; ++k) {
      const Eigen::Vector3d q = a.p[static_cast<std::size_t>(k)] - p0;
      const double s = len2 > 0 ? std::clamp(q.dot(d) / len2, 0.0, 1.0) : 0.0;
      const double dist = (q - s * d).norm();
      const double r_line = a.r[static_cast<std::size_t>(lo)] +
                            s * (a.r[static_cast<std::size_t>(hi)] - a.r[static_cast<std::size_t>(lo)]);
      const double err = std::max(dist, std::abs(a.r[static_cast<std::size_t>(k)] - r_line));
      const double ratio = err / (std::min(tol * a.r[static_cast<std::size_t>(k)], max_error) + 1e-12);
      if (ratio > worst) {
        worst = ratio;
        at = k;
      }
    }
    if (at >= 0) {
      keep[static_cast<std::size_t>(at)] = 1;
      if (at - lo > 1) stack.emplace_back(lo, at);
      if (hi - at > 1) stack.emplace_back(at, hi);
    }
  }
  std::vector<int> kept;
  for (int i = 0; i < n; ++i) {
    if (keep[static_cast<std::size_t>(i)]) kept.push_back(i);
  }
  return kept;
}

// Which axes are meshed at this detail, and which samples each keeps.
struct Selection {
  std::vector<char> active;
  std::vector<std::vector<int>> kept;  // sample indices into PreparedAxis
  std::vector<int> segments;
  std::vector<int> dome_rings;
};

Selection select(const Prepared& prep, const TubeOptions& o, const Detail& det) {
  const std::size_t n = prep.axes.size();
  Selection sel;
  sel.active.assign(n, 0);
  sel.kept.resize(n);
  sel.segments.assign(n, 0);
  sel.dome_rings.assign(n, 0);
  const int dropped = det.full ? 0 : static_cast<int>(std::floor(drop_fraction(det.d) * prep.lateral_count));
  for (std::size_t a = 0; a < n; ++a) {
    const PreparedAxis& pa = prep.axes[a];
    bool on = pa.p.size() >= 2 && pa.r_max >= o.min_radius;
    if (pa.parent >= 0) on = on && sel.active[static_cast<std::size_t>(pa.parent)] && prep.lateral_rank[a] >= dropped;
    sel.active[a] = on;
  }
  std::vector<std::vector<char>> forced(n);
  for (std::size_t a = 0; a < n; ++a) forced[a].assign(prep.axes[a].p.size(), 0);
  for (std::size_t a = 0; a < n; ++a) {
    const PreparedAxis& pa = prep.axes[a];
    if (sel.active[a] && pa.parent >= 0) {
      forced[static_cast<std::size_t>(pa.parent)][static_cast<std::size_t>(pa.parent_sample)] = 1;
    }
  }
  const double tol = det.full ? 0.0 : simplify_tolerance(det.d);
  // Geometric error bound: 2 % of the tree's size at detail 0, shrinking to 0 at detail 1.
  const double max_error = 0.02 * (1.0 - det.d) * prep.extent;
  auto run = [&](std::size_t lo, std::size_t hi) {
    for (std::size_t a = lo; a < hi; ++a) {
      if (!sel.active[a]) continue;
      const PreparedAxis& pa = prep.axes[a];
      if (det.full) {
        sel.kept[a].resize(pa.p.size());
        std::iota(sel.kept[a].begin(), sel.kept[a].end(), 0);
      } else {
        sel.kept[a] = simplify(pa, forced[a], tol, max_error);
      }
      sel.segments[a] = segments_for(pa, o, det);
      sel.dome_rings[a] = dome_rings_for(pa.r.back(), o, det);
    }
  };
  // Per-axis results only: the same whatever the scheduling.
  if (o.parallel && n > 64) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 64),
                      [&](const tbb::blocked_range<std::size_t>& r) { run(r.begin(), r.end()); });
  } else {
    run(0, n);
  }
  return sel;
}

struct AxisCounts {
  std::size_t vertices = 0;
  std::size_t indices = 0;
};

AxisCounts count_axis(std::size_t rings, int segments, int dome_rings, bool root_cap, bool caps,
                      TubeOptions::TipCap tip) {
  const auto s = static_cast<std::size_t>(segments);
  AxisCounts c;
  c.vertices = rings * (s + 1);
  c.indices = (rings - 1) * s * 6;
  if (!caps) return c;
  if (root_cap) {
    c.vertices += 1 + (s + 1);
    c.indices += s * 3;
  }
  if (tip == TubeOptions::TipCap::Flat) {
    c.vertices += 1 + (s + 1);
    c.indices += s * 3;
  } else {
    const auto k = static_cast<std::size_t>(dome_rings);
    c.vertices += k * (s + 1) + s;
    c.indices += k * s * 6 + s * 3;
  }
  return c;
}

std::size_t count_triangles(const Prepared& prep, const TubeOptions& o, const Detail& det) {
  const Selection sel = select(prep, o, det);
  std::size_t idx = 0;
  for (std::size_t a = 0; a < prep.axes.size(); ++a) {
    if (!sel.active[a]) continue;
    idx += count_axis(sel.kept[a].size(), sel.segments[a], sel.dome_rings[a], prep.axes[a].parent < 0,
                      o.caps, o.tip_cap).indices;
  }
  return idx / 3;
}

// One axis ready to emit: simplified samples, junction-adjusted base, frames.
struct AxisBuild {
  std::vector<Eigen::Vector3d> p;
  std::vector<double> r;
  std::vector<TubeFrame> f;
  std::vector<int> kept_pos;  // prepared sample -> index in p, or -1
  int segments = 0;
  int dome_rings = 0;
  bool root_cap = false;
  bool lateral = false;  // ring 0 is the hidden base inside the parent
  double r_ref = 0;
  std::size_t v0 = 0, i0 = 0;
  bool active = false;
};

void emit_axis(const AxisBuild& ab, const TubeOptions& o, Mesh& m) {
  const int S = ab.segments;
  const auto s1 = static_cast<std::size_t>(S + 1);
  const std::size_t R = ab.p.size();
  std::size_t v = ab.v0;
  std::size_t ii = ab.i0;
  const double v_scale = 1.0 / (2.0 * kPi * ab.r_ref * o.bark_v_per_circumference);
  std::vector<double> cs(s1), sn(s1);
  for (int j = 0; j <= S; ++j) {
    const double th = 2.0 * kPi * j / S;
    cs[static_cast<std::size_t>(j)] = std::cos(th);
    sn[static_cast<std::size_t>(j)] = std::sin(th);
  }
  auto put = [&](const Eigen::Vector3d& pos, const Eigen::Vector3d& nrm, double u, double vv) {
    m.positions[v] = pos.cast<float>();
    m.normals[v] = nrm.cast<float>();
    m.uvs[v] = Eigen::Vector2f(static_cast<float>(u), static_cast<float>(vv));
    return static_cast<std::uint32_t>(v++);
  };
  auto tri = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    m.indices[ii++] = a;
    m.indices[ii++] = b;
    m.indices[ii++] = c;
  };
  // Arc length and radius slope (n ~ radial - dr/ds t keeps normals right on tapering tubes).
  std::vector<double> s(R, 0.0);
  for (std::size_t i = 1; i < R; ++i) s[i] = s[i - 1] + (ab.p[i] - ab.p[i - 1]).norm();
  // A lateral's base radius is not part of its taper: slopes there come from its own rings,
  // so the shading where it leaves the parent is not bent by the hidden base.
  const std::size_t first_own = ab.lateral && R > 2 ? 1 : 0;
  auto slope = [&](std::size_t i) {
    i = std::max(i, first_own);
    const std::size_t lo = i > first_own ? i - 1 : first_own, hi = i + 1 < R ? i + 1 : R - 1;
    const double ds = s[hi] - s[lo];
    return ds > 1e-12 ? (ab.r[hi] - ab.r[lo]) / ds : 0.0;
  };
  auto ring_dir = [&](const TubeFrame& f, std::size_t j) {
    return Eigen::Vector3d(cs[j] * f.normal + sn[j] * f.tangent.cross(f.normal));
  };
  const auto ring_start = static_cast<std::uint32_t>(v);
  for (std::size_t i = 0; i < R; ++i) {
    const TubeFrame& f = ab.f[i];
    const double k = slope(i);
    const std::uint32_t first = static_cast<std::uint32_t>(v);
    for (std::size_t j = 0; j < s1; ++j) {
      if (j == static_cast<std::size_t>(S)) {
        // The seam vertex repeats the first one exactly (u = 1), so welding by position is exact.
        const Eigen::Vector3f pos = m.positions[first];
        const Eigen::Vector3f nrm = m.normals[first];
        m.positions[v] = pos;
        m.normals[v] = nrm;
        m.uvs[v] = Eigen::Vector2f(1.0f, static_cast<float>(s[i] * v_scale));
        ++v;
        continue;
      }
      const Eigen::Vector3d dir = ring_dir(f, j);
      put(ab.p[i] + ab.r[i] * dir, (dir - k * f.tangent).normalized(), static_cast<double>(j) / S,
          s[i] * v_scale);
    }
  }
  auto at = [&](std::size_t ring, std::size_t j) { return static_cast<std::uint32_t>(ring_start + ring * s1 + j); };
  for (std::size_t i = 0; i + 1 < R; ++i) {
    for (std::size_t j = 0; j < static_cast<std::size_t>(S); ++j) {
      // Counter-clockwise seen from outside: j runs towards tangent x normal.
      tri(at(i, j), at(i, j + 1), at(i + 1, j + 1));
      tri(at(i, j), at(i + 1, j + 1), at(i + 1, j));
    }
  }
  if (!o.caps) return;
  auto disc = [&](std::size_t ring, bool backwards) {
    const TubeFrame& f = ab.f[ring];
    const Eigen::Vector3d nrm = backwards ? Eigen::Vector3d(-f.tangent) : f.tangent;
    const double vv = s[ring] * v_scale;
    const std::uint32_t c = put(ab.p[ring], nrm, 0.5, vv + (backwards ? -1 : 1) * ab.r[ring] * v_scale);
    const std::uint32_t first = static_cast<std::uint32_t>(v);
    for (std::size_t j = 0; j < s1; ++j) {
      m.positions[v] = m.positions[at(ring, j)];
      m.normals[v] = nrm.cast<float>();
      m.uvs[v] = m.uvs[at(ring, j)];
      ++v;
    }
    for (std::size_t j = 0; j < static_cast<std::size_t>(S); ++j) {
      const auto a = static_cast<std::uint32_t>(first + j), b = static_cast<std::uint32_t>(first + j + 1);
      if (backwards) tri(c, b, a);
      else tri(c, a, b);
    }
  };
  if (ab.root_cap) disc(0, true);
  if (o.tip_cap == TubeOptions::TipCap::Flat) {
    disc(R - 1, false);
    return;
  }
  // Half spheroid x^2/r^2 + z^2/h^2 = 1 over the tip ring; normal ~ (h cos phi, r sin phi).
  const TubeFrame& f = ab.f[R - 1];
  const double rt = ab.r[R - 1];
  const double h = o.tip_dome_height * rt;
  const int K = ab.dome_rings;
  std::uint32_t prev = at(R - 1, 0);
  double vv = s[R - 1] * v_scale;
  Eigen::Vector2d prof_prev(rt, 0.0);
  for (int q = 1; q <= K; ++q) {
    const double phi = 0.5 * kPi * q / (K + 1);
    const Eigen::Vector2d prof(rt * std::cos(phi), h * std::sin(phi));
    vv += (prof - prof_prev).norm() * v_scale;
    prof_prev = prof;
    const std::uint32_t first = static_cast<std::uint32_t>(v);
    for (std::size_t j = 0; j < s1; ++j) {
      if (j == static_cast<std::size_t>(S)) {
        m.positions[v] = m.positions[first];
        m.normals[v] = m.normals[first];
        m.uvs[v] = Eigen::Vector2f(1.0f, static_cast<float>(vv));
        ++v;
        continue;
      }
      const Eigen::Vector3d dir = ring_dir(f, j);
      const Eigen::Vector3d nrm = (h * std::cos(phi) * dir + rt * std::sin(phi) * f.tangent).normalized();
      put(ab.p[R - 1] + prof.x() * dir + prof.y() * f.tangent, nrm, static_cast<double>(j) / S, vv);
    }
    for (std::size_t j = 0; j < static_cast<std::size_t>(S); ++j) {
      tri(static_cast<std::uint32_t>(prev + j), static_cast<std::uint32_t>(prev + j + 1),
          static_cast<std::uint32_t>(first + j + 1));
      tri(static_cast<std::uint32_t>(prev + j), static_cast<std::uint32_t>(first + j + 1),
          static_cast<std::uint32_t>(first + j));
    }
    prev = first;
  }
  // Pole, one vertex per segment so each wedge gets its own u.
  vv += (Eigen::Vector2d(0.0, h) - prof_prev).norm() * v_scale;
  const Eigen::Vector3f pole = (ab.p[R - 1] + h * f.tangent).cast<float>();
  for (std::size_t j = 0; j < static_cast<std::size_t>(S); ++j) {
    m.positions[v] = pole;
    m.normals[v] = f.tangent.cast<float>();
    m.uvs[v] = Eigen::Vector2f(static_cast<float>((static_cast<double>(j) + 0.5) / S), static_cast<float>(vv));
    tri(static_cast<std::uint32_t>(prev + j), static_cast<std::uint32_t>(prev + j + 1), static_cast<std::uint32_t>(v));
    ++v;
  }
}

Material bark_material(const TubeOptions& o) {
  Material m;
  m.name = "bark";
  // Linear RGB of a grey-brown bark (sRGB about 110, 85, 62); the texture is a light grey-brown
  // detail map that multiplies it, so viewers without textures still show brown.
  m.base_color = {0.155f, 0.090f, 0.048f, 1.0f};
  m.roughness = 0.9f;
  m.metallic = 0.0f;
  if (o.bark_texture) m.base_color_png = bark_texture_png();
  return m;
}

Mesh build_mesh(const Prepared& prep, const TubeOptions& o, const Detail& det) {
  Mesh m;
  m.name = "tree";
  m.origin = prep.origin;
  m.up = prep.up;
  m.materials.push_back(bark_material(o));
  const std::size_t n = prep.axes.size();
  if (n == 0) return m;
  const Selection sel = select(prep, o, det);
  std::vector<AxisBuild> builds(n);
  // Serial pass in axis order (parents first): samples, junction bases, frames.
  for (std::size_t a = 0; a < n; ++a) {
    if (!sel.active[a]) continue;
    const PreparedAxis& pa = prep.axes[a];
    AxisBuild& ab = builds[a];
    ab.kept_pos.assign(pa.p.size(), -1);
    for (std::size_t k = 0; k < sel.kept[a].size(); ++k) {
      const auto src = static_cast<std::size_t>(sel.kept[a][k]);
      ab.kept_pos[src] = static_cast<int>(k);
      ab.p.push_back(pa.p[src]);
      ab.r.push_back(pa.r[src]);
    }
    ab.segments = sel.segments[a];
    ab.dome_rings = sel.dome_rings[a];
    ab.r_ref = pa.r_max;
    Eigen::Vector3d n0;
    if (pa.parent < 0) {
      ab.root_cap = true;
      const std::vector<Eigen::Vector3d> t = tangents(ab.p);
      ab.f = transport(t, stable_perpendicular(t[0]));
    } else {
      const AxisBuild& pb = builds[static_cast<std::size_t>(pa.parent)];
      if (!pb.active) continue;  // the parent collapsed to a point: nothing to attach to
      const int jk = pb.kept_pos[static_cast<std::size_t>(pa.parent_sample)];
      if (jk < 0) throw InternalError("tube mesher", "junction sample was simplified away");
      const auto j = static_cast<std::size_t>(jk);
      const TubeFrame& pf = pb.f[j];
      // The base ring sits at the junction centre, inside the parent's polygonal surface: its
      // radius stays below the parent's inscribed radius at the junction and its neighbours.
      double r_par = pb.r[j];
      if (j > 0) r_par = std::min(r_par, pb.r[j - 1]);
      if (j + 1 < pb.r.size()) r_par = std::min(r_par, pb.r[j + 1]);
      const double inscribed = r_par * std::cos(kPi / pb.segments);
      const double r0 = std::min(ab.r[1], 0.9 * inscribed);
      Eigen::Vector3d c = pb.p[j];
      // At the parent's first ring (a fork at the root) the base would poke out behind the
      // root disc: move it forward so its tilted ring stays in front of the disc.
      if (j == 0 && pb.p.size() > 1) c += pf.tangent * std::min(r0, 0.5 * (pb.p[1] - pb.p[0]).norm());
      ab.p[0] = c;
      ab.r[0] = r0;
      ab.lateral = true;
      // A short lateral whose tip stays within the parent's surface would be hidden: stretch
      // it from the junction centre until the tip's distance from the parent's axis clears the
      // surface by the lateral's own radius. (Distance off the axis, floored at 0.3 x length so
      // laterals nearly parallel to the parent are not stretched without bound.)
      const Eigen::Vector3d tip = ab.p.back() - c;
      const double len = tip.norm();
      const double need = pb.r[j] + std::max(ab.r[1], 0.1 * pb.r[j]);
      if (len > 1e-9 && len < 3.0 * need) {
        const double off = std::max((tip - tip.dot(pf.tangent) * pf.tangent).norm(), 0.3 * len);
        if (off < need) {
          const double scale = need / off;
          for (std::size_t k = 1; k < ab.p.size(); ++k) ab.p[k] = c + scale * (ab.p[k] - c);
        }
      }
      if (len <= 1e-9) continue;  // nothing to mesh; its own laterals are skipped with it
      const std::vector<Eigen::Vector3d> t = tangents(ab.p);
      // Parent's normal carried onto the child's first tangent: seams line up deterministically.
      n0 = rotate_minimal(pf.normal, pf.tangent, t[0]);
      ab.f = transport(t, n0);
    }
    ab.active = true;
  }
  // Laterals of a skipped axis cannot be attached; they were already skipped if the axis was
  // inactive, but an axis that collapsed above also drops its descendants.
  for (std::size_t a = 0; a < n; ++a) {
    const PreparedAxis& pa = prep.axes[a];
    if (builds[a].active && pa.parent >= 0 && !builds[static_cast<std::size_t>(pa.parent)].active) builds[a].active = false;
  }
  std::size_t nv = 0, ni = 0;
  for (std::size_t a = 0; a < n; ++a) {
    AxisBuild& ab = builds[a];
    if (!ab.active) continue;
    ab.v0 = nv;
    ab.i0 = ni;
    const AxisCounts c = count_axis(ab.p.size(), ab.segments, ab.dome_rings, ab.root_cap, o.caps, o.tip_cap);
    nv += c.vertices;
    ni += c.indices;
  }
  if (nv > std::numeric_limits<std::uint32_t>::max()) {
    throw InputError("skeleton", "mesh would need " + std::to_string(nv) + " vertices, more than 32-bit indices allow");
  }
  m.positions.resize(nv);
  m.normals.resize(nv);
  m.uvs.resize(nv);
  m.indices.resize(ni);
  // Each axis writes its own precomputed ranges: the result does not depend on scheduling.
  auto run = [&](std::size_t lo, std::size_t hi) {
    for (std::size_t a = lo; a < hi; ++a) {
      if (builds[a].active) emit_axis(builds[a], o, m);
    }
  };
  if (o.parallel && n > 16) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 32),
                      [&](const tbb::blocked_range<std::size_t>& r) { run(r.begin(), r.end()); });
  } else {
    run(0, n);
  }
  m.submeshes.push_back({0, 0, static_cast<std::uint32_t>(m.indices.size())});
  return m;
}

}  // namespace

void validate_tube_options(const TubeOptions& o) {
  const std::string src = "tube options";
  if (o.min_radial_segments < 3) throw InputError(src, "min_radial_segments must be at least 3, got " + std::to_string(o.min_radial_segments));
  if (o.max_radial_segments < o.min_radial_segments) {
    throw InputError(src, "max_radial_segments (" + std::to_string(o.max_radial_segments) +
                              ") is below min_radial_segments (" + std::to_string(o.min_radial_segments) + ")");
  }
  if (o.max_radial_segments > 1024) throw InputError(src, "max_radial_segments above 1024");
  auto positive = [&](double x, const char* what) {
    if (!std::isfinite(x) || x <= 0) throw InputError(src, std::string(what) + " must be positive and finite");
  };
  positive(o.reference_radius, "reference_radius");
  positive(o.bark_v_per_circumference, "bark_v_per_circumference");
  positive(o.tiny_radius, "tiny_radius");
  if (!std::isfinite(o.min_radius) || o.min_radius < 0) throw InputError(src, "min_radius must be >= 0 and finite");
  if (!std::isfinite(o.tip_dome_height) || o.tip_dome_height < 0) throw InputError(src, "tip_dome_height must be >= 0 and finite");
  if (o.tip_dome_rings < 0 || o.tip_dome_rings > 64) throw InputError(src, "tip_dome_rings must be in [0, 64]");
}

int radial_segments(double radius, const TubeOptions& o) {
  const double want = std::round(radius / o.reference_radius * o.max_radial_segments);
  return static_cast<int>(std::clamp(want, static_cast<double>(o.min_radial_segments),
                                     static_cast<double>(o.max_radial_segments)));
}

std::vector<TubeFrame> parallel_transport_frames(const std::vector<Eigen::Vector3d>& points,
                                                 const Eigen::Vector3d& initial_normal) {
  return transport(tangents(points), initial_normal);
}

Mesh mesh_skeleton(const Skeleton& skeleton, const TubeOptions& options) {
  validate_tube_options(options);
  const Prepared prep = prepare(skeleton, options);
  return build_mesh(prep, options, Detail{});
}

LodResult mesh_skeleton_lods(const Skeleton& skeleton, const TubeOptions& options, const std::string& name) {
  validate_tube_options(options);
  const Prepared prep = prepare(skeleton, options);
  LodResult out;
  const std::size_t t0 = count_triangles(prep, options, Detail{});
  const double targets[3] = {1.0, 0.40, 0.15};
  for (int level = 0; level < 3; ++level) {
    Detail det;
    if (level > 0 && t0 > 0) {
      // Bisection on the detail scalar (triangles grow with it); keep the closest evaluation.
      // 16 steps resolve d to 2e-5, finer than any change in the (integer) counts.
      double lo = 0.0, hi = 1.0, best_d = 0.0, best_err = 1e300;
      for (int it = 0; it < 16; ++it) {
        const double mid = 0.5 * (lo + hi);
        const double ratio = static_cast<double>(count_triangles(prep, options, Detail{false, mid})) / t0;
        const double err = std::abs(ratio - targets[level]);
        if (err < best_err) {
          best_err = err;
          best_d = mid;
        }
        (ratio > targets[level] ? hi : lo) = mid;
      }
      det = Detail{false, best_d};
    }
    Mesh m = build_mesh(prep, options, det);
    m.name = name + "_LOD" + std::to_string(level);
    out.triangles.push_back(m.triangle_count());
    out.ratios.push_back(t0 > 0 ? static_cast<double>(m.triangle_count()) / t0 : 0.0);
    out.detail.push_back(det.d);
    out.meshes.push_back(std::move(m));
  }
  return out;
}

}  // namespace treerecon

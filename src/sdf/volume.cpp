// The volume's signed distance function and its file format.
#include "treerecon/sdf/volume.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <type_traits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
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

// One primitive's exact distance (Quilez: sdCappedCylinder, sdSphere, sdBox); c: centre on X,
// a: radius (half width), ym / hh: mid height and half height. Shared by the scan and the grid,
// so both give the same bits.
template <PrimitiveKind K>
inline double primitive_sdf(double c, double a, double ym, double hh, double x, double y, double z) {
  const double dx = x - c;
  if constexpr (K == PrimitiveKind::Cylinder) {
    const double qx = std::sqrt(dx * dx + z * z) - a;
    const double qy = std::abs(y - ym) - hh;
    const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0);
    return std::min(std::max(qx, qy), 0.0) + std::sqrt(ox * ox + oy * oy);
  } else if constexpr (K == PrimitiveKind::Sphere) {
    const double dy = y - ym;
    return std::sqrt(dx * dx + dy * dy + z * z) - a;
  } else {
    const double qx = std::abs(dx) - a, qy = std::abs(y - ym) - hh, qz = std::abs(z) - a;
    const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0), oz = std::max(qz, 0.0);
    return std::min(std::max(qx, std::max(qy, qz)), 0.0) + std::sqrt(ox * ox + oy * oy + oz * oz);
  }
}

// One loft segment's distance bound: the circle (centre c + sc t, radius a + sa t, t = height
// above ylo) at the query's height clamped to [ylo, yhi], combined with the caps as in
// sdCappedCylinder. The lateral term's gradient is at most sqrt(1 + (|sc| + |sa|)^2) = 1 / inv_l
// (d/dy of the centre and radius), so scaling by inv_l keeps |grad| <= 1; above and below the
// piece the lateral term does not depend on y, so the two terms' gradients are orthogonal where
// both are positive and the Euclidean combination stays 1-Lipschitz. Zero exactly on the
// frustum's surface; underestimates the distance on steep sides by at most the factor inv_l.
inline double loft_sdf(double c, double a, double sc, double sa, double inv_l, double ylo, double yhi, double ym, double hh,
                       double x, double y, double z) {
  const double t = std::clamp(y, ylo, yhi) - ylo;
  const double dx = x - (c + sc * t);
  const double qx = (std::sqrt(dx * dx + z * z) - (a + sa * t)) * inv_l;
  const double qy = std::abs(y - ym) - hh;
  const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0);
  return std::min(std::max(qx, qy), 0.0) + std::sqrt(ox * ox + oy * oy);
}

// The range of |t| for t in [lo, hi].
inline void abs_range(double lo, double hi, double& amin, double& amax) {
  amin = lo > 0 ? lo : (hi < 0 ? -hi : 0.0);
  amax = std::max(std::abs(lo), std::abs(hi));
}

// Exact range of one primitive's distance over the box [x0, x1] x [u0, u1] x [y0, y1] (u = |z|,
// u0 >= 0): each formula above is nondecreasing in its q components, so the range follows from
// the q ranges (interval arithmetic without overestimation).
template <PrimitiveKind K>
inline void primitive_range(double c, double a, double ym, double hh, const double box[6], double& lo, double& hi) {
  double ax0, ax1, ay0, ay1;
  abs_range(box[0] - c, box[1] - c, ax0, ax1);
  abs_range(box[4] - ym, box[5] - ym, ay0, ay1);
  const double u0 = box[2], u1 = box[3];
  const auto g2 = [](double qx, double qy) {
    const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0);
    return std::min(std::max(qx, qy), 0.0) + std::sqrt(ox * ox + oy * oy);
  };
  if constexpr (K == PrimitiveKind::Cylinder) {
    lo = g2(std::sqrt(ax0 * ax0 + u0 * u0) - a, ay0 - hh);
    hi = g2(std::sqrt(ax1 * ax1 + u1 * u1) - a, ay1 - hh);
  } else if constexpr (K == PrimitiveKind::Sphere) {
    lo = std::sqrt(ax0 * ax0 + ay0 * ay0 + u0 * u0) - a;
    hi = std::sqrt(ax1 * ax1 + ay1 * ay1 + u1 * u1) - a;
  } else {
    const auto g3 = [](double qx, double qy, double qz) {
      const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0), oz = std::max(qz, 0.0);
      return std::min(std::max(qx, std::max(qy, qz)), 0.0) + std::sqrt(ox * ox + oy * oy + oz * oz);
    };
    lo = g3(ax0 - a, ay0 - hh, u0 - a);
    hi = g3(ax1 - a, ay1 - hh, u1 - a);
  }
}

// sin for the disturbance's plane waves (|x| <= 1e6): x = n 2 pi + r (two-part Cody-Waite
// reduction, rounding by the 1.5 * 2^52 trick), |r| <= pi, folded into [-pi/2, pi/2] by
// sin(pi - r) = sin(r), then Taylor to r^13 (truncation (pi/2)^15 / 15! < 7e-10: the
// disturbance is a shape, and the degree-19 series cost 25 % more per evaluation). The SSE2
// version below does the same operations, so both give the same bits.
constexpr double kInv2Pi = 0.15915494309189535, kTwoPiHi = 6.283185307179586, kTwoPiLo = 2.4492935982947064e-16;
constexpr double kRound = 6755399441055744.0, kPi = 3.141592653589793, kHalfPi = 1.5707963267948966;
constexpr int kSinTerms = 6;
constexpr double kSinTaylor[kSinTerms] = {-1.0 / 6, 1.0 / 120, -1.0 / 5040, 1.0 / 362880, -1.0 / 39916800, 1.0 / 6227020800};
inline double wave_sin(double x) {
  const double n = (x * kInv2Pi + kRound) - kRound;
  double r = (x - n * kTwoPiHi) - n * kTwoPiLo;
  r = r > kHalfPi ? kPi - r : r;
  r = r < -kHalfPi ? -kPi - r : r;
  const double r2 = r * r;
  double p = kSinTaylor[kSinTerms - 1];
  for (int i = kSinTerms - 2; i >= 0; --i) p = p * r2 + kSinTaylor[i];
  return r + r * r2 * p;
}
#if defined(__SSE2__)
inline __m128d wave_sin(__m128d x) {
  const __m128d round = _mm_set1_pd(kRound), hp = _mm_set1_pd(kHalfPi), pi = _mm_set1_pd(kPi);
  const __m128d n = _mm_sub_pd(_mm_add_pd(_mm_mul_pd(x, _mm_set1_pd(kInv2Pi)), round), round);
  __m128d r = _mm_sub_pd(_mm_sub_pd(x, _mm_mul_pd(n, _mm_set1_pd(kTwoPiHi))), _mm_mul_pd(n, _mm_set1_pd(kTwoPiLo)));
  __m128d m = _mm_cmpgt_pd(r, hp);
  r = _mm_or_pd(_mm_and_pd(m, _mm_sub_pd(pi, r)), _mm_andnot_pd(m, r));
  m = _mm_cmplt_pd(r, _mm_sub_pd(_mm_setzero_pd(), hp));
  r = _mm_or_pd(_mm_and_pd(m, _mm_sub_pd(_mm_sub_pd(_mm_setzero_pd(), pi), r)), _mm_andnot_pd(m, r));
  const __m128d r2 = _mm_mul_pd(r, r);
  __m128d p = _mm_set1_pd(kSinTaylor[kSinTerms - 1]);
  for (int i = kSinTerms - 2; i >= 0; --i) p = _mm_add_pd(_mm_mul_pd(p, r2), _mm_set1_pd(kSinTaylor[i]));
  return _mm_add_pd(r, _mm_mul_pd(_mm_mul_pd(r, r2), p));
}
#endif

// Calls f(std::integral_constant<PrimitiveKind, K>) for the runtime kind (hoists the switch out
// of the hot loops).
template <class F>
inline decltype(auto) dispatch_kind(PrimitiveKind kind, F&& f) {
  switch (kind) {
    case PrimitiveKind::Sphere: return f(std::integral_constant<PrimitiveKind, PrimitiveKind::Sphere>{});
    case PrimitiveKind::Box: return f(std::integral_constant<PrimitiveKind, PrimitiveKind::Box>{});
    case PrimitiveKind::Cylinder: break;
    case PrimitiveKind::Loft: break;  // handled by the callers (loft_sdf)
  }
  return f(std::integral_constant<PrimitiveKind, PrimitiveKind::Cylinder>{});
}
}  // namespace

std::string to_string(PrimitiveKind kind) {
  switch (kind) {
    case PrimitiveKind::Cylinder: return "cylinder";
    case PrimitiveKind::Sphere: return "sphere";
    case PrimitiveKind::Box: return "box";
    case PrimitiveKind::Loft: return "loft";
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
    if (!(p.left + p.right > 0)) throw InputError(where, at + "left + right (the width) must be > 0");
    if (kind_ == PrimitiveKind::Loft && (std::isnan(p.left_top) != std::isnan(p.right_top) ||
                                        (!std::isnan(p.left_top) && (!std::isfinite(p.left_top) || !std::isfinite(p.right_top) ||
                                                                     !(p.left_top + p.right_top > 0)))))
      throw InputError(where, at + "left_top and right_top: both finite with left_top + right_top > 0, or neither");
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
    if (kind_ != PrimitiveKind::Loft) derived_.push_back(d);  // the loft's pieces follow
  }
  if (kind_ == PrimitiveKind::Loft) {
    for (const LoftSegment& s : loft_segments()) {
      Derived d;
      const double h = s.y1 - s.y0;
      d.c = s.c0;
      d.a = s.a0;
      d.sc = (s.c1 - s.c0) / h;
      d.sa = (s.a1 - s.a0) / h;
      d.inv_l = 1.0 / std::sqrt(1.0 + (std::abs(d.sc) + std::abs(d.sa)) * (std::abs(d.sc) + std::abs(d.sa)));
      d.ylo = s.y0;
      d.yhi = s.y1;
      d.ym = 0.5 * (s.y0 + s.y1);
      d.hh = 0.5 * h;
      derived_.push_back(d);
    }
  }
  // Radial reach from the axis (a loft piece's |c| + a is convex in height: its ends bound it).
  const auto reach_of = [&](const Derived& d) {
    if (kind_ == PrimitiveKind::Box) return std::abs(d.c) + d.a * std::sqrt(2.0);
    const double h = d.yhi - d.ylo;
    const double r0 = std::abs(d.c) + d.a;
    return kind_ == PrimitiveKind::Loft ? std::max(r0, std::abs(d.c + d.sc * h) + d.a + d.sa * h) : r0;
  };
  inv_l_min_ = 1.0;
  for (const auto& d : derived_) inv_l_min_ = std::min(inv_l_min_, d.inv_l);
  // Blocks with the prefix maximum of yhi (monotone, for the binary search) and the suffix
  // minimum of ylo (so a scan can stop once everything further is too far above or below).
  blocks_.clear();
  for (std::size_t b = 0; b < derived_.size(); b += kBlock) {
    Block blk{kInf, -kInf, 0.0, static_cast<std::uint32_t>(b),
              static_cast<std::uint32_t>(std::min(derived_.size(), b + kBlock))};
    for (std::size_t i = blk.first; i < blk.last; ++i) {
      blk.ylo = std::min(blk.ylo, derived_[i].ylo);
      blk.yhi = std::max(blk.yhi, derived_[i].yhi);
      blk.reach = std::max(blk.reach, reach_of(derived_[i]));
    }
    blocks_.push_back(blk);
  }
  const std::size_t n = derived_.size();
  reach_of_.resize(n);
  for (std::size_t i = 0; i < n; ++i) reach_of_[i] = reach_of(derived_[i]);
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
  build_grid();
}

void Volume::build_grid() {
  grid_ = Grid{};
  const std::size_t n = derived_.size();
  if (n == 0 || n > 65535) return;  // uint16 candidate indices; beyond that the scan serves
  // Domain: the bounds with a 15 % margin on each side (queries near the volume: meshing,
  // tracing, growth, benchmarks), u = |z| from 0. Cubic cells, about kCells of them.
  constexpr double kCells = 1 << 16;  // measured: finer grids lose more to cache misses than they save
  constexpr int kTop = 16;  // cells per side of a top block (a power of two): refined by halving
  const Aabb3d b = bounds();
  const Eigen::Vector3d size = b.sizes().cwiseMax(1e-9);
  const double mx = 0.15 * size.x(), my = 0.15 * size.y(), mu = 0.15 * size.z();
  const double ex = size.x() + 2 * mx, ey = size.y() + 2 * my, eu = std::max(std::abs(b.min().z()), b.max().z()) + mu;
  const double h = std::cbrt(ex * ey * eu / kCells);
  if (!(h > 0) || !std::isfinite(h)) return;
  Grid g;
  g.x0 = b.min().x() - mx;
  g.u0 = 0;
  g.y0 = b.min().y() - my;
  g.inv = 1.0 / h;
  g.nx = std::clamp(static_cast<int>(std::ceil(ex * g.inv)), 1, 4096);
  g.nu = std::clamp(static_cast<int>(std::ceil(eu * g.inv)), 1, 4096);
  g.ny = std::clamp(static_cast<int>(std::ceil(ey * g.inv)), 1, 4096);
  const std::size_t cells = static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.nu) * static_cast<std::size_t>(g.ny);
  if (cells > (std::size_t{1} << 23)) return;
  const int bx = (g.nx + kTop - 1) / kTop, bu = (g.nu + kTop - 1) / kTop, by = (g.ny + kTop - 1) / kTop;
  const std::size_t blocks = static_cast<std::size_t>(bx) * static_cast<std::size_t>(bu) * static_cast<std::size_t>(by);
  // Slack for rounding: boxes are widened by eps, and a primitive is dropped only when its lower
  // bound exceeds the threshold by more than eps, so computed values cannot cross it.
  const double eps = 1e-9 * (1.0 + std::max({ex, ey, eu}));
  const double k = blend_;
  const auto cell_index = [&](int x, int u, int y) {
    return (static_cast<std::size_t>(y) * static_cast<std::size_t>(g.nu) + static_cast<std::size_t>(u)) * static_cast<std::size_t>(g.nx) +
           static_cast<std::size_t>(x);
  };
  // Keeps the members of `from` whose range over the cells [x0, x1) x [u0, u1) x [y0, y1) can
  // reach min(second smallest upper bound, smallest upper bound + k): elsewhere they are
  // neither of the two nearest nor within k of the nearest, so the smooth minimum cannot see
  // them (the threshold from a superset's bounds is only larger: still exact).
  const auto select = [&](const std::vector<std::uint16_t>& from, int x0, int x1, int u0, int u1, int y0, int y1,
                          std::vector<double>& lo, std::vector<std::uint16_t>& to) {
    const double box[6] = {g.x0 + x0 * h - eps, g.x0 + x1 * h + eps, std::max(0.0, g.u0 + u0 * h - eps),
                           g.u0 + u1 * h + eps, g.y0 + y0 * h - eps, g.y0 + y1 * h + eps};
    lo.resize(from.size());
    double t1 = kInf, t2 = kInf;
    if (kind_ == PrimitiveKind::Loft) {
      // A loft piece is 1-Lipschitz (in x, |z|, y): its value at the box centre, plus or minus
      // the half diagonal, bounds it over the box.
      const double cx = 0.5 * (box[0] + box[1]), cu = 0.5 * (box[2] + box[3]), cy = 0.5 * (box[4] + box[5]);
      const double hd = 0.5 * std::sqrt((box[1] - box[0]) * (box[1] - box[0]) + (box[3] - box[2]) * (box[3] - box[2]) +
                                        (box[5] - box[4]) * (box[5] - box[4])) + eps;
      for (std::size_t j = 0; j < from.size(); ++j) {
        const Derived& q = derived_[from[j]];
        const double v = loft_sdf(q.c, q.a, q.sc, q.sa, q.inv_l, q.ylo, q.yhi, q.ym, q.hh, cx, cy, cu);
        lo[j] = v - hd;
        const double hi = v + hd;
        t2 = std::min(t2, std::max(t1, hi));
        t1 = std::min(t1, hi);
      }
    } else dispatch_kind(kind_, [&](auto kt) {
      for (std::size_t j = 0; j < from.size(); ++j) {
        const Derived& q = derived_[from[j]];
        double hi;
        primitive_range<decltype(kt)::value>(q.c, q.a, q.ym, q.hh, box, lo[j], hi);
        t2 = std::min(t2, std::max(t1, hi));
        t1 = std::min(t1, hi);
      }
    });
    const double t = std::min(t2, t1 + k) + eps;
    to.clear();
    for (std::size_t j = 0; j < from.size(); ++j)
      if (lo[j] <= t) to.push_back(from[j]);
  };
  std::vector<std::uint16_t> all(n);
  for (std::size_t i = 0; i < n; ++i) all[i] = static_cast<std::uint16_t>(i);
  // Per top block (in parallel; each cell is written by exactly one task): halve the box down
  // to single cells, each level filtering its parent's list. A cell keeps the index range
  // spanned by its list (a superset, evaluated with contiguous SIMD loads; still exact).
  g.range.assign(cells, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks), [&](const auto& r) {
    // One list per level of the recursion (kTop = 16: 5 levels), owned by this task.
    std::vector<std::vector<std::uint16_t>> level(8);
    std::vector<double> lo;
    for (std::size_t bi = r.begin(); bi < r.end(); ++bi) {
      const int ix = static_cast<int>(bi % static_cast<std::size_t>(bx));
      const int iu = static_cast<int>((bi / static_cast<std::size_t>(bx)) % static_cast<std::size_t>(bu));
      const int iy = static_cast<int>(bi / (static_cast<std::size_t>(bx) * static_cast<std::size_t>(bu)));
      const auto refine = [&](auto&& self, const std::vector<std::uint16_t>& parent, std::size_t depth, int x0, int u0, int y0,
                              int side) -> void {
        const int x1 = std::min(g.nx, x0 + side), u1 = std::min(g.nu, u0 + side), y1 = std::min(g.ny, y0 + side);
        if (x0 >= x1 || u0 >= u1 || y0 >= y1) return;
        if (depth >= level.size()) throw InternalError("volume", "candidate grid: recursion too deep");
        auto& mine = level[depth];
        select(parent, x0, x1, u0, u1, y0, y1, lo, mine);
        if (side == 1) {
          std::uint32_t first = 0, last = 0;
          if (!mine.empty()) {
            const auto [mn, mx2] = std::minmax_element(mine.begin(), mine.end());
            first = *mn;
            last = static_cast<std::uint32_t>(*mx2) + 1;
          }
          g.range[cell_index(x0, u0, y0)] = first | (last << 16);
          return;
        }
        const int s = side / 2;
        for (int dy = 0; dy < 2; ++dy)
          for (int du = 0; du < 2; ++du)
            for (int dx = 0; dx < 2; ++dx) self(self, mine, depth + 1, x0 + dx * s, u0 + du * s, y0 + dy * s, s);
      };
      refine(refine, all, 0, ix * kTop, iu * kTop, iy * kTop, kTop);
    }
  });
  std::size_t sum = 0;
  for (const std::uint32_t rg : g.range) sum += (rg >> 16) - (rg & 0xffffu);
  g.mean = static_cast<double>(sum) / static_cast<double>(cells);
  g.c.resize(n);
  g.a.resize(n);
  g.ym.resize(n);
  g.hh.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    g.c[i] = derived_[i].c;
    g.a[i] = derived_[i].a;
    g.ym[i] = derived_[i].ym;
    g.hh[i] = derived_[i].hh;
  }
  grid_ = std::move(g);
}

std::vector<LoftSegment> Volume::loft_segments() const {
  std::vector<LoftSegment> out;
  if (kind_ != PrimitiveKind::Loft) return out;
  for (const auto& p : primitives_) {
    const double lt = std::isnan(p.left_top) ? p.left : p.left_top, rt = std::isnan(p.right_top) ? p.right : p.right_top;
    out.push_back({p.y0, p.y1, 0.5 * (p.right - p.left), 0.5 * (p.right + p.left), 0.5 * (rt - lt), 0.5 * (rt + lt)});
  }
  return out;
}

std::vector<std::array<double, 4>> Volume::waves() const {
  std::vector<std::array<double, 4>> out;
  for (const auto& w : waves_) out.push_back({w.kx, w.ky, w.kz, w.phase});
  return out;
}

double Volume::primitive_distance(std::size_t i, double x, double y, double z) const {
  const Derived& d = derived_[i];
  if (kind_ == PrimitiveKind::Loft) return loft_sdf(d.c, d.a, d.sc, d.sa, d.inv_l, d.ylo, d.yhi, d.ym, d.hh, x, y, z);
  return dispatch_kind(kind_, [&](auto k) { return primitive_sdf<decltype(k)::value>(d.c, d.a, d.ym, d.hh, x, y, z); });
}

double Volume::scan_distance(double x, double y, double z) const {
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
    const double gr = std::max(rho - reach_of_[i], 0.0) * d.inv_l;  // loft: its lateral term is scaled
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

double Volume::raw_distance(double x, double y, double z) const {
  const Grid& g = grid_;
  const double u = std::abs(z);
  const double fx = (x - g.x0) * g.inv, fu = (u - g.u0) * g.inv, fy = (y - g.y0) * g.inv;
  // Outside the grid, or NaN (every comparison false): the scan.
  if (!(fx >= 0 && fx < g.nx && fu >= 0 && fu < g.nu && fy >= 0 && fy < g.ny)) return scan_distance(x, y, z);
  const std::uint32_t rg = g.range[(static_cast<std::size_t>(fy) * static_cast<std::size_t>(g.nu) + static_cast<std::size_t>(fu)) *
                                       static_cast<std::size_t>(g.nx) + static_cast<std::size_t>(fx)];
  std::size_t i = rg & 0xffffu;
  const std::size_t last = rg >> 16;
  double d1 = kInf, d2 = kInf;
  // The two smallest values (the scan's d1, d2); branch-free.
  const auto take = [](double v, double& s1, double& s2) {
    s2 = std::min(s2, std::max(s1, v));
    s1 = std::min(s1, v);
  };
  if (kind_ == PrimitiveKind::Cylinder) {
    // Cylinders are ranked by a key that needs one square root, not two: outside (max(qx, qy) >
    // 0) the squared distance ox^2 + oy^2, inside the (negative) distance max(qx, qy); the key is
    // monotone in the distance, and the distance of the two smallest keys is recovered with the
    // same operations as primitive_sdf (min(max, 0) is 0 outside, sqrt(0) is 0 inside).
    double k1 = kInf, k2 = kInf;
    const double z2 = z * z;
#if defined(__SSE2__)
    if (i + 2 <= last) {
      const __m128d X = _mm_set1_pd(x), Z2 = _mm_set1_pd(z2), Y = _mm_set1_pd(y), zero = _mm_setzero_pd();
      const __m128d no_sign = _mm_castsi128_pd(_mm_set1_epi64x(0x7fffffffffffffffLL));
      __m128d v1 = _mm_set1_pd(kInf), v2 = v1;
      for (; i + 2 <= last; i += 2) {
        const __m128d dx = _mm_sub_pd(X, _mm_loadu_pd(g.c.data() + i));
        const __m128d qx = _mm_sub_pd(_mm_sqrt_pd(_mm_add_pd(_mm_mul_pd(dx, dx), Z2)), _mm_loadu_pd(g.a.data() + i));
        const __m128d qy = _mm_sub_pd(_mm_and_pd(_mm_sub_pd(Y, _mm_loadu_pd(g.ym.data() + i)), no_sign), _mm_loadu_pd(g.hh.data() + i));
        const __m128d ox = _mm_max_pd(qx, zero), oy = _mm_max_pd(qy, zero), mq = _mm_max_pd(qx, qy);
        const __m128d out = _mm_add_pd(_mm_mul_pd(ox, ox), _mm_mul_pd(oy, oy));
        const __m128d outside = _mm_cmpgt_pd(mq, zero);
        const __m128d key = _mm_or_pd(_mm_and_pd(outside, out), _mm_andnot_pd(outside, mq));
        v2 = _mm_min_pd(v2, _mm_max_pd(v1, key));
        v1 = _mm_min_pd(v1, key);
      }
      double a1[2], a2[2];
      _mm_storeu_pd(a1, v1);
      _mm_storeu_pd(a2, v2);
      k1 = std::min(a1[0], a1[1]);
      k2 = std::min(std::max(a1[0], a1[1]), std::min(a2[0], a2[1]));
    }
#endif
    for (; i < last; ++i) {
      const double dx = x - g.c[i];
      const double qx = std::sqrt(dx * dx + z2) - g.a[i];
      const double qy = std::abs(y - g.ym[i]) - g.hh[i];
      const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0), mq = std::max(qx, qy);
      take(mq > 0 ? ox * ox + oy * oy : mq, k1, k2);
    }
    const auto distance_of = [](double key) { return key > 0 ? std::sqrt(key) : std::min(key, 0.0) + 0.0; };
    d1 = distance_of(k1);
    d2 = distance_of(k2);
  } else if (kind_ == PrimitiveKind::Loft) {
    for (; i < last; ++i) {
      const Derived& q = derived_[i];
      take(loft_sdf(q.c, q.a, q.sc, q.sa, q.inv_l, q.ylo, q.yhi, q.ym, q.hh, x, y, z), d1, d2);
    }
  } else {
    dispatch_kind(kind_, [&](auto k) {
      for (; i < last; ++i) take(primitive_sdf<decltype(k)::value>(g.c[i], g.a[i], g.ym[i], g.hh[i], x, y, z), d1, d2);
    });
  }
  return d2 == kInf ? d1 : smin(d1, d2, blend_);
}

double Volume::distance(const Eigen::Vector3d& p) const { return disturbed(p, raw_distance(p.x(), p.y(), p.z())); }

double Volume::distance_reference(const Eigen::Vector3d& p) const {
  return disturbed(p, scan_distance(p.x(), p.y(), p.z()));
}

void Volume::distance(const Eigen::Vector3d* points, double* out, std::size_t n) const {
  for (std::size_t i = 0; i < n; ++i) out[i] = distance(points[i]);
}

double Volume::disturbed(const Eigen::Vector3d& p, double f) const {
  if (waves_.empty()) return f;
  const double zc = std::min(std::abs(p.z()), asym_s_);
  if (zc == 0) return f / lip_;  // P = 0 on the z = 0 plane (the front projection)
  // The plane waves' phases, then their sines two at a time.
  constexpr std::size_t kMaxWaves = 4;  // prepare() makes exactly 4
  double arg[kMaxWaves], sn[kMaxWaves];
  const std::size_t nw = std::min(waves_.size(), kMaxWaves);
  bool small = true;
  for (std::size_t i = 0; i < nw; ++i) {
    const Wave& w = waves_[i];
    arg[i] = w.kx * p.x() + w.ky * p.y() + w.kz * p.z() + w.phase;
    small = small && std::abs(arg[i]) <= 1e6;
  }
  std::size_t i = 0;
  if (!small) {
    for (; i < nw; ++i) sn[i] = std::sin(arg[i]);  // far away (beyond the reduction's range)
  }
#if defined(__SSE2__)
  for (; i + 2 <= nw; i += 2) _mm_storeu_pd(sn + i, wave_sin(_mm_loadu_pd(arg + i)));
#endif
  for (; i < nw; ++i) sn[i] = wave_sin(arg[i]);
  double m = 0;
  for (std::size_t j = 0; j < nw; ++j) m += sn[j];
  m = 0.5 + 0.5 * m / static_cast<double>(nw);
  const double P = asymmetry_.amplitude * zc * m;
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
  const double gr = std::max(rho - reach_, 0.0) * inv_l_min_;
  return (std::sqrt(gy * gy + gr * gr) - 0.25 * blend_) / lip_;
}

Aabb3d Volume::bounds() const {
  double l = 0, r = 0, a = 0;
  for (const auto& d : derived_) {
    const double h = d.yhi - d.ylo;
    for (const double t : {0.0, h}) {  // a loft piece's extremes are at its ends (others: sc = sa = 0)
      const double c = d.c + d.sc * t, ad = d.a + d.sa * t;
      l = std::max(l, ad - c);
      r = std::max(r, ad + c);
      a = std::max(a, ad);
    }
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
  for (const auto& p : primitives_) {
    nlohmann::json q = {{"y0", p.y0}, {"y1", p.y1}, {"left", p.left}, {"right", p.right}};
    if (kind_ == PrimitiveKind::Loft && !std::isnan(p.left_top)) {
      q["left_top"] = p.left_top;
      q["right_top"] = p.right_top;
    }
    prims.push_back(std::move(q));
  }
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
    else if (k == "loft") kind = PrimitiveKind::Loft;
    else throw InputError(source, "/primitive: must be loft, cylinder, sphere or box");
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
    VolumePrimitive q{get_number(arr[i], "y0", at, source), get_number(arr[i], "y1", at, source),
                      get_number(arr[i], "left", at, source), get_number(arr[i], "right", at, source)};
    if (arr[i].contains("left_top") || arr[i].contains("right_top")) {
      q.left_top = get_number(arr[i], "left_top", at, source);
      q.right_top = get_number(arr[i], "right_top", at, source);
    }
    prims.push_back(q);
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

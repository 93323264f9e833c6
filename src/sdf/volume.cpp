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

// sin(x) by Cody-Waite reduction modulo pi (Cephes' three-part constant, so n * kPi1 is exact)
// and the Taylor series on [-pi/2, pi/2] up to x^17 (truncation < 5e-14); std::sin beyond
// |x| = 1e6. About 4x cheaper than glibc's sin, which dominated the disturbance.
inline double fast_sin(double x) {
  if (!(std::abs(x) <= 1e6)) return std::sin(x);
  constexpr double kPi1 = 3.14159250259399414062, kPi2 = 1.50995788317231927067e-7, kPi3 = 1.07806057163162381058e-14;
  constexpr double kRound = 6755399441055744.0;  // 1.5 * 2^52: adding and subtracting rounds to an integer
  const double n = (x * (1.0 / M_PI) + kRound) - kRound;
  const double r = ((x - n * kPi1) - n * kPi2) - n * kPi3;
  const double r2 = r * r;
  double p = 1.0 / 355687428096000.0;  // 1/17!
  p = p * r2 - 1.0 / 1307674368000.0;
  p = p * r2 + 1.0 / 6227020800.0;
  p = p * r2 - 1.0 / 39916800.0;
  p = p * r2 + 1.0 / 362880.0;
  p = p * r2 - 1.0 / 5040.0;
  p = p * r2 + 1.0 / 120.0;
  p = p * r2 - 1.0 / 6.0;
  const double s = r + r * r2 * p;
  return (static_cast<std::int64_t>(n) & 1) ? -s : s;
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
  build_grid();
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

// Interval bounds of one primitive's distance over an axis-aligned box [lo, hi] with lo.z >= 0
// (every kind is symmetric in z). Each distance formula is monotone in its q components, so
// the bounds of q give the bounds of the distance (interval arithmetic, exact up to rounding).
void Volume::primitive_bounds(std::size_t i, const double lo[3], const double hi[3], double& dl, double& du) const {
  const Derived& d = derived_[i];
  const auto f2 = [](double qx, double qy) {
    return std::min(std::max(qx, qy), 0.0) + std::sqrt(std::max(qx, 0.0) * std::max(qx, 0.0) + std::max(qy, 0.0) * std::max(qy, 0.0));
  };
  // |x - c| and |y - ym| over the box.
  const double ax_lo = std::max({lo[0] - d.c, 0.0, d.c - hi[0]}), ax_hi = std::max(std::abs(lo[0] - d.c), std::abs(hi[0] - d.c));
  const double ay_lo = std::max({lo[1] - d.ym, 0.0, d.ym - hi[1]}), ay_hi = std::max(std::abs(lo[1] - d.ym), std::abs(hi[1] - d.ym));
  switch (kind_) {
    case PrimitiveKind::Cylinder:
      dl = f2(std::sqrt(ax_lo * ax_lo + lo[2] * lo[2]) - d.a, ay_lo - d.hh);
      du = f2(std::sqrt(ax_hi * ax_hi + hi[2] * hi[2]) - d.a, ay_hi - d.hh);
      return;
    case PrimitiveKind::Sphere:
      dl = std::sqrt(ax_lo * ax_lo + ay_lo * ay_lo + lo[2] * lo[2]) - d.a;
      du = std::sqrt(ax_hi * ax_hi + ay_hi * ay_hi + hi[2] * hi[2]) - d.a;
      return;
    case PrimitiveKind::Box: {
      const auto f3 = [](double qx, double qy, double qz) {
        const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0), oz = std::max(qz, 0.0);
        return std::min(std::max(qx, std::max(qy, qz)), 0.0) + std::sqrt(ox * ox + oy * oy + oz * oz);
      };
      dl = f3(ax_lo - d.a, ay_lo - d.hh, lo[2] - d.a);
      du = f3(ax_hi - d.a, ay_hi - d.hh, hi[2] - d.a);
      return;
    }
  }
  dl = -kInf;
  du = kInf;
}

// A primitive whose lower bound over a cell reaches (least upper bound + blend) is never among
// the primitives that change smin there: the nearest one is within the least upper bound, and
// smin(d1, d2) = d1 once d2 >= d1 + k. Candidates are found per block of kGridBlock^3 cells
// first (a block's candidates include those of its cells), so building costs O(cells x local
// candidates), not O(cells x primitives).
void Volume::build_grid() {
  constexpr int kGridBlock = 4;
  // ~32k cells: measured best for 100 primitives (finer grids lose more to cache misses than
  // they save in candidates; coarser ones evaluate more candidates).
  constexpr double kTargetCells = 1 << 15;
  cand_.clear();
  cell_first_.clear();
  const Aabb3d b = bounds();
  const double margin = 0.25 * b.sizes().maxCoeff();
  const double lo[3] = {b.min().x() - margin, b.min().y() - margin, 0.0};
  const double hi[3] = {b.max().x() + margin, b.max().y() + margin, std::max(-b.min().z(), b.max().z()) + margin};
  const double vol = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
  if (!(vol > 0) || !std::isfinite(vol)) return;
  const double h = std::cbrt(vol / kTargetCells);
  for (int a = 0; a < 3; ++a) {
    g_n_[a] = std::clamp(static_cast<int>(std::ceil((hi[a] - lo[a]) / h)), 1, 1024);
    g_lo_[a] = lo[a];
    g_inv_[a] = g_n_[a] / (hi[a] - lo[a]);
  }
  const auto cell_box = [&](int ix, int iy, int iz, int span, double clo[3], double chi[3]) {
    const int idx[3] = {ix, iy, iz};
    for (int a = 0; a < 3; ++a) {
      const double w = (hi[a] - lo[a]) / g_n_[a];
      clo[a] = lo[a] + w * idx[a];
      chi[a] = std::min(hi[a], lo[a] + w * (idx[a] + span));
      // Widen by a hair so the query's cell rounding can never fall outside its box.
      const double eps = 1e-9 * (1.0 + std::abs(clo[a]) + std::abs(chi[a]));
      clo[a] -= eps;
      chi[a] += eps;
    }
    clo[2] = std::max(clo[2], 0.0);
  };
  const auto slack = [](double v) { return 1e-9 * (1.0 + std::abs(v)); };
  const std::size_t n = derived_.size();
  std::vector<double> dl(n), du(n);  // per primitive, for the block stage
  // Candidates of each block.
  const int nb[3] = {(g_n_[0] + kGridBlock - 1) / kGridBlock, (g_n_[1] + kGridBlock - 1) / kGridBlock,
                     (g_n_[2] + kGridBlock - 1) / kGridBlock};
  std::vector<std::vector<std::uint32_t>> block_cand(static_cast<std::size_t>(nb[0]) * nb[1] * nb[2]);
  for (int by = 0; by < nb[1]; ++by)
    for (int bz = 0; bz < nb[2]; ++bz)
      for (int bx = 0; bx < nb[0]; ++bx) {
        double clo[3], chi[3];
        cell_box(bx * kGridBlock, by * kGridBlock, bz * kGridBlock, kGridBlock, clo, chi);
        double ub = kInf;
        for (std::size_t i = 0; i < n; ++i) {
          primitive_bounds(i, clo, chi, dl[i], du[i]);
          ub = std::min(ub, du[i]);
        }
        const double t = ub + slack(ub) + blend_;
        auto& list = block_cand[(static_cast<std::size_t>(by) * nb[2] + bz) * nb[0] + bx];
        for (std::size_t i = 0; i < n; ++i)
          if (dl[i] - slack(dl[i]) < t) list.push_back(static_cast<std::uint32_t>(i));
      }
  // Candidates of each cell, sorted by their lower bound, cells in (y, z, x) order. Rows of
  // cells are independent (built in parallel, concatenated in order: deterministic).
  struct Row {
    std::vector<Candidate> cand;
    std::vector<std::uint32_t> count;
  };
  std::vector<Row> rows(static_cast<std::size_t>(g_n_[1]));
  tbb::parallel_for(0, g_n_[1], [&](int iy) {
    Row& row = rows[static_cast<std::size_t>(iy)];
    std::vector<double> cl, cu;
    std::vector<Candidate> local;
    for (int iz = 0; iz < g_n_[2]; ++iz)
      for (int ix = 0; ix < g_n_[0]; ++ix) {
        const auto& list =
            block_cand[(static_cast<std::size_t>(iy / kGridBlock) * nb[2] + iz / kGridBlock) * nb[0] + ix / kGridBlock];
        cl.resize(list.size());
        cu.resize(list.size());
        double clo[3], chi[3];
        cell_box(ix, iy, iz, 1, clo, chi);
        double ub = kInf;
        for (std::size_t k = 0; k < list.size(); ++k) {
          primitive_bounds(list[k], clo, chi, cl[k], cu[k]);
          ub = std::min(ub, cu[k]);
        }
        const double t = ub + slack(ub) + blend_;
        local.clear();
        for (std::size_t k = 0; k < list.size(); ++k) {
          const double l = cl[k] - slack(cl[k]);
          if (l >= t) continue;
          // Round the bound down to float so it stays a lower bound.
          float lf = static_cast<float>(l);
          if (static_cast<double>(lf) > l) lf = std::nextafter(lf, -std::numeric_limits<float>::infinity());
          local.push_back({lf, list[k]});
        }
        std::sort(local.begin(), local.end(), [](const Candidate& p, const Candidate& q) {
          return p.lb < q.lb || (p.lb == q.lb && p.i < q.i);
        });
        row.count.push_back(static_cast<std::uint32_t>(local.size()));
        row.cand.insert(row.cand.end(), local.begin(), local.end());
      }
  });
  const std::size_t cells = static_cast<std::size_t>(g_n_[0]) * g_n_[1] * g_n_[2];
  cell_first_.reserve(cells + 1);
  for (const Row& row : rows) {
    std::uint32_t first = static_cast<std::uint32_t>(cand_.size());
    for (const std::uint32_t c : row.count) {
      cell_first_.push_back(first);
      first += c;
    }
    cand_.insert(cand_.end(), row.cand.begin(), row.cand.end());
  }
  cell_first_.push_back(static_cast<std::uint32_t>(cand_.size()));
}

double Volume::raw_distance(double x, double y, double z) const {
  const double az = std::abs(z);
  const double fx = (x - g_lo_[0]) * g_inv_[0], fy = (y - g_lo_[1]) * g_inv_[1], fz = az * g_inv_[2];
  // Outside the grid (or NaN): the scan over the height-ordered stack.
  if (!(fx >= 0 && fy >= 0 && fx < g_n_[0] && fy < g_n_[1] && fz < g_n_[2])) return raw_distance_scan(x, y, z);
  const std::size_t cell = (static_cast<std::size_t>(fy) * static_cast<std::size_t>(g_n_[2]) + static_cast<std::size_t>(fz)) *
                               static_cast<std::size_t>(g_n_[0]) + static_cast<std::size_t>(fx);
  const Candidate* const first = cand_.data() + cell_first_[cell];
  const Candidate* const end = cand_.data() + cell_first_[cell + 1];
  const double rho = std::sqrt(x * x + z * z);
  const auto nearest_two = [&](auto&& eval) {
    double d1 = kInf, d2 = kInf;
    for (const Candidate* c = first; c != end; ++c) {
      // Sorted by lower bound: nothing further can reach min(d2, d1 + k).
      const double t = std::min(d2, d1 + blend_);
      if (static_cast<double>(c->lb) >= t) break;
      // The query's own bound from the primitive's bounding cylinder around the axis (tight
      // far from the volume, where the cell's bound is loose): skip without the square roots.
      const Derived& d = derived_[c->i];
      const double gy = std::max({d.ylo - y, y - d.yhi, 0.0}), gr = std::max(rho - reach_of_[c->i], 0.0);
      const double lb2 = gy * gy + gr * gr;
      if (lb2 > 0 && (t < 0 || lb2 >= t * t)) continue;
      // The two smallest so far, branch free.
      const double v = eval(c->i);
      d2 = std::min(d2, std::max(d1, v));
      d1 = std::min(d1, v);
    }
    return d2 == kInf ? d1 : smin(d1, d2, blend_);
  };
  if (kind_ == PrimitiveKind::Cylinder) {
    // The common kind inlined (same formula as primitive_distance).
    const double z2 = z * z;
    return nearest_two([&](std::uint32_t i) {
      const Derived& d = derived_[i];
      const double dx = x - d.c;
      const double qx = std::sqrt(dx * dx + z2) - d.a;
      const double qy = std::abs(y - d.ym) - d.hh;
      const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0);
      return std::min(std::max(qx, qy), 0.0) + std::sqrt(ox * ox + oy * oy);
    });
  }
  return nearest_two([&](std::uint32_t i) { return primitive_distance(i, x, y, z); });
}

double Volume::raw_distance_scan(double x, double y, double z) const {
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
  for (const auto& w : waves_) m += fast_sin(w.kx * p.x() + w.ky * p.y() + w.kz * p.z() + w.phase);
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

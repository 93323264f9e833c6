#pragma once
// The bounding volume of the single-view method: a stack of primitives along a vertical trunk
// axis, measured from a tree silhouette, as a signed distance function (negative inside).
//
// Frame (glTF's): metres, Y up, the photo's camera looks along -Z, image right is +X, the root
// sits at the origin, the axis is the Y axis.
//
// Primitive i spans heights [y0, y1] and reaches `left` metres towards -X and `right` towards +X
// (the silhouette's row span, measured from the axis). Around the axis the two sides are joined
// by the circle through both silhouette points: centre c = (right - left) / 2 on X, radius
// a = (right + left) / 2, so the radius at azimuth phi (0 = +X) runs smoothly from `right` to
// `left`: r(phi) = c cos(phi) + sqrt(a^2 - c^2 sin^2(phi)). Seen from the front the volume covers
// exactly [-left, right]; from the side it is as wide as the mean, and the distance stays exact
// for one primitive (a linear blend in phi is not Lipschitz near the axis).
// Primitives are combined by the polynomial smooth minimum (Quilez) of the two nearest ones,
// which is order independent and keeps the bound; an optional seeded disturbance thins the
// volume away from the z = 0 plane to break the rotational symmetry without changing the front
// silhouette. The result is a distance bound: |f(a) - f(b)| <= |a - b|.
//
// The loft (the default kind, `loft`) joins the steps instead of stacking them: a primitive's
// `left`/`right` are its values at y0 and `left_top`/`right_top` at y1, linear in between (a
// lofted surface through the rows; build_volume fits the knots to the rows, continuous from one
// primitive to the next), so neither the volume nor what grows in it shows the stack's horizontal
// layers. Pieces meet with equal caps, so they are joined by the plain minimum (blend 0 by
// default: the smooth minimum of two abutting pieces bulges by k / 4 at every seam).
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "treerecon/core/progress.h"
#include "treerecon/core/report.h"
#include "treerecon/core/types.h"
#include "treerecon/image/image.h"

namespace treerecon {

enum class PrimitiveKind : std::uint8_t { Cylinder, Sphere, Box, Loft };
std::string to_string(PrimitiveKind kind);

// One piece of a loft: centre and radius at its bottom (y0) and top (y1), linear in between.
struct LoftSegment {
  double y0 = 0, y1 = 0;
  double c0 = 0, a0 = 0, c1 = 0, a1 = 0;
};

struct VolumePrimitive {
  double y0 = 0, y1 = 0;       // metres, y0 < y1
  double left = 0, right = 0;  // metres from the axis to the row's edges (towards -X / +X), left + right > 0;
                               // one may be < 0: a row beside the axis (a leaning trunk, a stem)
  // Loft only: the edges at y1 (NaN: the same as at y0). Other kinds ignore them.
  double left_top = std::numeric_limits<double>::quiet_NaN(), right_top = std::numeric_limits<double>::quiet_NaN();
};

// Where the volume came from (informative; kept in VOLUME.json).
struct VolumeSource {
  std::string path;
  std::string mode;  // photo, mask, alpha
  int width = 0, height = 0;
  double axis_px = 0;         // axis column (continuous, pixel edges at integers)
  double root_row_px = 0;     // image row of the root (bottom edge of the lowest silhouette row)
  double marker_row_px = 0;
};

struct Asymmetry {
  std::uint64_t seed = 1;
  double amplitude = 0.0;  // 0 = rotationally symmetric; up to 0.5 = thinned up to half from the side
};

class Volume {
 public:
  Volume() = default;
  // Throws InputError (naming `source`) on bad primitives; sorts nothing: primitives must be in
  // increasing, non-overlapping height order.
  Volume(std::vector<VolumePrimitive> primitives, PrimitiveKind kind, double blend, Asymmetry asymmetry,
         const std::string& where = "volume");

  // Signed distance bound at p (metres, volume frame). Uses the candidate grid (see below)
  // inside its domain; gives distance_reference's value (bit for bit at random points, within an
  // ulp on primitive edges where the scan's pruning rounds; checked by tests).
  double distance(const Eigen::Vector3d& p) const;
  // Batch evaluation, parallel (TBB), deterministic. `out` is resized.
  void distance(const std::vector<Eigen::Vector3d>& points, std::vector<double>& out) const;
  // Serial batch: out[i] = distance(points[i]) for i < n (for callers that run their own tasks).
  void distance(const Eigen::Vector3d* points, double* out, std::size_t n) const;
  // The same field without the candidate grid: the scan over the height-ordered stack. For tests
  // and benchmarks; distance() must agree with it.
  double distance_reference(const Eigen::Vector3d& p) const;
  // Central-difference gradient (unit length where the SDF is smooth).
  Eigen::Vector3d gradient(const Eigen::Vector3d& p, double h = 1e-4) const;
  // A lower bound of distance(p) from the bounding cylinder alone (cheap; for ray clipping).
  double bound_distance(const Eigen::Vector3d& p) const;

  Aabb3d bounds() const;
  double height() const { return primitives_.empty() ? 0.0 : primitives_.back().y1; }
  const std::vector<VolumePrimitive>& primitives() const noexcept { return primitives_; }
  PrimitiveKind kind() const noexcept { return kind_; }
  double blend() const noexcept { return blend_; }
  const Asymmetry& asymmetry() const noexcept { return asymmetry_; }
  // The loft's pieces (empty for the other kinds), one per primitive.
  std::vector<LoftSegment> loft_segments() const;
  // The Lipschitz constant the raw field is divided by (1 without asymmetry).
  double lipschitz_scale() const noexcept { return lip_; }
  // The disturbance's plane waves (kx, ky, kz, phase) and the |z| cap, for the shader export.
  std::vector<std::array<double, 4>> waves() const;
  double asymmetry_reach() const noexcept { return asym_s_; }
  // Candidate grid statistics (cells, mean candidates per cell), for benchmarks and tests.
  std::size_t grid_cells() const noexcept { return grid_.range.size(); }
  double grid_mean_candidates() const noexcept { return grid_.mean; }

  // Root, axis and marker in the volume frame; the root is the origin.
  Eigen::Vector3d root() const { return Eigen::Vector3d::Zero(); }
  Eigen::Vector3d axis() const { return Eigen::Vector3d::UnitY(); }
  Eigen::Vector3d marker() const { return Eigen::Vector3d(0, marker_height, 0); }
  double trunk_radius() const { return trunk_radius_m; }

  // Metadata from building (kept through save/load).
  double marker_height = 0;     // metres: top of the root, where the trunk meets the crown
  double trunk_radius_m = 0;    // half the trunk width at the root
  double scale_m_per_px = 0;
  bool silhouette_complete = true;
  std::vector<std::string> cut_sides;  // image borders the silhouette touches
  VolumeSource source;

  nlohmann::json to_json() const;
  // Throws InputError(source, "<json path>: what is wrong").
  static Volume from_json(const nlohmann::json& j, const std::string& source);

 private:
  void prepare(const std::string& where);
  void build_grid();
  double scan_distance(double x, double y, double z) const;  // the height-ordered scan
  double raw_distance(double x, double y, double z) const;    // grid, else scan
  double disturbed(const Eigen::Vector3d& p, double raw) const;
  double primitive_distance(std::size_t i, double x, double y, double z) const;

  std::vector<VolumePrimitive> primitives_;
  PrimitiveKind kind_ = PrimitiveKind::Cylinder;
  double blend_ = 0;
  Asymmetry asymmetry_;
  double lip_ = 1.0;
  // Derived per primitive: centre x, radius, mid height, half height.
  struct Derived {
    double c, a, ym, hh, ylo, yhi;  // ylo/yhi: the primitive's vertical extent
    // Loft: c and a are at ylo and change by sc, sa per metre up to yhi; inv_l = 1 / sqrt(1 +
    // (|sc| + |sa|)^2) scales the lateral distance to keep the bound. Other kinds: 0, 0, 1.
    double sc = 0, sa = 0, inv_l = 1;
  };
  std::vector<Derived> derived_;
  // Blocks of consecutive primitives with their vertical extent and radial reach from the axis.
  struct Block {
    double ylo, yhi, reach;
    std::uint32_t first, last;  // [first, last)
  };
  std::vector<Block> blocks_;
  std::vector<double> yhi_prefix_, ylo_suffix_, reach_of_;  // per primitive
  double reach_ = 0, ylo_ = 0, yhi_ = 0;
  double inv_l_min_ = 1;  // the smallest inv_l (a loft's steepest piece), for bound_distance
  // Disturbance: plane waves.
  struct Wave {
    double kx, ky, kz, phase;
  };
  std::vector<Wave> waves_;
  double asym_s_ = 0;
  // Candidate grid over (x, |z|, y) around the bounds (the raw field is symmetric in z): per cell
  // the primitives whose distance range over the cell (exact interval bounds) can make them the
  // nearest or the second nearest within the blend radius somewhere in it; the others cannot
  // change the smooth minimum there. Immutable after prepare().
  struct Grid {
    double x0 = 0, u0 = 0, y0 = 0;    // domain origin (u = |z|)
    double inv = 0;                   // 1 / cell size
    int nx = 0, nu = 0, ny = 0;
    std::vector<std::uint32_t> range;  // per cell (index (iy * nu + iu) * nx + ix): first | last << 16
    std::vector<double> c, a, ym, hh;  // the primitives as structure of arrays (SIMD loads)
    double mean = 0;                   // mean candidates per cell
  };
  Grid grid_;
};

void save_volume(const std::string& path, const Volume& volume);
Volume load_volume(const std::string& path);

// --- Building from a silhouette ---

// Which silhouette edge a row's radius reaches on each side of the axis.
enum class EdgeRule {
  Outer,  // the outermost mask pixel (the row's hull: sky between branches is filled)
  Fit,    // the edge that maximises the front IoU over all rows (an outlying run is kept only if
          // it adds more tree than the sky gap it brings; see analyse_silhouette)
};

struct VolumeOptions {
  double height_m = 10.0;
  EdgeRule edges = EdgeRule::Fit;
  PrimitiveKind kind = PrimitiveKind::Loft;
  double step_px = 0;         // 0 = "radius": the smaller radius (split where the edge moves)
  double blend_m = -1;        // < 0: automatic, the median step height (0 for the loft)
  Asymmetry asymmetry{1, 0.0};  // off unless asked for
  double edge_tolerance = 0.04;  // radius mode: a step ends when an edge moves > this * radius (>= 1 px)
};

// The silhouette measurements behind a volume, in pixels (image rows top-down).
struct SilhouetteAnalysis {
  int top = 0, bottom = 0;          // rows of the silhouette
  double axis_x = 0;                // continuous column of the axis
  double root_width_px = 0;         // trunk width at the root (smoothed)
  int marker_row = 0;               // top of the root
  bool complete = true;
  std::vector<std::string> cut_sides;
  std::vector<double> left_px, right_px;  // per row top..bottom: axis to the chosen edge
  double iou_rows = 0;  // the front IoU of those per-row intervals (a bound for any stack on this axis)
};

SilhouetteAnalysis analyse_silhouette(const Mask& mask, const std::string& source, EdgeRule edges = EdgeRule::Fit);

// Walks up the axis and builds the primitive stack (stages 3 to 6). Throws InputError when the
// silhouette is unusable.
Volume build_volume(const Mask& mask, const VolumeOptions& options, const std::string& source,
                    Report* report = nullptr, SilhouetteAnalysis* analysis = nullptr);

}  // namespace treerecon

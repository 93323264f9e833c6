// The loft (issue #16 item 3): the steps joined linearly between their mid-heights, so a round
// crown's volume has no horizontal layers. Known answers from hand-made stacks and a drawn disc.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "treerecon/core/error.h"
#include "treerecon/core/random.h"
#include "treerecon/image/image.h"
#include "treerecon/sdf/render.h"
#include "treerecon/sdf/volume.h"

namespace treerecon {
namespace {

// A disc crown of radius `r` px on a trunk, in a w x h frame (the trunk under the disc's centre).
Mask round_crown(int w, int h, double r) {
  Mask m(w, h);
  const double cx = 0.5 * w, cy = 10 + r;
  for (int y = 0; y < h - 4; ++y)
    for (int x = 0; x < w; ++x) {
      const double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
      if (dx * dx + dy * dy < r * r || (y > cy && std::abs(dx) < 4)) m.set(x, y, true);
    }
  return m;
}

// The front silhouette's right edge (px from the axis) at image row y, by bisection on z = 0
// between the axis (inside) and the bounds (outside).
double right_edge_px(const Volume& v, double row) {
  const double k = v.scale_m_per_px;
  const double y = (v.source.root_row_px - row) * k;
  double in = 0, out = v.bounds().max().x() + k;
  if (v.distance({in, y, 0}) >= 0) return 0;
  for (int i = 0; i < 40; ++i) {
    const double mid = 0.5 * (in + out);
    (v.distance({mid, y, 0}) < 0 ? in : out) = mid;
  }
  return 0.5 * (in + out) / k;
}

// The largest |second difference| of the right edge per row over the crown's middle rows
// (where the circle's own slope is below ~1.3), in pixels.
double max_second_difference(const Volume& v, double crown_top, double r) {
  std::vector<double> e;
  for (double row = crown_top + 0.2 * r; row <= crown_top + 1.8 * r; row += 1.0) e.push_back(right_edge_px(v, row + 0.5));
  double worst = 0;
  for (std::size_t i = 1; i + 1 < e.size(); ++i) worst = std::max(worst, std::abs(e[i + 1] - 2 * e[i] + e[i - 1]));
  return worst;
}

TEST(VolumeLoft, RadiusRunsLinearlyBetweenKnots) {
  // A cylinder of radius 1 (y 0..2), then a cone from radius 1 at y = 2 to 3 at y = 4.
  const Volume v({{0, 2, 1, 1, 1, 1}, {2, 4, 1, 1, 3, 3}}, PrimitiveKind::Loft, 0.0, {1, 0.0});
  ASSERT_EQ(v.loft_segments().size(), 2u);
  for (const auto& [y, r] : std::vector<std::pair<double, double>>{{0.5, 1.0}, {1.9, 1.0}, {2.5, 1.5}, {3.0, 2.0}, {3.5, 2.5}}) {
    EXPECT_LT(v.distance({r - 1e-6, y, 0}), 0) << "y " << y;
    EXPECT_GT(v.distance({r + 1e-6, y, 0}), 0) << "y " << y;
    EXPECT_NEAR(v.distance({0, y, r}), 0.0, 1e-12) << "y " << y;  // round about the axis
  }
  // Exact on the cylinder, a bound on the 45-degree cone (scaled by 1 / sqrt(2)).
  EXPECT_NEAR(v.distance({0, 1, 0}), -1.0, 1e-12);
  EXPECT_NEAR(v.distance({3, 3, 0}), 1.0 / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(v.distance({0, 6, 0}), 2.0, 1e-12);
  // 2 m beside the cylinder the cone's scaled term, sqrt(3), bounds the true 2 from below.
  EXPECT_NEAR(v.distance({3, 1, 0}), std::sqrt(3.0), 1e-12);
  // Eccentric: left 1 / right 3 at y = 0 to left 3 / right 1 at y = 2: the front edges move linearly.
  const Volume e({{0, 2, 1, 3, 3, 1}}, PrimitiveKind::Loft, 0.0, {1, 0.0});
  EXPECT_NEAR(e.distance({2, 1, 0}), 0.0, 1e-12);
  EXPECT_NEAR(e.distance({-2, 1, 0}), 0.0, 1e-12);
  EXPECT_NEAR(e.distance({3, 0, 0}), 0.0, 1e-12);
  EXPECT_NEAR(e.distance({-3, 2, 0}), 0.0, 1e-12);
  // The knots travel through VOLUME.json; a half-given knot is refused.
  const Volume back = Volume::from_json(v.to_json(), "v.json");
  for (double y : {0.5, 2.7, 3.9}) EXPECT_EQ(back.distance({1.3, y, 0.2}), v.distance({1.3, y, 0.2}));
  VolumePrimitive bad{0, 1, 1, 1};
  bad.left_top = 2;
  EXPECT_THROW(Volume({bad}, PrimitiveKind::Loft, 0.0, {1, 0.0}), InputError);
}

TEST(VolumeLoft, RoundCrownSilhouetteHasNoStepsAndKeepsItsIoU) {
  const double r = 60;
  const Mask m = round_crown(180, 200, r);
  VolumeOptions lo;
  VolumeOptions cy;
  cy.kind = PrimitiveKind::Cylinder;
  const Volume loft = build_volume(m, lo, "disc");
  const Volume stack = build_volume(m, cy, "disc");
  EXPECT_EQ(loft.kind(), PrimitiveKind::Loft);  // the default
  EXPECT_EQ(loft.blend(), 0.0);
  const double crown_top = 10;
  const double d_loft = max_second_difference(loft, crown_top, r), d_stack = max_second_difference(stack, crown_top, r);
  // The stack's edge jumps by the step tolerance (> 2.4 px at r = 60) where the steps meet; the
  // loft's only bends, by the change of slope between knots.
  EXPECT_GT(d_stack, 2.0);
  EXPECT_LT(d_loft, 0.6) << "stack: " << d_stack;
  // The front view still covers the drawn silhouette as well as the stack did.
  const double iou_loft = mask_iou(front_projection(loft), m), iou_stack = mask_iou(front_projection(stack), m);
  EXPECT_GE(iou_loft, iou_stack - 0.01);
  EXPECT_GT(iou_loft, 0.97);
}

TEST(VolumeLoft, SideViewHasNoLayersEither) {
  // From the side (x = 0 plane, along z) the loft's depth per row is smooth too: the radius is
  // the same function of height in every direction.
  const double r = 60;
  const Mask m = round_crown(180, 200, r);
  const Volume v = build_volume(m, VolumeOptions{}, "disc");
  const double k = v.scale_m_per_px;
  std::vector<double> depth;
  for (double row = 10 + 0.2 * r; row <= 10 + 1.8 * r; row += 1.0) {
    const double y = (v.source.root_row_px - row - 0.5) * k;
    double in = 0, out = v.bounds().max().z() + k;
    for (int i = 0; i < 40; ++i) {
      const double mid = 0.5 * (in + out);
      (v.distance({0, y, mid}) < 0 ? in : out) = mid;
    }
    depth.push_back(0.5 * (in + out) / k);
  }
  double worst = 0;
  for (std::size_t i = 1; i + 1 < depth.size(); ++i) worst = std::max(worst, std::abs(depth[i + 1] - 2 * depth[i] + depth[i - 1]));
  EXPECT_LT(worst, 0.6);
}

TEST(VolumeLoft, GridEqualsScanAndTheBoundHolds) {
  // A ragged crown on a trunk, knots linked (each piece starts where the one below ends), with
  // one-sided rows and steep pieces.
  Rng rng(3);
  std::vector<VolumePrimitive> p;
  double y = 0, l = 0.2, r = 0.25;
  for (int i = 0; i < 90; ++i) {
    const double u = i / 90.0, crown = u < 0.3 ? 0.0 : std::sin(M_PI * (u - 0.3) / 0.7);
    const double step = 0.08 * rng.uniform(0.3, 1.7);
    double nl = 0.2 + 3.0 * crown * rng.uniform(0.6, 1.4), nr = 0.2 + 2.0 * crown * rng.uniform(0.6, 1.4);
    if (i % 17 == 5) nl = -0.1;
    VolumePrimitive q{y, y + step, l, r};
    q.left_top = nl;
    q.right_top = nr;
    p.push_back(q);
    y += step;
    l = nl;
    r = nr;
  }
  for (double blend : {0.0, 0.05})
    for (double amp : {0.0, 0.2}) {
      const Volume v(p, PrimitiveKind::Loft, blend, {4, amp});
      ASSERT_GT(v.grid_cells(), 1000u);
      const Aabb3d b = v.bounds();
      for (int i = 0; i < 4000; ++i) {
        const Eigen::Vector3d a(rng.uniform(b.min().x() - 1, b.max().x() + 1), rng.uniform(b.min().y() - 1, b.max().y() + 1),
                                rng.uniform(b.min().z() - 1, b.max().z() + 1));
        ASSERT_NEAR(v.distance(a), v.distance_reference(a), 1e-12) << a.transpose();
        const Eigen::Vector3d c = a + (i % 2 ? 1e-3 : 1.0) * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
        ASSERT_LE(std::abs(v.distance(a) - v.distance(c)), (a - c).norm() * (1 + 1e-9) + 1e-12);
        if (v.distance(a) > 0) {
          EXPECT_LE(v.bound_distance(a), v.distance(a) + 1e-12);  // the ray-clipping bound
        }
      }
      EXPECT_LT(v.distance({0, 0.05, 0}), 0);
      EXPECT_GT(v.distance({0, y + 0.5, 0}), 0);
    }
}

}  // namespace
}  // namespace treerecon

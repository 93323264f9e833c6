#include "debug_optimize.h"  // first: see there
#include "treerecon/cloud/wood_leaf.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Eigenvalues>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_group.h>

#include "treerecon/cloud/filters.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/error.h"

namespace treerecon {

namespace {

// Fewer points than this cannot give a neighbourhood covariance worth reading.
constexpr std::size_t kMinPoints = 8;
// Smallest neighbourhood (k others) for a covariance with a meaningful shape.
constexpr std::size_t kMinScale = 3;
// Spacing sample size (estimate_spacing's default).
constexpr std::size_t kSpacingSamples = 2000;
// Coarse-scale voxels per coarse radius: enough cells across a neighbourhood for its shape.
constexpr double kCoarseCellsPerRadius = 4.0;
// A coarse neighbourhood needs this many voxel centroids for its covariance.
constexpr std::size_t kMinCoarseNeighbours = 5;

// Linearity (l1 - l2) / l1 of a covariance (Demantke et al. 2011, "Dimensionality based
// scale selection in 3D lidar point clouds").
float linearity(Eigen::Matrix3d cov) {
  const double trace = cov.trace();
  if (!(trace > 0)) return 0.0f;
  cov /= trace;  // well-conditioned cubic for the closed-form solver
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(cov, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d l = es.eigenvalues();  // ascending
  if (!(l[2] > 0)) return 0.0f;
  return static_cast<float>(std::clamp((l[2] - l[1]) / l[2], 0.0, 1.0));
}

void check_options(const WoodLeafOptions& o) {
  const std::string where = "wood/leaf options";
  if (o.scales.empty()) throw InputError(where, "no neighbourhood scales");
  for (std::size_t k : o.scales) {
    if (k < kMinScale) throw InputError(where, "scale " + std::to_string(k) + " is below " + std::to_string(kMinScale));
  }
  if (!(o.linearity > 0 && o.linearity < 1)) throw InputError(where, "linearity threshold must be in (0, 1)");
  if (!(o.coarse_linearity > 0 && o.coarse_linearity < 1)) throw InputError(where, "coarse_linearity must be in (0, 1)");
  if (!(o.coarse_fraction >= 0 && o.coarse_fraction < 1)) throw InputError(where, "coarse_fraction must be in [0, 1)");
  if (!(o.link_spacings > 0) || !std::isfinite(o.link_spacings)) throw InputError(where, "link_spacings must be positive");
  if (!(o.min_length_radii >= 0) || !std::isfinite(o.min_length_radii)) {
    throw InputError(where, "min_length_radii must be >= 0");
  }
}

// Covariance linearity of a set of points (as above, unweighted).
float linearity_of(const std::vector<Eigen::Vector3f>& pts, const std::vector<KdTree::Match>& set) {
  if (set.size() < kMinCoarseNeighbours) return 0.0f;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& [j, d2] : set) mean += pts[j].cast<double>();
  mean /= static_cast<double>(set.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& [j, d2] : set) {
    const Eigen::Vector3d d = pts[j].cast<double>() - mean;
    cov += d * d.transpose();
  }
  return linearity(cov);
}

// Linearity at a coarse radius, per point: computed on the centroids of a voxel grid of
// cell radius / kCoarseCellsPerRadius (each point gets its voxel's value). At this scale a
// trunk or limb thicker than the fine neighbourhoods (a surface there) is a line, while
// foliage is a volume.
std::vector<float> coarse_linearity(const std::vector<Eigen::Vector3f>& pts, double radius) {
  const std::size_t n = pts.size();
  const double cell = radius / kCoarseCellsPerRadius;
  Eigen::AlignedBox3f box;
  for (const auto& p : pts) box.extend(p);
  constexpr std::uint64_t kBits = 21;  // cells per axis < 2^21
  constexpr double kMaxCells = static_cast<double>((std::uint64_t{1} << kBits) - 1);
  auto key_of = [&](const Eigen::Vector3f& p) {
    std::uint64_t key = 0;
    for (int a = 0; a < 3; ++a) {
      const double c = std::floor((static_cast<double>(p[a]) - box.min()[a]) / cell);
      key = (key << kBits) | static_cast<std::uint64_t>(std::clamp(c, 0.0, kMaxCells));
    }
    return key;
  };
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(n);
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) { keyed[i] = {key_of(pts[i]), static_cast<std::uint32_t>(i)}; });
  tbb::parallel_sort(keyed.begin(), keyed.end());  // unique pairs: a deterministic order
  std::vector<std::uint32_t> voxel(n);
  std::vector<Eigen::Vector3f> centroid;
  for (std::size_t b = 0; b < n;) {
    std::size_t e = b;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (; e < n && keyed[e].first == keyed[b].first; ++e) {
      sum += pts[keyed[e].second].cast<double>();
      voxel[keyed[e].second] = static_cast<std::uint32_t>(centroid.size());
    }
    centroid.push_back((sum / static_cast<double>(e - b)).cast<float>());
    b = e;
  }
  const KdTree tree(centroid);
  std::vector<float> lin(centroid.size(), 0.0f);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, centroid.size(), 64), [&](const auto& r) {
    std::vector<KdTree::Match> found;
    for (std::size_t v = r.begin(); v != r.end(); ++v) {
      tree.radius(centroid[v], static_cast<float>(radius), found, false);
      lin[v] = linearity_of(centroid, found);
    }
  });
  std::vector<float> out(n);
  for (std::size_t i = 0; i < n; ++i) out[i] = lin[voxel[i]];
  return out;
}

WoodLeafResult unclassified(std::size_t n) {
  WoodLeafResult r;
  r.classes.assign(n, kWoodClass);
  r.wood = n;
  return r;
}

// Extent of each segment along its principal axis (PCA of the segment's points).
std::vector<double> segment_lengths(const std::vector<Eigen::Vector3f>& pts, const std::vector<std::int32_t>& label,
                                    std::size_t segments) {
  std::vector<Eigen::Vector3d> sum(segments, Eigen::Vector3d::Zero());
  std::vector<Eigen::Matrix3d> outer(segments, Eigen::Matrix3d::Zero());
  std::vector<std::size_t> count(segments, 0);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (label[i] < 0) continue;
    const auto s = static_cast<std::size_t>(label[i]);
    const Eigen::Vector3d p = pts[i].cast<double>();
    sum[s] += p;
    outer[s] += p * p.transpose();
    ++count[s];
  }
  std::vector<Eigen::Vector3d> mean(segments), axis(segments, Eigen::Vector3d::UnitZ());
  for (std::size_t s = 0; s < segments; ++s) {
    mean[s] = sum[s] / static_cast<double>(count[s]);
    const Eigen::Matrix3d cov = outer[s] / static_cast<double>(count[s]) - mean[s] * mean[s].transpose();
    if (count[s] < 2 || !(cov.trace() > 0)) continue;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    axis[s] = es.eigenvectors().col(2);
  }
  std::vector<double> lo(segments, 0.0), hi(segments, 0.0);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (label[i] < 0) continue;
    const auto s = static_cast<std::size_t>(label[i]);
    const double t = (pts[i].cast<double>() - mean[s]).dot(axis[s]);
    lo[s] = std::min(lo[s], t);
    hi[s] = std::max(hi[s], t);
  }
  std::vector<double> length(segments);
  for (std::size_t s = 0; s < segments; ++s) length[s] = hi[s] - lo[s];
  return length;
}

}  // namespace

std::vector<bool> WoodLeafResult::wood_mask() const {
  std::vector<bool> mask(classes.size());
  for (std::size_t i = 0; i < classes.size(); ++i) mask[i] = classes[i] == kWoodClass;
  return mask;
}

WoodLeafResult classify_wood_leaf(const PointCloud& cloud, const WoodLeafOptions& options, Progress& progress) {
  check_options(options);
  cloud.validate("wood/leaf input");  // a NaN would break the k-d tree
  const std::size_t n = cloud.size();
  if (n < kMinPoints) return unclassified(n);
  const auto& pts = cloud.positions();
  // The coarse scale needs neither the k-d tree nor the fine scales: it runs beside both (the
  // tree's build is serial, the coarse scale has serial parts).
  const Aabb3f box = cloud.bounds();
  const double coarse_radius = options.coarse_fraction * static_cast<double>(box.sizes().norm());
  std::vector<float> coarse;
  tbb::task_group coarse_task;
  coarse_task.run([&] {
    if (coarse_radius > 0) coarse = coarse_linearity(pts, coarse_radius);
  });
  struct Join {  // waits on the early ways out too (the task refers to this frame); the normal
    tbb::task_group& g;  // path waits below, where an exception of the task reaches the caller
    ~Join() {
      try {
        g.wait();
      } catch (...) {  // already leaving by an exception or with no classification
      }
    }
  } join{coarse_task};
  const KdTree tree(pts);
  const double spacing = estimate_spacing(tree, kSpacingSamples, options.seed);
  if (!(spacing > 0)) return unclassified(n);

  // 1. Multiscale linearity: one query at the largest k; the smaller scales are its prefixes
  // (neighbours come nearest first).
  progress.begin("wood/leaf: features", n);
  std::vector<std::size_t> scales = options.scales;
  std::sort(scales.begin(), scales.end());
  const std::size_t k_max = scales.back();
  std::vector<float> score(n, 0.0f), radius(n, 0.0f);
  // The smoothing step's neighbours, kept from this query when it is large enough.
  const std::size_t keep_k = options.smooth_k <= k_max ? options.smooth_k : 0;
  std::vector<std::uint32_t> near(n * keep_k);
  std::vector<std::uint32_t> near_count(keep_k > 0 ? n : 0);
  auto fine_scales = [&] {
    tree.for_each_knn(k_max, [&](std::uint32_t i, const std::uint32_t* idx, const float* d2, std::size_t m) {
      for (std::size_t j = 0; j < std::min(m, keep_k); ++j) near[i * keep_k + j] = idx[j];
      if (keep_k > 0) near_count[i] = static_cast<std::uint32_t>(std::min(m, keep_k));
      if (m < kMinScale) return;
      // Running sums of offsets from p_i (in double: thin neighbourhoods far from the origin
      // keep their small eigenvalues) give every prefix's covariance in one pass.
      // The six distinct second moments only (the same sums as the full outer products).
      const Eigen::Vector3f& p = pts[i];
      Eigen::Vector3d s1 = Eigen::Vector3d::Zero();
      double xx = 0, xy = 0, xz = 0, yy = 0, yz = 0, zz = 0;
      std::size_t used = 0;
      float best = 0.0f;
      for (std::size_t k : scales) {
        const std::size_t mk = std::min(k, m);
        for (; used < mk; ++used) {
          const Eigen::Vector3d d = (pts[idx[used]] - p).cast<double>();
          s1 += d;
          xx += d.x() * d.x();
          xy += d.x() * d.y();
          xz += d.x() * d.z();
          yy += d.y() * d.y();
          yz += d.y() * d.z();
          zz += d.z() * d.z();
        }
        const double count = static_cast<double>(mk + 1);  // the point itself sits at offset 0
        const Eigen::Vector3d mean = s1 / count;
        Eigen::Matrix3d s2;
        s2 << xx, xy, xz, xy, yy, yz, xz, yz, zz;
        best = std::max(best, linearity(s2 / count - mean * mean.transpose()));
        if (mk == m) break;  // larger scales would repeat this neighbourhood
      }
      score[i] = best;
      radius[i] = std::sqrt(d2[std::min(scales.front(), m) - 1]);
    });
  };
  fine_scales();
  coarse_task.wait();
  progress.end();

  WoodLeafResult r;
  r.classified = true;
  r.spacing = spacing;
  r.coarse_radius = coarse_radius;
  if (r.coarse_radius > 0) {
    // Rescaled so the coarse threshold maps onto the fine one.
    const double gain = options.linearity / options.coarse_linearity;
    for (std::size_t i = 0; i < n; ++i) score[i] = std::max(score[i], static_cast<float>(gain * coarse[i]));
  }
  {
    std::vector<float> sorted = radius;
    auto mid = sorted.begin() + static_cast<std::ptrdiff_t>(n / 2);
    std::nth_element(sorted.begin(), mid, sorted.end());
    r.radius = *mid;
  }

  // 2. Linear segments (LeWoS: wood segments are linear and large); short ones are linear
  // pieces of foliage.
  progress.begin("wood/leaf: segments");
  std::vector<bool> candidate(n);
  for (std::size_t i = 0; i < n; ++i) candidate[i] = score[i] > options.linearity;
  // Clustered on a k-d tree of the candidates alone: the same links (candidate pairs within the
  // link distance) and, candidates keeping their order, the same labels, without visiting the
  // other points in every neighbourhood.
  std::vector<std::uint32_t> cand_index;
  std::vector<Eigen::Vector3f> cand_pts;
  for (std::size_t i = 0; i < n; ++i) {
    if (!candidate[i]) continue;
    cand_index.push_back(static_cast<std::uint32_t>(i));
    cand_pts.push_back(pts[i]);
  }
  std::vector<std::int32_t> label(n, -1);
  if (!cand_pts.empty()) {
    const KdTree cand_tree(cand_pts);
    const std::vector<std::int32_t> cand_label =
        cluster_labels(cand_tree, options.link_spacings * spacing, std::vector<bool>(cand_pts.size(), true));
    for (std::size_t c = 0; c < cand_index.size(); ++c) label[cand_index[c]] = cand_label[c];
  }
  std::int32_t segments = 0;
  for (std::int32_t l : label) segments = std::max(segments, l + 1);
  r.segments = static_cast<std::size_t>(segments);
  const std::vector<double> length = segment_lengths(pts, label, r.segments);
  const double min_length = options.min_length_radii * r.radius;
  std::vector<bool> wood_segment(r.segments);
  for (std::size_t s = 0; s < r.segments; ++s) {
    wood_segment[s] = length[s] >= min_length;
    r.wood_segments += wood_segment[s] ? 1 : 0;
  }
  std::vector<std::uint8_t> wood(n, 0);
  for (std::size_t i = 0; i < n; ++i) wood[i] = label[i] >= 0 && wood_segment[static_cast<std::size_t>(label[i])];
  progress.end();

  // 3. Majority vote of the point and its neighbours (ties keep the point's own label).
  r.classes.assign(n, kLeafClass);
  auto vote = [&](std::uint32_t i, const std::uint32_t* idx, std::size_t m) {
    std::size_t votes = wood[i];
    for (std::size_t j = 0; j < m; ++j) votes += wood[idx[j]];
    const std::size_t total = m + 1;
    const bool is_wood = 2 * votes == total ? wood[i] != 0 : 2 * votes > total;
    r.classes[i] = is_wood ? kWoodClass : kLeafClass;
  };
  if (keep_k > 0) {
    tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
      vote(static_cast<std::uint32_t>(i), near.data() + i * keep_k, near_count[i]);
    });
  } else if (options.smooth_k > 0) {
    tree.for_each_knn(options.smooth_k, [&](std::uint32_t i, const std::uint32_t* idx, const float*, std::size_t m) {
      vote(i, idx, m);
    });
  } else {
    for (std::size_t i = 0; i < n; ++i) r.classes[i] = wood[i] ? kWoodClass : kLeafClass;
  }
  for (std::uint8_t c : r.classes) (c == kWoodClass ? r.wood : r.leaf) += 1;
  return r;
}

}  // namespace treerecon

namespace treerecon {

std::size_t stem_base_to_wood(const PointCloud& cloud, WoodLeafResult& r, double gap_share) {
  if (r.classes.size() != cloud.size() || cloud.empty()) return 0;
  const int up = cloud.up() == UpAxis::Y ? 1 : 2;
  const int a0 = 0, a1 = up == 1 ? 2 : 1;  // the horizontal axes
  const std::vector<Eigen::Vector3f>& pts = cloud.positions();
  float lo = std::numeric_limits<float>::infinity(), hi = -lo, wood_lo = lo;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const float z = pts[i][up];
    lo = std::min(lo, z);
    hi = std::max(hi, z);
    if (r.classes[i] == kWoodClass) wood_lo = std::min(wood_lo, z);
  }
  if (!(hi > lo)) return 0;
  std::size_t changed = 0;
  auto make_wood = [&](std::size_t i) {
    if (r.classes[i] != kLeafClass) return;
    r.classes[i] = kWoodClass;
    ++changed;
  };
  if (wood_lo - lo > gap_share * (hi - lo)) {
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      if (pts[i][up] < wood_lo) make_wood(i);
    }
  }
  // Then the stem is followed up band by band: the points within kStemRadii x its radius of its
  // centre are wood (a thick smooth stem reads as leaf all the way up, not only at its base),
  // until the band has too few such points (a fork, occlusion, the top).
  constexpr double kStemRadii = 1.5;
  constexpr double kBandSpacings = 5.0;
  constexpr std::size_t kMinBandPoints = 8;
  const double band = std::max(kBandSpacings * r.spacing, 1e-3 * (hi - lo));
  std::vector<std::uint32_t> order(cloud.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<std::uint32_t>(i);
  // Any order of equal heights gives the same bands and medians: a parallel sort will do.
  tbb::parallel_sort(order.begin(), order.end(), [&](std::uint32_t x, std::uint32_t y) { return pts[x][up] < pts[y][up]; });
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  std::size_t q = 0;
  std::vector<std::uint32_t> in_band;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = -1.0;
  for (double z0 = lo; z0 < hi; z0 += band) {
    in_band.clear();
    while (q < order.size() && pts[order[q]][up] < z0 + band) in_band.push_back(order[q++]);
    if (in_band.size() < kMinBandPoints) break;
    std::vector<std::uint32_t> stem;
    if (radius < 0) {
      stem = in_band;  // the base band: the stem is all of it
    } else {
      for (std::uint32_t i : in_band) {
        const Eigen::Vector2d p(pts[i][a0], pts[i][a1]);
        if ((p - centre).norm() <= kStemRadii * radius + band) stem.push_back(i);
      }
    }
    if (stem.size() < kMinBandPoints) break;
    std::vector<double> xs, ys;
    for (std::uint32_t i : stem) {
      xs.push_back(pts[i][a0]);
      ys.push_back(pts[i][a1]);
    }
    centre = {median(xs), median(ys)};
    std::vector<double> d;
    for (std::uint32_t i : stem) d.push_back((Eigen::Vector2d(pts[i][a0], pts[i][a1]) - centre).norm());
    const double rr = median(d);
    radius = radius < 0 ? rr : std::min(radius, rr);
    for (std::uint32_t i : stem) {
      if ((Eigen::Vector2d(pts[i][a0], pts[i][a1]) - centre).norm() <= kStemRadii * radius) make_wood(i);
    }
  }
  r.wood += changed;
  r.leaf -= changed;
  return changed;
}

}  // namespace treerecon

#include "debug_optimize.h"  // first: see there
#include "treerecon/cloud/kd_tree.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <nanoflann.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "treerecon/core/error.h"

namespace treerecon {

namespace {
struct Adaptor {
  const std::vector<Eigen::Vector3f>* points = nullptr;
  std::size_t kdtree_get_point_count() const { return points ? points->size() : 0; }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const { return (*points)[i][static_cast<int>(dim)]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};
using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor>, Adaptor, 3,
                                                  std::uint32_t>;

// nanoflann's KNNResultSet with an optional bound: only points closer than it are taken, so
// the search prunes from its first leaf on. The bound must exceed the k-th distance
// (for_each_knn takes it from the previous query by the triangle inequality). The results are
// nanoflann's: the candidates are the points the search visits, in its visiting order (a pruned
// subtree's points are all farther than the k-th distance; the search visits the others in the
// same order whatever it prunes); a candidate goes after those at an equal distance, and one at
// the current k-th distance is not taken, so ties keep the visiting order. Insertion by a
// backward scan as in nanoflann (a binary search measured slower: the place is mostly near the
// end; bench/knn_bench.cpp).
class BoundedKnnSet {
 public:
  using DistanceType = float;
  using IndexType = std::uint32_t;
  using CountType = std::size_t;

  explicit BoundedKnnSet(std::size_t capacity, float bound = std::numeric_limits<float>::max())
      : capacity_(capacity), bound_(bound) {}
  void init(std::uint32_t* indices, float* dists) {
    indices_ = indices;
    dists_ = dists;
    count_ = 0;
  }
  std::size_t size() const { return count_; }
  bool full() const { return count_ == capacity_; }
  float worstDist() const { return count_ == capacity_ && capacity_ > 0 ? dists_[capacity_ - 1] : bound_; }
  bool addPoint(float dist, std::uint32_t index) {
    if (capacity_ == 0 || !(dist < worstDist())) return true;  // (no slot, or not nearer)
    std::size_t at = count_ < capacity_ ? count_ : capacity_ - 1;  // when full, the k-th falls off
    for (; at > 0 && dists_[at - 1] > dist; --at) {
      dists_[at] = dists_[at - 1];
      indices_[at] = indices_[at - 1];
    }
    dists_[at] = dist;
    indices_[at] = index;
    if (count_ < capacity_) ++count_;
    return true;
  }

 private:
  std::uint32_t* indices_ = nullptr;
  float* dists_ = nullptr;
  std::size_t capacity_ = 0, count_ = 0;
  float bound_;
};

// A squared distance surely above (r + step)^2 in float arithmetic: the relative margin covers
// the rounding of nanoflann's float distances (a few ulp), the absolute one r = step = 0.
float bound_above(float r2, float step) {
  constexpr double kRelativeMargin = 1e-4;
  constexpr float kAbsoluteMargin = 1e-30f;
  const double r = std::sqrt(static_cast<double>(r2)) + static_cast<double>(step);
  return static_cast<float>(r * r * (1.0 + kRelativeMargin)) + kAbsoluteMargin;
}
}  // namespace

struct KdTree::Impl {
  Adaptor adaptor;
  std::unique_ptr<Index> index;
};

KdTree::KdTree() : impl_(std::make_unique<Impl>()) {}
KdTree::KdTree(const std::vector<Eigen::Vector3f>& points, int leaf_size) : KdTree() { build(points, leaf_size); }
KdTree::~KdTree() = default;
KdTree::KdTree(KdTree&&) noexcept = default;
KdTree& KdTree::operator=(KdTree&&) noexcept = default;

void KdTree::build(const std::vector<Eigen::Vector3f>& points, int leaf_size) {
  if (points.size() > std::numeric_limits<std::uint32_t>::max() - 1) {
    throw InputError("KdTree", "more than 4 billion points");
  }
  impl_->adaptor.points = &points;
  impl_->index = std::make_unique<Index>(
      3, impl_->adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(static_cast<std::size_t>(std::max(1, leaf_size))));
}

std::size_t KdTree::size() const noexcept { return impl_->adaptor.kdtree_get_point_count(); }

const std::vector<Eigen::Vector3f>& KdTree::points() const {
  if (!impl_->adaptor.points) throw InternalError("KdTree", "not built");
  return *impl_->adaptor.points;
}

std::size_t KdTree::knn(const Eigen::Vector3f& query, std::size_t k, std::uint32_t* indices,
                        float* sq_dists) const {
  if (!impl_->index || size() == 0 || k == 0) return 0;
  k = std::min(k, size());
  BoundedKnnSet result(k);
  result.init(indices, sq_dists);
  impl_->index->findNeighbors(result, query.data(), nanoflann::SearchParams());
  return result.size();
}

std::size_t KdTree::knn(const Eigen::Vector3f& query, std::size_t k, std::vector<std::uint32_t>& indices,
                        std::vector<float>& sq_dists) const {
  indices.resize(std::min(k, size()));
  sq_dists.resize(indices.size());
  const std::size_t n = knn(query, k, indices.data(), sq_dists.data());
  indices.resize(n);
  sq_dists.resize(n);
  return n;
}

KdTree::Match KdTree::nearest(const Eigen::Vector3f& query) const {
  std::uint32_t i = 0;
  float d = std::numeric_limits<float>::infinity();
  if (knn(query, 1, &i, &d) == 0) throw InternalError("KdTree", "nearest() on an empty tree");
  return {i, d};
}

std::size_t KdTree::radius(const Eigen::Vector3f& query, float r, std::vector<Match>& out, bool sorted) const {
  out.clear();
  if (!impl_->index || size() == 0) return 0;
  nanoflann::SearchParams params;
  params.sorted = sorted;
  // nanoflann 1.4 takes the squared radius for L2_Simple.
  impl_->index->radiusSearch(query.data(), r * r, out, params);
  return out.size();
}

const std::vector<std::uint32_t>& KdTree::leaf_order() const {
  if (!impl_->index) throw InternalError("KdTree", "not built");
  return impl_->index->vAcc;
}

void KdTree::for_each_knn(std::size_t k, const KnnVisitor& visit) const {
  const std::size_t n = size();
  if (n == 0) return;
  const std::size_t kq = std::min(k + 1, n);
  const auto& order = leaf_order();
  const auto& pts = points();
  // Ranges of at least kQueriesPerTask: small enough that a 10 k-point cloud splits evenly over
  // the threads, large enough that each range's first (unbounded) search is rare.
  constexpr std::size_t kQueriesPerTask = 256;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, kQueriesPerTask), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<std::uint32_t> idx(kq);
    std::vector<float> d2(kq);
    const Index& index = *impl_->index;
    for (std::size_t o = r.begin(); o != r.end(); ++o) {
      const std::uint32_t i = order[o];
      // Consecutive queries are close (leaf order): this one's kq-th distance is at most the
      // previous one's plus the step between them (triangle inequality). Bounded so, the search
      // prunes from its first leaf, and finds the same neighbours in the same order.
      const float bound = o == r.begin() ? std::numeric_limits<float>::max()
                                         : bound_above(d2[kq - 1], (pts[i] - pts[order[o - 1]]).norm());
      BoundedKnnSet result(kq, bound);
      result.init(idx.data(), d2.data());
      index.findNeighbors(result, pts[i].data(), nanoflann::SearchParams());
      // Fewer than kq points closer than the bound: the bound was at or below the kq-th distance
      // (float rounding), so search again without it. Hence the results are exact for any bound.
      if (result.size() < kq) {
        BoundedKnnSet unbounded(kq);
        unbounded.init(idx.data(), d2.data());
        index.findNeighbors(unbounded, pts[i].data(), nanoflann::SearchParams());
        result = unbounded;
      }
      std::size_t m = result.size();
      // Leave the query point out; if a duplicate displaced it from the list, drop the last.
      std::size_t self = m;
      for (std::size_t j = 0; j < m; ++j) {
        if (idx[j] == i) {
          self = j;
          break;
        }
      }
      if (self == m) {
        if (m > k) --m;
      } else {
        for (std::size_t j = self + 1; j < m; ++j) {
          idx[j - 1] = idx[j];
          d2[j - 1] = d2[j];
        }
        --m;
      }
      visit(i, idx.data(), d2.data(), m);
    }
  });
}

void KdTree::all_knn(std::size_t k, std::vector<std::uint32_t>& indices, std::vector<float>& sq_dists) const {
  const std::size_t n = size();
  indices.assign(n * k, 0);
  sq_dists.assign(n * k, 0.0f);
  if (k == 0) return;
  for_each_knn(k, [&](std::uint32_t i, const std::uint32_t* idx, const float* d2, std::size_t m) {
    std::uint32_t* row = indices.data() + static_cast<std::size_t>(i) * k;
    float* drow = sq_dists.data() + static_cast<std::size_t>(i) * k;
    for (std::size_t j = 0; j < k; ++j) {
      const std::size_t s = m == 0 ? 0 : std::min(j, m - 1);
      row[j] = m == 0 ? i : idx[s];
      drow[j] = m == 0 ? 0.0f : d2[s];
    }
  });
}

}  // namespace treerecon

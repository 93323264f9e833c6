#pragma once
// A 3D k-d tree over float points (nanoflann behind a PImpl, so its templates stay out of
// users' headers). Queries are thread-safe; the batch queries run in parallel (TBB) and give
// the same results for any thread count.
#include <cstdint>
#include <functional>
#include <memory>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace treerecon {

class KdTree {
 public:
  // A neighbour: point index and squared distance.
  using Match = std::pair<std::uint32_t, float>;

  KdTree();
  // Builds over `points`, which must outlive the tree and stay unchanged (not copied: saves
  // 12 bytes per point). leaf_size trades build time against query time (10-20 is best).
  explicit KdTree(const std::vector<Eigen::Vector3f>& points, int leaf_size = 12);
  ~KdTree();
  KdTree(KdTree&&) noexcept;
  KdTree& operator=(KdTree&&) noexcept;
  KdTree(const KdTree&) = delete;
  KdTree& operator=(const KdTree&) = delete;

  void build(const std::vector<Eigen::Vector3f>& points, int leaf_size = 12);
  std::size_t size() const noexcept;
  const std::vector<Eigen::Vector3f>& points() const;

  // The k nearest points to `query` (fewer if the tree holds fewer), nearest first. Returns
  // the count; out vectors are resized to it.
  std::size_t knn(const Eigen::Vector3f& query, std::size_t k, std::vector<std::uint32_t>& indices,
                  std::vector<float>& sq_dists) const;
  // Raw form for hot loops: arrays of capacity k.
  std::size_t knn(const Eigen::Vector3f& query, std::size_t k, std::uint32_t* indices,
                  float* sq_dists) const;
  // Nearest point: (index, squared distance). The tree must not be empty.
  Match nearest(const Eigen::Vector3f& query) const;
  // Every point with distance < radius, nearest first (sorted = true) or in tree order.
  std::size_t radius(const Eigen::Vector3f& query, float radius, std::vector<Match>& out,
                     bool sorted = true) const;

  // For every indexed point i, calls visit(i, indices, sq_dists, count) with its k nearest
  // *other* points (the point itself is left out, duplicates of it are kept), nearest first.
  // Runs in parallel: visit must only write to per-point slots. Queries are issued in the
  // tree's leaf order, so consecutive queries touch the same memory (measured 3.8x less CPU
  // than input order on a shuffled 800 k-point cloud: bench/results/clean.md).
  using KnnVisitor = std::function<void(std::uint32_t i, const std::uint32_t* indices,
                                        const float* sq_dists, std::size_t count)>;
  void for_each_knn(std::size_t k, const KnnVisitor& visit) const;

  // The all-points k-nearest-neighbour graph (self excluded), row-major n x k; rows of points
  // with fewer than k others are padded with the last neighbour. Costs 8k bytes per point:
  // prefer for_each_knn for large clouds.
  void all_knn(std::size_t k, std::vector<std::uint32_t>& indices, std::vector<float>& sq_dists) const;

  // Indices of the points in the tree's leaf order (a spatially coherent permutation).
  const std::vector<std::uint32_t>& leaf_order() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace treerecon

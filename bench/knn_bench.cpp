// All-points k nearest neighbours (KdTree::for_each_knn) on shared real clouds, against the
// plain nanoflann search it replaced (KNNResultSet from the root for every point, in the same
// leaf order), on one thread: issue #15, the classifier's k = 64 query is its largest cost.
// Also checks that both give the same neighbours in the same order. Results: bench/RESULTS.md.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <string>

#include <nanoflann.hpp>
#include <tbb/global_control.h>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/io/point_cloud_io.h"

using namespace treerecon;

namespace {

const std::vector<Eigen::Vector3f>* cloud(const std::string& name) {
  static std::map<std::string, std::vector<Eigen::Vector3f>> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return &it->second;
  const std::string path = std::string(TREERECON_SHARED_DATA) + "/clouds/" + name;
  if (!std::filesystem::exists(path)) return nullptr;
  return &cache.emplace(name, read_point_cloud(path).positions()).first->second;
}

struct Adaptor {
  const std::vector<Eigen::Vector3f>* points = nullptr;
  std::size_t kdtree_get_point_count() const { return points->size(); }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const { return (*points)[i][static_cast<int>(dim)]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};
using Index =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor>, Adaptor, 3, std::uint32_t>;

// The neighbours of every point (self included) the old way, row-major n x kq.
struct Plain {
  Adaptor a;
  Index index;
  explicit Plain(const std::vector<Eigen::Vector3f>& pts) : a{&pts}, index(3, a, nanoflann::KDTreeSingleIndexAdaptorParams(12)) {}
};

std::vector<std::uint32_t> plain_knn(const Plain& p, std::size_t kq) {
  const std::vector<Eigen::Vector3f>& pts = *p.a.points;
  const Index& index = p.index;
  std::vector<std::uint32_t> out(pts.size() * kq);
  std::vector<float> d2(kq);
  for (std::uint32_t i : index.vAcc) {
    nanoflann::KNNResultSet<float, std::uint32_t, std::size_t> r(kq);
    r.init(out.data() + static_cast<std::size_t>(i) * kq, d2.data());
    index.findNeighbors(r, pts[i].data(), nanoflann::SearchParams());
  }
  return out;
}

// Variants for the record (what was tried): binary-search insertion, with and without a bound.
template <bool kBinary>
class TrySet {
 public:
  using DistanceType = float;
  using IndexType = std::uint32_t;
  using CountType = std::size_t;
  TrySet(std::size_t capacity, float bound) : capacity_(capacity), bound_(bound) {}
  void init(std::uint32_t* indices, float* dists) {
    indices_ = indices;
    dists_ = dists;
    count_ = 0;
  }
  std::size_t size() const { return count_; }
  bool full() const { return count_ == capacity_; }
  float worstDist() const { return count_ == capacity_ ? dists_[capacity_ - 1] : bound_; }
  bool addPoint(float dist, std::uint32_t index) {
    if (!(dist < worstDist())) return true;
    std::size_t at;
    if constexpr (kBinary) {
      at = static_cast<std::size_t>(std::upper_bound(dists_, dists_ + count_, dist) - dists_);
    } else {
      at = count_;
      while (at > 0 && dists_[at - 1] > dist) --at;
    }
    const std::size_t last = std::min(count_, capacity_ - 1);
    for (std::size_t j = last; j > at; --j) {
      dists_[j] = dists_[j - 1];
      indices_[j] = indices_[j - 1];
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

template <bool kBinary, bool kBound>
void BM_Try(benchmark::State& state, const std::string& name, std::size_t k) {
  const auto* pts = cloud(name);
  if (!pts) return state.SkipWithError("../shared missing");
  const Plain plain(*pts);
  const std::size_t kq = k + 1;
  std::vector<std::uint32_t> idx(kq);
  std::vector<float> d2(kq);
  for (auto _ : state) {
    std::size_t sum = 0;
    const auto& order = plain.index.vAcc;
    for (std::size_t o = 0; o < order.size(); ++o) {
      const std::uint32_t i = order[o];
      float bound = std::numeric_limits<float>::max();
      if (kBound && o > 0) {
        const double r = std::sqrt(static_cast<double>(d2[kq - 1])) + static_cast<double>(((*pts)[i] - (*pts)[order[o - 1]]).norm());
        bound = static_cast<float>(r * r * 1.0001) + 1e-30f;
      }
      TrySet<kBinary> rs(kq, bound);
      rs.init(idx.data(), d2.data());
      plain.index.findNeighbors(rs, (*pts)[i].data(), nanoflann::SearchParams());
      sum += idx[kq - 1];
    }
    benchmark::DoNotOptimize(sum);
  }
}

void BM_PlainNanoflann(benchmark::State& state, const std::string& name, std::size_t k) {
  const auto* pts = cloud(name);
  if (!pts) return state.SkipWithError("../shared missing");
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  const Plain plain(*pts);
  for (auto _ : state) benchmark::DoNotOptimize(plain_knn(plain, k + 1));
}

void BM_ForEachKnn(benchmark::State& state, const std::string& name, std::size_t k) {
  const auto* pts = cloud(name);
  if (!pts) return state.SkipWithError("../shared missing");
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  // Same neighbours, same order, as the plain search (self left out).
  const std::vector<std::uint32_t> ref = plain_knn(Plain(*pts), k + 1);
  const KdTree tree(*pts);
  std::size_t mismatches = 0;
  tree.for_each_knn(k, [&](std::uint32_t i, const std::uint32_t* idx, const float*, std::size_t m) {
    const std::uint32_t* row = ref.data() + static_cast<std::size_t>(i) * (k + 1);
    std::size_t j = 0;
    for (std::size_t r = 0; r < k + 1 && j < m; ++r) {
      if (row[r] == i) continue;
      mismatches += row[r] != idx[j++];
    }
  });
  state.counters["mismatches"] = static_cast<double>(mismatches);
  for (auto _ : state) {
    std::size_t sum = 0;
    tree.for_each_knn(k, [&](std::uint32_t, const std::uint32_t* idx, const float*, std::size_t m) { sum += idx[m - 1]; });
    benchmark::DoNotOptimize(sum);
  }
}

void register_all() {
  for (const std::string name : {"ryu_peach.xyz", "adtree_tree30.xyz", "pytreedb_oak_uls_leafoff.las"}) {
    for (std::size_t k : {16, 64}) {
      const std::string tag = name + "/k" + std::to_string(k);
      benchmark::RegisterBenchmark(("plain_nanoflann/" + tag).c_str(), BM_PlainNanoflann, name, k)
          ->Unit(benchmark::kMillisecond);
      benchmark::RegisterBenchmark(("for_each_knn/" + tag).c_str(), BM_ForEachKnn, name, k)
          ->Unit(benchmark::kMillisecond);
      benchmark::RegisterBenchmark(("try_linear/" + tag).c_str(), BM_Try<false, false>, name, k)
          ->Unit(benchmark::kMillisecond);
      benchmark::RegisterBenchmark(("try_binary/" + tag).c_str(), BM_Try<true, false>, name, k)
          ->Unit(benchmark::kMillisecond);
      benchmark::RegisterBenchmark(("try_linear_bound/" + tag).c_str(), BM_Try<false, true>, name, k)
          ->Unit(benchmark::kMillisecond);
      benchmark::RegisterBenchmark(("try_binary_bound/" + tag).c_str(), BM_Try<true, true>, name, k)
          ->Unit(benchmark::kMillisecond);
    }
  }
}

const bool registered = (register_all(), true);

}  // namespace

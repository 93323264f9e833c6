#include "treerecon/skeleton/graph_skeleton.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <numeric>
#include <queue>
#include <string>

#include <tbb/parallel_for.h>

#include "treerecon/core/error.h"
#include "treerecon/core/union_find.h"

namespace treerecon {

namespace {

// An undirected edge a < b packed as a << 33 | b << 1 | far, so that sorting orders edges by
// (a, b) and, among copies of one edge, puts first one whose far bit is 0: either end had the
// other among its k nearest neighbours (the point graph); far = 1 only among the 2k nearest
// (the bin clusters). One array of n x 2k words instead of two edge lists plus kNN tables.
using PackedEdge = std::uint64_t;
PackedEdge pack_edge(std::uint32_t i, std::uint32_t j, bool far) {
  return static_cast<PackedEdge>(std::min(i, j)) << 33 | static_cast<PackedEdge>(std::max(i, j)) << 1 |
         static_cast<PackedEdge>(far);
}
std::uint32_t edge_a(PackedEdge e) { return static_cast<std::uint32_t>(e >> 33); }
std::uint32_t edge_b(PackedEdge e) { return static_cast<std::uint32_t>(e >> 1) & 0x7fffffffu; }
bool edge_near(PackedEdge e) { return (e & 1) == 0; }

}  // namespace

SkeletonGraph graph_skeleton(const std::vector<Eigen::Vector3f>& pts, const KdTree& tree, double spacing,
                             const GraphSkeletonOptions& o, GraphSkeletonStats* stats) {
  const std::size_t n = pts.size();
  if (!(o.bin_width > 0)) throw InternalError("graph_skeleton", "bin width must be positive");
  const std::size_t k = std::min(o.k, n - 1);
  // Clusters inside a bin use twice as many neighbours: a thin bin cuts most of a point's k
  // nearest neighbours away and would break a stem's ring into arcs.
  const std::size_t kc = std::min(2 * o.k, n - 1);
  if (n >= (std::size_t{1} << 31)) {
    throw InputError("graph skeleton", std::to_string(n) + " points; at most 2^31 - 1 are supported");
  }
  // Undirected edges (deduplicated), kept when short enough. Written straight from the kNN
  // queries into one fixed slot per (point, neighbour), in parallel; unused slots stay 0, which
  // is no edge (a < b), and are dropped.
  std::vector<PackedEdge> edges(n * kc, 0);
  tree.for_each_knn(kc, [&](std::uint32_t i, const std::uint32_t* idx, const float* d2, std::size_t m) {
    if (m == 0) return;
    const double nn = std::sqrt(static_cast<double>(d2[0]));
    const double limit = std::max(o.max_edge_factor * spacing, 2.0 * nn);
    for (std::size_t s = 0; s < m; ++s) {
      const std::uint32_t j = idx[s];
      if (j == i || std::sqrt(static_cast<double>(d2[s])) > limit) continue;
      edges[static_cast<std::size_t>(i) * kc + s] = pack_edge(i, j, s >= k);
    }
  });
  edges.erase(std::remove(edges.begin(), edges.end(), PackedEdge{0}), edges.end());
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end(), [](PackedEdge x, PackedEdge y) { return x >> 1 == y >> 1; }),
              edges.end());
  // The point graph's edges (k nearest), in (a, b) order.
  auto for_each_near_edge = [&](auto&& f) {
    for (const PackedEdge e : edges) {
      if (edge_near(e)) f(edge_a(e), edge_b(e));
    }
  };
  const auto near_edges = static_cast<std::size_t>(std::count_if(edges.begin(), edges.end(), edge_near));

  // CSR adjacency, both directions.
  std::vector<std::uint32_t> start(n + 1, 0), adj(near_edges * 2);
  for_each_near_edge([&](std::uint32_t a, std::uint32_t b) {
    ++start[a + 1];
    ++start[b + 1];
  });
  for (std::size_t i = 0; i < n; ++i) start[i + 1] += start[i];
  {
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for_each_near_edge([&](std::uint32_t a, std::uint32_t b) {
      adj[fill[a]++] = b;
      adj[fill[b]++] = a;
    });
  }
  auto len = [&](std::uint32_t a, std::uint32_t b) { return static_cast<double>((pts[a] - pts[b]).norm()); };

  // Components of the point graph.
  UnionFind comp(n);
  for_each_near_edge([&](std::uint32_t a, std::uint32_t b) { comp.unite(a, b); });
  std::vector<std::uint32_t> label(n);
  std::vector<std::size_t> comp_size(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    label[i] = comp.find(static_cast<std::uint32_t>(i));
    ++comp_size[label[i]];
  }
  // The main component: the one nearest the given root, else the largest.
  std::uint32_t main = label[0];
  if (o.root) {
    main = label[tree.nearest(o.root->cast<float>()).first];
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      if (comp_size[label[i]] > comp_size[main]) main = label[i];
    }
  }
  const std::size_t min_component = std::max<std::size_t>(5, comp_size[main] / 2000);

  // Sources: the main component's root region, and for every other kept component its point
  // nearest to the main component (where it will be joined).
  const double w = o.bin_width;
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> dist(n, inf);
  using Item = std::pair<double, std::uint32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> heap;
  std::vector<std::uint32_t> main_ids;
  for (std::size_t i = 0; i < n; ++i) {
    if (label[i] == main) main_ids.push_back(static_cast<std::uint32_t>(i));
  }
  if (o.root) {
    const Eigen::Vector3f r = o.root->cast<float>();
    std::uint32_t nearest = main_ids.front();
    for (std::uint32_t i : main_ids) {
      if ((pts[i] - r).squaredNorm() < (pts[nearest] - r).squaredNorm()) nearest = i;
    }
    for (std::uint32_t i : main_ids) {
      if ((pts[i] - pts[nearest]).norm() <= w) {
        dist[i] = 0;
        heap.push({0.0, i});
      }
    }
  } else {
    float zmin = std::numeric_limits<float>::infinity();
    for (std::uint32_t i : main_ids) zmin = std::min(zmin, pts[i].z());
    for (std::uint32_t i : main_ids) {
      if (pts[i].z() <= zmin + static_cast<float>(w)) {
        dist[i] = 0;
        heap.push({0.0, i});
      }
    }
  }
  std::size_t noise = 0, kept_components = 1;
  {
    std::vector<Eigen::Vector3f> main_pts;
    main_pts.reserve(main_ids.size());
    for (std::uint32_t i : main_ids) main_pts.push_back(pts[i]);
    const KdTree main_tree(main_pts);
    std::map<std::uint32_t, std::pair<float, std::uint32_t>> closest;  // component -> (d2, point)
    std::vector<float> gap(n, 0.0f);
    tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
      if (label[i] != main && comp_size[label[i]] >= min_component) gap[i] = main_tree.nearest(pts[i]).second;
    });
    for (std::size_t i = 0; i < n; ++i) {
      if (label[i] == main) continue;
      if (comp_size[label[i]] < min_component) {
        ++noise;
        continue;
      }
      auto it = closest.find(label[i]);
      if (it == closest.end() || gap[i] < it->second.first) closest[label[i]] = {gap[i], static_cast<std::uint32_t>(i)};
    }
    for (const auto& [c, best] : closest) {
      dist[best.second] = 0;
      heap.push({0.0, best.second});
      ++kept_components;
    }
  }
  // Dijkstra 1959, all sources at once (components are disjoint).
  while (!heap.empty()) {
    const auto [d, v] = heap.top();
    heap.pop();
    if (d > dist[v]) continue;
    for (std::uint32_t e = start[v]; e < start[v + 1]; ++e) {
      const std::uint32_t u = adj[e];
      const double nd = d + len(v, u);
      if (nd < dist[u]) {
        dist[u] = nd;
        heap.push({nd, u});
      }
    }
  }

  // Bins and clusters: components of the subgraph inside each bin.
  std::vector<std::int64_t> bin(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    if (std::isfinite(dist[i])) bin[i] = static_cast<std::int64_t>(std::floor(dist[i] / w));
  }
  UnionFind cl(n);
  for (const PackedEdge e : edges) {
    const std::uint32_t a = edge_a(e), b = edge_b(e);
    if (bin[a] >= 0 && bin[a] == bin[b]) cl.unite(a, b);
  }
  std::vector<int> cluster(n, -1);
  std::vector<int> id_of_rep(n, -1);
  std::vector<Eigen::Vector3d> sum;
  std::vector<std::size_t> count;
  std::vector<std::int64_t> cluster_bin;
  for (std::size_t i = 0; i < n; ++i) {
    if (bin[i] < 0) continue;
    const std::uint32_t rep = cl.find(static_cast<std::uint32_t>(i));
    if (id_of_rep[rep] < 0) {
      id_of_rep[rep] = static_cast<int>(sum.size());
      sum.push_back(Eigen::Vector3d::Zero());
      count.push_back(0);
      cluster_bin.push_back(bin[i]);
    }
    const int c = id_of_rep[rep];
    cluster[i] = c;
    sum[static_cast<std::size_t>(c)] += pts[i].cast<double>();
    ++count[static_cast<std::size_t>(c)];
  }
  SkeletonGraph g;
  g.nodes.resize(sum.size());
  for (std::size_t c = 0; c < sum.size(); ++c) g.nodes[c] = sum[c] / static_cast<double>(count[c]);

  // Each cluster links to the lower-bin cluster it shares most graph edges with.
  std::vector<std::pair<int, int>> links;  // (upper cluster, lower cluster)
  for_each_near_edge([&](std::uint32_t a, std::uint32_t b) {
    const int ca = cluster[a], cb = cluster[b];
    if (ca < 0 || cb < 0 || ca == cb) return;
    if (cluster_bin[static_cast<std::size_t>(ca)] > cluster_bin[static_cast<std::size_t>(cb)]) links.push_back({ca, cb});
    else if (cluster_bin[static_cast<std::size_t>(cb)] > cluster_bin[static_cast<std::size_t>(ca)]) links.push_back({cb, ca});
  });
  std::sort(links.begin(), links.end());
  std::size_t i = 0;
  while (i < links.size()) {
    const int upper = links[i].first;
    int best = -1;
    std::size_t best_count = 0;
    while (i < links.size() && links[i].first == upper) {
      std::size_t j = i;
      while (j < links.size() && links[j] == links[i]) ++j;
      if (j - i > best_count) {
        best_count = j - i;
        best = links[i].second;
      }
      i = j;
    }
    g.edges.push_back({upper, best, (g.nodes[static_cast<std::size_t>(upper)] - g.nodes[static_cast<std::size_t>(best)]).norm()});
  }
  if (stats) {
    stats->components = kept_components;
    stats->noise_points = noise;
    stats->clusters = g.nodes.size();
  }
  return g;
}

}  // namespace treerecon

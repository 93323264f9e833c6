#include "treerecon/skeleton/skeleton_graph.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <queue>
#include <cstdio>

#include <Eigen/Eigenvalues>
#include <tbb/parallel_for.h>

#include "treerecon/core/error.h"
#include "treerecon/core/union_find.h"
#include "treerecon/skeleton/compare.h"

namespace treerecon {

namespace {


// A rooted tree under construction (nodes can be removed).
struct Tree {
  std::vector<Eigen::Vector3d> pos;
  std::vector<int> parent;
  std::vector<std::vector<int>> children;
  std::vector<bool> alive;
  int root = -1;

  std::size_t size() const { return pos.size(); }
  int add(const Eigen::Vector3d& p, int par) {
    const int id = static_cast<int>(pos.size());
    pos.push_back(p);
    parent.push_back(par);
    children.emplace_back();
    alive.push_back(true);
    if (par >= 0) children[static_cast<std::size_t>(par)].push_back(id);
    return id;
  }
  std::vector<int> preorder() const {
    std::vector<int> order, stack{root};
    while (!stack.empty()) {
      const int id = stack.back();
      stack.pop_back();
      order.push_back(id);
      const auto& ch = children[static_cast<std::size_t>(id)];
      for (auto it = ch.rbegin(); it != ch.rend(); ++it) stack.push_back(*it);
    }
    return order;
  }
  // A node of degree 1 that ends a chain: a tip, or the root with one child.
  bool is_end(int id) const {
    const auto& ch = children[static_cast<std::size_t>(id)];
    return id == root ? ch.size() == 1 : ch.empty();
  }
};

// Boruvka rounds: every component links to its nearest node in another component until one is
// left. Brute force per round (the graphs hold at most a few thousand nodes).
void connect_components(const std::vector<Eigen::Vector3d>& nodes, std::vector<SkeletonGraph::Edge>& edges) {
  const int n = static_cast<int>(nodes.size());
  UnionFind uf(nodes.size());
  for (const auto& e : edges) uf.unite(static_cast<std::uint32_t>(e.a), static_cast<std::uint32_t>(e.b));
  for (;;) {
    std::vector<int> comp(nodes.size());
    for (int i = 0; i < n; ++i) comp[static_cast<std::size_t>(i)] = static_cast<int>(uf.find(static_cast<std::uint32_t>(i)));
    struct Best {
      double d = std::numeric_limits<double>::infinity();
      int a = -1, b = -1;
    };
    std::vector<Best> best(nodes.size());
    bool several = false;
    // Parallel over i; each i finds its nearest foreign node, then a serial fixed-order reduce.
    std::vector<Best> per_node(nodes.size());
    tbb::parallel_for(0, n, [&](int i) {
      Best b;
      for (int j = 0; j < n; ++j) {
        if (comp[static_cast<std::size_t>(j)] == comp[static_cast<std::size_t>(i)]) continue;
        const double d = (nodes[static_cast<std::size_t>(i)] - nodes[static_cast<std::size_t>(j)]).squaredNorm();
        if (d < b.d) b = {d, i, j};
      }
      per_node[static_cast<std::size_t>(i)] = b;
    });
    for (int i = 0; i < n; ++i) {
      const Best& b = per_node[static_cast<std::size_t>(i)];
      if (b.a < 0) continue;
      several = true;
      Best& cb = best[static_cast<std::size_t>(comp[static_cast<std::size_t>(i)])];
      if (b.d < cb.d) cb = b;
    }
    if (!several) return;
    for (const auto& b : best) {
      if (b.a < 0) continue;
      if (uf.unite(static_cast<std::uint32_t>(b.a), static_cast<std::uint32_t>(b.b))) edges.push_back({b.a, b.b, std::sqrt(b.d)});
    }
  }
}

// Prim's minimum spanning tree from `root` (Prim 1957).
Tree spanning_tree(const std::vector<Eigen::Vector3d>& nodes, const std::vector<SkeletonGraph::Edge>& edges, int root) {
  const std::size_t n = nodes.size();
  std::vector<std::vector<std::pair<int, double>>> adj(n);
  for (const auto& e : edges) {
    if (e.a == e.b) continue;
    adj[static_cast<std::size_t>(e.a)].push_back({e.b, e.weight});
    adj[static_cast<std::size_t>(e.b)].push_back({e.a, e.weight});
  }
  std::vector<int> parent(n, -1);
  std::vector<bool> done(n, false);
  using Item = std::tuple<double, int, int>;  // weight, node, parent
  std::priority_queue<Item, std::vector<Item>, std::greater<>> heap;
  heap.push({0.0, root, -1});
  std::vector<int> order;
  while (!heap.empty()) {
    const auto [w, v, p] = heap.top();
    heap.pop();
    if (done[static_cast<std::size_t>(v)]) continue;
    done[static_cast<std::size_t>(v)] = true;
    parent[static_cast<std::size_t>(v)] = p;
    order.push_back(v);
    for (const auto& [u, wu] : adj[static_cast<std::size_t>(v)]) {
      if (!done[static_cast<std::size_t>(u)]) heap.push({wu, u, v});
    }
  }
  // Rebuild with ids in visiting order (parents before children).
  Tree t;
  std::vector<int> new_id(n, -1);
  for (int v : order) {
    const int p = parent[static_cast<std::size_t>(v)];
    new_id[static_cast<std::size_t>(v)] = t.add(nodes[static_cast<std::size_t>(v)], p < 0 ? -1 : new_id[static_cast<std::size_t>(p)]);
  }
  t.root = 0;
  return t;
}

void remove_subtree(Tree& t, int id) {
  const int p = t.parent[static_cast<std::size_t>(id)];
  if (p >= 0) {
    auto& ch = t.children[static_cast<std::size_t>(p)];
    ch.erase(std::remove(ch.begin(), ch.end(), id), ch.end());
  }
  std::vector<int> stack{id};
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    t.alive[static_cast<std::size_t>(v)] = false;
    for (int c : t.children[static_cast<std::size_t>(v)]) stack.push_back(c);
    t.children[static_cast<std::size_t>(v)].clear();
  }
}

std::vector<double> subtree_lengths(const Tree& t);

// The parent's axis around a junction: the polyline from `span` of path length below it (towards
// the root) to `span` above it along its main child other than `skip`.
std::vector<Eigen::Vector3d> parent_axis(const Tree& t, int junction, int skip, double span, const std::vector<double>& subtree) {
  std::vector<Eigen::Vector3d> below{t.pos[static_cast<std::size_t>(junction)]};
  double acc = 0;
  for (int cur = junction; t.parent[static_cast<std::size_t>(cur)] >= 0 && acc < span;) {
    const int p = t.parent[static_cast<std::size_t>(cur)];
    acc += (t.pos[static_cast<std::size_t>(p)] - t.pos[static_cast<std::size_t>(cur)]).norm();
    below.push_back(t.pos[static_cast<std::size_t>(p)]);
    cur = p;
  }
  std::vector<Eigen::Vector3d> axis(below.rbegin(), below.rend());
  acc = 0;
  for (int cur = junction, from = skip; acc < span;) {
    int next = -1;
    for (int c : t.children[static_cast<std::size_t>(cur)]) {
      if (c == from || !t.alive[static_cast<std::size_t>(c)]) continue;
      if (next < 0 || subtree[static_cast<std::size_t>(c)] > subtree[static_cast<std::size_t>(next)]) next = c;
    }
    if (next < 0) break;
    acc += (t.pos[static_cast<std::size_t>(next)] - t.pos[static_cast<std::size_t>(cur)]).norm();
    axis.push_back(t.pos[static_cast<std::size_t>(next)]);
    cur = next;
    from = -1;
  }
  return axis;
}

// Removes tip chains shorter than (junction radius) + spur_steps node spacings, and chains whose
// farthest node stays within (junction radius) + spur_reach_steps node spacings of the parent's
// axis: a chain that runs along the parent's surface (a ring of points split into arcs by the
// bins) is long but never leaves the parent. The reach limit is tighter than the length limit,
// so real twigs at narrow angles stay (measured on the accuracy set's growth trees: 2.5 steps
// cost 1 % of recall, 1 step nothing).
void prune_spurs(Tree& t, const KdTree& cloud_tree, const FinishOptions& o) {
  for (int pass = 0; pass < 8; ++pass) {
    struct Spur {
      double length;
      int first;     // child of the junction where the chain starts
      int junction;
      int tip;
    };
    std::vector<Spur> spurs;
    for (std::size_t i = 0; i < t.size(); ++i) {
      const int id = static_cast<int>(i);
      if (!t.alive[i] || !t.children[i].empty() || id == t.root) continue;
      double len = 0;
      int cur = id;
      while (t.parent[static_cast<std::size_t>(cur)] >= 0) {
        const int p = t.parent[static_cast<std::size_t>(cur)];
        len += (t.pos[static_cast<std::size_t>(cur)] - t.pos[static_cast<std::size_t>(p)]).norm();
        if (t.children[static_cast<std::size_t>(p)].size() >= 2) {
          spurs.push_back({len, cur, p, id});
          break;
        }
        cur = p;
      }
    }
    std::sort(spurs.begin(), spurs.end(), [](const Spur& a, const Spur& b) {
      return a.length != b.length ? a.length < b.length : a.first < b.first;
    });
    const std::vector<double> subtree = subtree_lengths(t);
    bool changed = false;
    for (const auto& s : spurs) {
      if (t.children[static_cast<std::size_t>(s.junction)].size() < 2) continue;  // no longer a junction
      const auto [index, d2] = cloud_tree.nearest(t.pos[static_cast<std::size_t>(s.junction)].cast<float>());
      (void)index;
      const double r = std::sqrt(static_cast<double>(d2));
      const double limit = o.spur_factor * r + o.spur_steps * o.node_spacing;
      bool spur = s.length < limit;
      if (!spur) {
        const std::vector<Eigen::Vector3d> axis = parent_axis(t, s.junction, s.first, s.length + r, subtree);
        double reach = 0;
        const double reach_limit = o.spur_factor * r + o.spur_reach_steps * o.node_spacing;
        for (int cur = s.tip; cur != s.junction && reach < reach_limit; cur = t.parent[static_cast<std::size_t>(cur)]) {
          const Eigen::Vector3d& q = t.pos[static_cast<std::size_t>(cur)];
          double d = (q - axis.front()).norm();
          for (std::size_t k = 1; k < axis.size(); ++k) d = std::min(d, point_segment_distance(q, axis[k - 1], axis[k]));
          reach = std::max(reach, d);
        }
        spur = reach < reach_limit;
      }
      if (spur) {
        remove_subtree(t, s.first);
        changed = true;
      }
    }
    if (!changed) return;
  }
}

std::vector<double> subtree_lengths(const Tree& t) {
  std::vector<double> len(t.size(), 0.0);
  const std::vector<int> order = t.preorder();
  for (auto it = order.rbegin(); it != order.rend(); ++it) {
    const auto i = static_cast<std::size_t>(*it);
    if (t.parent[i] >= 0) len[static_cast<std::size_t>(t.parent[i])] += len[i] + (t.pos[i] - t.pos[static_cast<std::size_t>(t.parent[i])]).norm();
  }
  return len;
}

// Junctions: where a lateral branch leaves its parent, both methods mix the parent's surface
// with the branch base (path-length bins hold the parent's ring and the branch's first
// points; contraction pulls the two together), so the parent's axis bends towards the branch
// and the branch's first nodes run along the parent's surface. Both are rebuilt from the clean
// parts on either side (the tube fitting of Xu et al. 2007, sec. 3.3, does the same by
// interpolation across the junction):
// 1. On each axis (Gravelius order, parents first), the nodes within R + r + step of a junction
//    (R the axis' radius, r the largest lateral's) are replaced by a cubic Hermite curve between
//    the clean nodes before and after, with the tangents of the clean parts.
// 2. Each lateral's nodes within zone_factor x R + step / 2 of the parent's axis are dropped; the
//    branch restarts on the parent's axis where the line fitted (PCA) to its next clean nodes
//    meets it (the closest point of the two lines).
struct JunctionLine {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  Eigen::Vector3d d = Eigen::Vector3d::UnitZ();
};

bool fit_line(const std::vector<Eigen::Vector3d>& p, JunctionLine& out) {
  if (p.size() < 2) return false;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& x : p) c += x;
  c /= static_cast<double>(p.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& x : p) cov += (x - c) * (x - c).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  if (!(eig.eigenvalues()(2) > 0)) return false;
  out.c = c;
  out.d = eig.eigenvectors().col(2).normalized();
  if (out.d.dot(p.back() - p.front()) < 0) out.d = -out.d;
  return true;
}

double line_distance(const JunctionLine& l, const Eigen::Vector3d& p) {
  const Eigen::Vector3d v = p - l.c;
  return (v - v.dot(l.d) * l.d).norm();
}

double surface_distance(const KdTree& cloud_tree, const Eigen::Vector3d& p) {
  return std::sqrt(static_cast<double>(cloud_tree.nearest(p.cast<float>()).second));
}

int main_child(const Tree& t, int id, const std::vector<double>& subtree) {
  const auto& ch = t.children[static_cast<std::size_t>(id)];
  if (ch.empty()) return -1;
  auto weight = [&](int c) {
    return subtree[static_cast<std::size_t>(c)] + (t.pos[static_cast<std::size_t>(c)] - t.pos[static_cast<std::size_t>(id)]).norm();
  };
  int best = ch.front();
  for (int c : ch) {
    if (weight(c) > weight(best)) best = c;
  }
  return best;
}

// Inserts a node at the point of the chain from `hi` up to `lo` (an ancestor) nearest to b
// along `dir`, or returns an existing node within a quarter step of it.
int insert_on_chain(Tree& t, int lo, int hi, const Eigen::Vector3d& b, const Eigen::Vector3d& dir, double step) {
  std::vector<int> path{hi};
  while (path.back() != lo && t.parent[static_cast<std::size_t>(path.back())] >= 0) path.push_back(t.parent[static_cast<std::size_t>(path.back())]);
  std::reverse(path.begin(), path.end());  // lo ... hi, parents first
  const double sb = b.dot(dir);
  int best = path.front();
  double best_d = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k + 1 < path.size(); ++k) {
    const int u = path[k], v = path[k + 1];
    const Eigen::Vector3d pu = t.pos[static_cast<std::size_t>(u)], pv = t.pos[static_cast<std::size_t>(v)];
    const double su = pu.dot(dir), sv = pv.dot(dir);
    if (sv - su <= 1e-12 || sb < su || sb > sv) continue;
    const double f = (sb - su) / (sv - su);
    const Eigen::Vector3d p = pu + f * (pv - pu);
    if ((p - pu).norm() < 0.25 * step) return u;
    if ((p - pv).norm() < 0.25 * step) return v;
    const int m = t.add(p, u);
    auto& uch = t.children[static_cast<std::size_t>(u)];
    uch.erase(std::remove(uch.begin(), uch.end(), v), uch.end());
    t.parent[static_cast<std::size_t>(v)] = m;
    t.children[static_cast<std::size_t>(m)].push_back(v);
    return m;
  }
  for (int id : path) {
    const double d = (t.pos[static_cast<std::size_t>(id)] - b).norm();
    if (d < best_d) {
      best_d = d;
      best = id;
    }
  }
  return best;
}

void straighten_junctions(Tree& t, const KdTree& cloud_tree, double step, double zone_factor, double parent_factor,
                          double min_radius_steps) {
  const std::vector<double> subtree = subtree_lengths(t);
  // Junctions on parents thinner than this are left as they are: their bins hardly mix the
  // parent's ring with the branch base, and the rebuild zones (a few parent radii plus a step)
  // would replace real structure (measured on the accuracy set's growth trees: rebuilding
  // every junction cost 2.7 % recall and 1.4 % precision; from 1.5 steps on, nothing).
  const double min_parent_r = min_radius_steps * step;
  // Axes: each starts at its junction (or the root) and follows the main child.
  std::vector<std::vector<int>> axes;
  std::vector<int> axis_parent;
  {
    struct Pending {
      int junction, first, parent_axis;
    };
    std::vector<Pending> queue{{-1, t.root, -1}};
    for (std::size_t qi = 0; qi < queue.size(); ++qi) {
      const Pending p = queue[qi];
      std::vector<int> a;
      if (p.junction >= 0) a.push_back(p.junction);
      for (int cur = p.first; cur >= 0; cur = main_child(t, cur, subtree)) a.push_back(cur);
      const int index = static_cast<int>(axes.size());
      for (std::size_t k = 0; k + 1 < a.size(); ++k) {
        if (p.junction >= 0 && k == 0) continue;
        for (int c : t.children[static_cast<std::size_t>(a[k])]) {
          if (c != a[k + 1]) queue.push_back({a[k], c, index});
        }
      }
      axes.push_back(std::move(a));
      axis_parent.push_back(p.parent_axis);
    }
  }
  std::vector<double> radius_at(t.size(), 0.0);  // parent radius at junction nodes
  for (std::size_t ai = 0; ai < axes.size(); ++ai) {
    std::vector<int>& a = axes[ai];
    if (!t.alive[static_cast<std::size_t>(a[0])] || (a.size() > 1 && !t.alive[static_cast<std::size_t>(a[1])])) continue;
    // 2. Branch base (lateral axes): a[0] is the junction on the parent, already corrected.
    if (axis_parent[ai] >= 0 && a.size() >= 3) {
      const std::vector<int>& pa = axes[static_cast<std::size_t>(axis_parent[ai])];
      const int j = a[0];
      const auto kj = static_cast<std::size_t>(std::find(pa.begin(), pa.end(), j) - pa.begin());
      if (kj >= pa.size()) continue;  // cannot happen: junctions with live laterals are never dropped
      std::vector<Eigen::Vector3d> near;
      const std::size_t k0 = kj >= 2 ? kj - 2 : 0, k1 = std::min(pa.size() - 1, kj + 2);
      for (std::size_t k = k0; k <= k1; ++k) near.push_back(t.pos[static_cast<std::size_t>(pa[k])]);
      JunctionLine parent_line;
      const double r = radius_at[static_cast<std::size_t>(j)] > 0 ? radius_at[static_cast<std::size_t>(j)]
                                                                  : surface_distance(cloud_tree, t.pos[static_cast<std::size_t>(j)]);
      if (r >= min_parent_r && fit_line(near, parent_line)) {
        const double zone = zone_factor * r + 0.5 * step;
        // Side shoots of the base that stay inside the zone are leftovers of the junction.
        auto inside_zone = [&](int c) {
          std::vector<int> stack{c};
          while (!stack.empty()) {
            const int v = stack.back();
            stack.pop_back();
            if (line_distance(parent_line, t.pos[static_cast<std::size_t>(v)]) >= zone) return false;
            for (int ch : t.children[static_cast<std::size_t>(v)]) stack.push_back(ch);
          }
          return true;
        };
        std::size_t m = 1;
        while (m + 1 < a.size() && line_distance(parent_line, t.pos[static_cast<std::size_t>(a[m])]) < zone) {
          const std::vector<int> kids = t.children[static_cast<std::size_t>(a[m])];
          for (int c : kids) {
            if (c != a[m + 1] && inside_zone(c)) remove_subtree(t, c);
          }
          if (t.children[static_cast<std::size_t>(a[m])].size() != 1) break;
          ++m;
        }
        // The clean part: from a[m] over at least 0.2 m or 4 steps, up to a junction or tip.
        std::vector<Eigen::Vector3d> clean{t.pos[static_cast<std::size_t>(a[m])]};
        double run = 0;
        for (std::size_t k = m + 1; k < a.size() && run < std::max(0.2, 4 * step); ++k) {
          run += (t.pos[static_cast<std::size_t>(a[k])] - t.pos[static_cast<std::size_t>(a[k - 1])]).norm();
          clean.push_back(t.pos[static_cast<std::size_t>(a[k])]);
          if (t.children[static_cast<std::size_t>(a[k])].size() != 1) break;
        }
        JunctionLine branch_line;
        bool ok = m > 1 && fit_line(clean, branch_line);
        if (ok) {
          const Eigen::Vector3d w0 = parent_line.c - branch_line.c;
          const double bb = parent_line.d.dot(branch_line.d), dd = parent_line.d.dot(w0), ee = branch_line.d.dot(w0);
          const double den = 1 - bb * bb;
          ok = den > 1e-3;
          if (ok) {
            const double sj = (t.pos[static_cast<std::size_t>(j)] - parent_line.c).dot(parent_line.d);
            double sa = (bb * ee - dd) / den;
            const double reach = r + zone + step;
            sa = std::clamp(sa, sj - reach, sj + reach);
            const Eigen::Vector3d b = parent_line.c + sa * parent_line.d;
            // The chain of the parent around j (a few nodes each way) to insert the new base.
            const int lo = pa[kj >= 6 ? kj - 6 : 0];
            const int hi = pa[std::min(pa.size() - 1, kj + 6)];
            auto& jch = t.children[static_cast<std::size_t>(j)];
            jch.erase(std::remove(jch.begin(), jch.end(), a[1]), jch.end());
            for (std::size_t k = 1; k < m; ++k) {
              t.alive[static_cast<std::size_t>(a[k])] = false;
              t.children[static_cast<std::size_t>(a[k])].clear();
            }
            const int base = insert_on_chain(t, lo, hi, b, parent_line.d, step);
            t.parent[static_cast<std::size_t>(a[m])] = base;
            t.children[static_cast<std::size_t>(base)].push_back(a[m]);
            if (radius_at.size() < t.size()) radius_at.resize(t.size(), 0.0);
            a.erase(a.begin(), a.begin() + static_cast<std::ptrdiff_t>(m));
            a.insert(a.begin(), base);
          }
        }
      }
    }
    // 1. Junction zones along this axis.
    const std::size_t n = a.size();
    if (n < 3) continue;
    std::vector<double> s(n, 0.0), surf(n);
    for (std::size_t k = 1; k < n; ++k) s[k] = s[k - 1] + (t.pos[static_cast<std::size_t>(a[k])] - t.pos[static_cast<std::size_t>(a[k - 1])]).norm();
    for (std::size_t k = 0; k < n; ++k) surf[k] = surface_distance(cloud_tree, t.pos[static_cast<std::size_t>(a[k])]);
    std::vector<char> zone(n, 0);
    const std::size_t first = axis_parent[ai] >= 0 ? 1 : 0;
    for (std::size_t k = first; k + 1 < n; ++k) {
      const auto& ch = t.children[static_cast<std::size_t>(a[k])];
      if (ch.size() < 2 || parent_factor <= 0) continue;
      // The axis radius: the median surface distance over the nearby nodes (pulled nodes read less).
      std::vector<double> rs;
      for (std::size_t q = k >= 6 ? k - 6 : 0; q < std::min(n, k + 7); ++q) rs.push_back(surf[q]);
      std::nth_element(rs.begin(), rs.begin() + static_cast<std::ptrdiff_t>(rs.size() / 2), rs.end());
      const double big_r = rs[rs.size() / 2];
      if (radius_at.size() < t.size()) radius_at.resize(t.size(), 0.0);
      radius_at[static_cast<std::size_t>(a[k])] = big_r;
      if (big_r < min_parent_r) continue;
      double small_r = 0;
      for (int c : ch) {
        if (c == a[k + 1]) continue;
        // The lateral's radius a little way out, past the parent's surface.
        int cur = c;
        double walked = (t.pos[static_cast<std::size_t>(c)] - t.pos[static_cast<std::size_t>(a[k])]).norm();
        while (walked < 2 * big_r + 2 * step && t.children[static_cast<std::size_t>(cur)].size() == 1) {
          const int nx = t.children[static_cast<std::size_t>(cur)].front();
          walked += (t.pos[static_cast<std::size_t>(nx)] - t.pos[static_cast<std::size_t>(cur)]).norm();
          cur = nx;
        }
        small_r = std::max(small_r, std::min(big_r, surface_distance(cloud_tree, t.pos[static_cast<std::size_t>(cur)])));
      }
      const double half = parent_factor * big_r + small_r + step;
      for (std::size_t q = first; q < n; ++q) {
        if (std::abs(s[q] - s[k]) < half) zone[q] = 1;
      }
    }
    // Hermite bridges over each run of zone nodes.
    std::vector<Eigen::Vector3d> pos(n);
    for (std::size_t k = 0; k < n; ++k) pos[k] = t.pos[static_cast<std::size_t>(a[k])];
    auto tangent_before = [&](std::size_t l) {  // at pos[l], from the clean nodes before it
      const std::size_t b = l >= 3 ? l - 3 : 0;
      const Eigen::Vector3d d = pos[l] - pos[b];
      return d.norm() > 1e-9 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d::Zero();
    };
    auto tangent_after = [&](std::size_t r) {
      const std::size_t e = std::min(n - 1, r + 3);
      const Eigen::Vector3d d = pos[e] - pos[r];
      return d.norm() > 1e-9 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d::Zero();
    };
    for (std::size_t k = 0; k < n;) {
      if (!zone[k]) {
        ++k;
        continue;
      }
      std::size_t e = k;
      while (e + 1 < n && zone[e + 1]) ++e;
      const bool has_l = k > 0, has_r = e + 1 < n;
      if (has_l && has_r) {
        const std::size_t l = k - 1, r = e + 1;
        const double chord = s[r] - s[l];
        Eigen::Vector3d tl = tangent_before(l), tr = tangent_after(r);
        if (tl.isZero()) tl = (pos[r] - pos[l]).normalized();
        if (tr.isZero()) tr = (pos[r] - pos[l]).normalized();
        for (std::size_t q = k; q <= e; ++q) {
          const double u = (s[q] - s[l]) / chord, u2 = u * u, u3 = u2 * u;
          t.pos[static_cast<std::size_t>(a[q])] = (2 * u3 - 3 * u2 + 1) * pos[l] + (u3 - 2 * u2 + u) * chord * tl +
                                                   (-2 * u3 + 3 * u2) * pos[r] + (u3 - u2) * chord * tr;
        }
      } else if (has_l && k >= 2) {
        const Eigen::Vector3d tl = tangent_before(k - 1);
        for (std::size_t q = k; q <= e; ++q) t.pos[static_cast<std::size_t>(a[q])] = pos[k - 1] + (s[q] - s[k - 1]) * tl;
      } else if (has_r && e + 2 < n) {
        // Towards the root: the direction over as much clean axis as the zone is long (three
        // nodes past a junction low on the stem point along the junction, and the root went
        // out of the trunk: 0.38 m off a 0.15 m trunk's axis on a synthetic tree).
        std::size_t far = e + 1;
        while (far + 1 < n && !zone[far + 1] && s[far] - s[e + 1] < s[e + 1] - s[k]) ++far;
        Eigen::Vector3d tr = far >= e + 3 ? Eigen::Vector3d((pos[far] - pos[e + 1]).normalized()) : tangent_after(e + 1);
        // Each node onto that line at its own place along it (not at its arc length: a
        // zigzag's arc would carry the root below the cloud), never beyond the next one.
        double last = 0;
        for (std::size_t q = e + 1; q-- > k;) {
          last = std::max(last, tr.dot(pos[e + 1] - pos[q]));
          t.pos[static_cast<std::size_t>(a[q])] = pos[e + 1] - last * tr;
        }
      }
      k = e + 1;
    }
  }
}

// The unit direction in which an end node points away from its neighbour.
Eigen::Vector3d end_direction(const Tree& t, int id) {
  const int other = id == t.root ? t.children[static_cast<std::size_t>(id)].front() : t.parent[static_cast<std::size_t>(id)];
  // Average over up to three edges so a kinked last edge does not steer the extension.
  Eigen::Vector3d far = t.pos[static_cast<std::size_t>(other)];
  int prev = id, cur = other;
  for (int k = 0; k < 2; ++k) {
    int next = -1;
    if (cur == t.root) break;
    if (prev == t.parent[static_cast<std::size_t>(cur)]) {
      if (t.children[static_cast<std::size_t>(cur)].size() != 1) break;
      next = t.children[static_cast<std::size_t>(cur)].front();
    } else {
      next = t.parent[static_cast<std::size_t>(cur)];
    }
    if (next < 0) break;
    far = t.pos[static_cast<std::size_t>(next)];
    prev = cur;
    cur = next;
  }
  const Eigen::Vector3d d = t.pos[static_cast<std::size_t>(id)] - far;
  return d.norm() > 0 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d::UnitZ();
}

std::vector<Eigen::Vector3f> live_positions(const Tree& t, std::vector<int>& ids) {
  std::vector<Eigen::Vector3f> pts;
  ids.clear();
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!t.alive[i]) continue;
    ids.push_back(static_cast<int>(i));
    pts.push_back(t.pos[i].cast<float>());
  }
  return pts;
}

// For every cloud point (at most ~60k, by a fixed stride), the nearest live node.
std::vector<int> assign_points(const Tree& t, const PointCloud& cloud, std::size_t& stride) {
  std::vector<int> ids;
  const std::vector<Eigen::Vector3f> pts = live_positions(t, ids);
  KdTree nodes(pts);
  stride = std::max<std::size_t>(1, cloud.size() / 60000);
  const std::size_t m = (cloud.size() + stride - 1) / stride;
  std::vector<int> owner(m);
  tbb::parallel_for(std::size_t{0}, m, [&](std::size_t k) {
    owner[k] = ids[nodes.nearest(cloud.positions()[k * stride]).first];
  });
  return owner;
}

// Moves each end node out to the 95th percentile of its points along the end direction:
// contraction and binning both leave the ends short of the branch tips and the stem base.
void extend_ends(Tree& t, const PointCloud& cloud, bool extend_root) {
  std::size_t stride = 1;
  const std::vector<int> owner = assign_points(t, cloud, stride);
  std::vector<std::vector<double>> along(t.size());
  std::vector<Eigen::Vector3d> dir(t.size(), Eigen::Vector3d::Zero());
  std::vector<bool> is_end(t.size(), false);
  for (std::size_t i = 0; i < t.size(); ++i) {
    const int id = static_cast<int>(i);
    if (!t.alive[i] || !t.is_end(id)) continue;
    if (id == t.root && !extend_root) continue;
    is_end[i] = true;
    dir[i] = end_direction(t, id);
  }
  for (std::size_t k = 0; k < owner.size(); ++k) {
    const auto o = static_cast<std::size_t>(owner[k]);
    if (!is_end[o]) continue;
    along[o].push_back((cloud.positions()[k * stride].cast<double>() - t.pos[o]).dot(dir[o]));
  }
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!is_end[i] || along[i].size() < 3) continue;
    auto& a = along[i];
    const std::size_t q = std::min(a.size() - 1, static_cast<std::size_t>(std::floor(0.95 * static_cast<double>(a.size()))));
    std::nth_element(a.begin(), a.begin() + static_cast<std::ptrdiff_t>(q), a.end());
    if (a[q] > 0) t.pos[i] += a[q] * dir[i];
  }
}

// Lloyd-style re-centring: each chain node moves, across its tangent only, to the centroid of
// the cloud points nearest to it. Corrects the junction offsets of binning (clusters that mix
// the parent's ring with the child's base) and contraction leftovers.
void recentre(Tree& t, const PointCloud& cloud) {
  std::size_t stride = 1;
  const std::vector<int> owner = assign_points(t, cloud, stride);
  std::vector<std::vector<std::uint32_t>> mine(t.size());
  for (std::size_t k = 0; k < owner.size(); ++k) mine[static_cast<std::size_t>(owner[k])].push_back(static_cast<std::uint32_t>(k * stride));
  std::vector<Eigen::Vector3d> next = t.pos;
  tbb::parallel_for(std::size_t{0}, t.size(), [&](std::size_t i) {
    if (!t.alive[i] || mine[i].size() < 5 || static_cast<int>(i) == t.root || t.children[i].size() != 1) return;
    const Eigen::Vector3d d = t.pos[static_cast<std::size_t>(t.children[i].front())] - t.pos[static_cast<std::size_t>(t.parent[i])];
    if (d.norm() <= 0) return;
    const Eigen::Vector3d tan = d.normalized();
    // Trimmed centroid in the cross-section plane: points much farther than the median (the
    // base of a branch, a neighbouring surface) are left out, twice.
    Eigen::Vector3d c = t.pos[i];
    std::vector<double> dist(mine[i].size());
    double limit = std::numeric_limits<double>::infinity();
    for (int round = 0; round < 3; ++round) {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      int cnt = 0;
      for (std::size_t k = 0; k < mine[i].size(); ++k) {
        const Eigen::Vector3d v = cloud.positions()[mine[i][k]].cast<double>() - c;
        dist[k] = (v - v.dot(tan) * tan).norm();
        if (dist[k] <= limit) {
          sum += v - v.dot(tan) * tan;
          ++cnt;
        }
      }
      if (cnt < 3) break;
      c += sum / cnt;
      std::vector<double> sorted = dist;
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
      limit = 1.3 * sorted[sorted.size() / 2];
    }
    next[i] = c;
  });
  t.pos = std::move(next);
}

// Laplacian smoothing of chain interiors (nodes with one parent and one child), Jacobi style.
void smooth_chains(Tree& t, int iterations) {
  for (int it = 0; it < iterations; ++it) {
    std::vector<Eigen::Vector3d> next = t.pos;
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (!t.alive[i] || static_cast<int>(i) == t.root || t.children[i].size() != 1) continue;
      const Eigen::Vector3d mid = 0.5 * (t.pos[static_cast<std::size_t>(t.parent[i])] + t.pos[static_cast<std::size_t>(t.children[i].front())]);
      next[i] = t.pos[i] + 0.5 * (mid - t.pos[i]);
    }
    t.pos = std::move(next);
  }
}

// Resamples every chain between junctions, the root and tips at about `step`.
Tree resample(const Tree& t, double step) {
  Tree out;
  std::vector<int> new_id(t.size(), -1);
  out.root = out.add(t.pos[static_cast<std::size_t>(t.root)], -1);
  new_id[static_cast<std::size_t>(t.root)] = out.root;
  std::vector<int> stack{t.root};
  while (!stack.empty()) {
    const int start = stack.back();
    stack.pop_back();
    const auto& ch = t.children[static_cast<std::size_t>(start)];
    for (auto it = ch.rbegin(); it != ch.rend(); ++it) {
      std::vector<Eigen::Vector3d> poly{t.pos[static_cast<std::size_t>(start)]};
      int cur = *it;
      poly.push_back(t.pos[static_cast<std::size_t>(cur)]);
      while (t.children[static_cast<std::size_t>(cur)].size() == 1) {
        cur = t.children[static_cast<std::size_t>(cur)].front();
        poly.push_back(t.pos[static_cast<std::size_t>(cur)]);
      }
      std::vector<double> arc{0.0};
      for (std::size_t k = 1; k < poly.size(); ++k) arc.push_back(arc.back() + (poly[k] - poly[k - 1]).norm());
      const double len = arc.back();
      const int segments = std::max(1, static_cast<int>(std::lround(len / step)));
      int prev = new_id[static_cast<std::size_t>(start)];
      std::size_t k = 1;
      for (int s = 1; s < segments; ++s) {
        const double target = len * s / segments;
        while (k + 1 < arc.size() && arc[k] < target) ++k;
        const double span = arc[k] - arc[k - 1];
        const double f = span > 0 ? (target - arc[k - 1]) / span : 0.0;
        prev = out.add(poly[k - 1] + f * (poly[k] - poly[k - 1]), prev);
      }
      new_id[static_cast<std::size_t>(cur)] = out.add(poly.back(), prev);
      if (!t.children[static_cast<std::size_t>(cur)].empty()) stack.push_back(cur);
    }
  }
  return out;
}

Eigen::Vector3d tangent(const Tree& t, int id) {
  const auto i = static_cast<std::size_t>(id);
  Eigen::Vector3d a = t.pos[i], b = t.pos[i];
  if (t.parent[i] >= 0) a = t.pos[static_cast<std::size_t>(t.parent[i])];
  if (t.children[i].size() == 1) b = t.pos[static_cast<std::size_t>(t.children[i].front())];
  else if (t.parent[i] < 0 && !t.children[i].empty()) b = t.pos[static_cast<std::size_t>(t.children[i].front())];
  const Eigen::Vector3d d = b - a;
  return d.norm() > 0 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d::UnitZ();
}

// Radius per node: median distance of its nearest cloud points to the line through the node
// along its tangent; nodes with fewer than 3 points take their neighbours' values; then a
// 3-node median along the tree.
std::vector<double> estimate_radii(const Tree& t, const PointCloud& cloud) {
  std::size_t stride = 1;
  const std::vector<int> owner = assign_points(t, cloud, stride);
  std::vector<Eigen::Vector3d> tan(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) tan[i] = tangent(t, static_cast<int>(i));
  std::vector<std::vector<double>> dist(t.size());
  for (std::size_t k = 0; k < owner.size(); ++k) {
    const auto o = static_cast<std::size_t>(owner[k]);
    const Eigen::Vector3d v = cloud.positions()[k * stride].cast<double>() - t.pos[o];
    dist[o].push_back((v - v.dot(tan[o]) * tan[o]).norm());
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> r(t.size(), nan);
  for (std::size_t i = 0; i < t.size(); ++i) {
    auto& d = dist[i];
    if (d.size() < 3) continue;
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
    r[i] = d[d.size() / 2];
  }
  const std::vector<int> order = t.preorder();
  for (int pass = 0; pass < 64; ++pass) {
    bool missing = false;
    for (int id : order) {
      const auto i = static_cast<std::size_t>(id);
      if (!std::isnan(r[i])) continue;
      double sum = 0;
      int cnt = 0;
      if (t.parent[i] >= 0 && !std::isnan(r[static_cast<std::size_t>(t.parent[i])])) {
        sum += r[static_cast<std::size_t>(t.parent[i])];
        ++cnt;
      }
      for (int c : t.children[i]) {
        if (!std::isnan(r[static_cast<std::size_t>(c)])) {
          sum += r[static_cast<std::size_t>(c)];
          ++cnt;
        }
      }
      if (cnt > 0) r[i] = sum / cnt;
      else missing = true;
    }
    if (!missing) break;
  }
  std::vector<double> out(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    std::vector<double> w{r[i]};
    if (t.parent[i] >= 0) w.push_back(r[static_cast<std::size_t>(t.parent[i])]);
    if (t.children[i].size() == 1) w.push_back(r[static_cast<std::size_t>(t.children[i].front())]);
    std::sort(w.begin(), w.end());
    out[i] = std::isnan(w[w.size() / 2]) ? 0.0 : w[w.size() / 2];
  }
  return out;
}

}  // namespace

Skeleton finish_skeleton(const SkeletonGraph& graph, const PointCloud& cloud, const KdTree& cloud_tree,
                         const FinishOptions& o, const std::string& source) {
  if (graph.nodes.empty()) throw InputError(source, "no skeleton points could be found in the cloud");
  if (!(o.node_spacing > 0)) throw InternalError("finish_skeleton", "node_spacing must be positive");
  std::vector<Eigen::Vector3d> nodes = graph.nodes;
  std::vector<SkeletonGraph::Edge> edges = graph.edges;
  connect_components(nodes, edges);

  int root = 0;
  if (o.root) {
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < nodes.size(); ++i) {
      const double d = (nodes[i] - *o.root).norm();
      if (d < best) {
        best = d;
        root = static_cast<int>(i);
      }
    }
    if (best > 0.25 * o.node_spacing) {
      nodes.push_back(*o.root);
      edges.push_back({static_cast<int>(nodes.size()) - 1, root, best});
      root = static_cast<int>(nodes.size()) - 1;
    }
  } else {
    for (std::size_t i = 1; i < nodes.size(); ++i) {
      if (nodes[i].z() < nodes[static_cast<std::size_t>(root)].z()) root = static_cast<int>(i);
    }
  }
  Tree t = spanning_tree(nodes, edges, root);
  prune_spurs(t, cloud_tree, o);
  if (o.straighten) {
    straighten_junctions(t, cloud_tree, o.node_spacing, o.zone_factor, o.parent_zone_factor, o.junction_min_radius_steps);
    // Junctions now sit on their parent's axis, so the spur test sees the parent's full radius.
    prune_spurs(t, cloud_tree, o);
  }
  if (o.extend) extend_ends(t, cloud, !o.root.has_value());
  for (int k = 0; k < o.recentre_iterations; ++k) {
    recentre(t, cloud);
    smooth_chains(t, 1);
  }
  smooth_chains(t, o.smooth_iterations);
  const Tree r = resample(t, o.node_spacing);
  const std::vector<double> radii = estimate_radii(r, cloud);

  Skeleton s;
  std::vector<int> id(r.size(), -1);
  for (int v : r.preorder()) {
    const auto i = static_cast<std::size_t>(v);
    id[i] = s.add_node(cloud.origin() + r.pos[i], radii[i], r.parent[i] < 0 ? -1 : id[static_cast<std::size_t>(r.parent[i])]);
  }
  s.set_up(UpAxis::Z);
  return s;
}

}  // namespace treerecon

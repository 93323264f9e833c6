#include "treerecon/growth/growth.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "treerecon/core/error.h"
#include "treerecon/core/random.h"
#include "treerecon/growth/preview.h"

namespace treerecon {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
const Eigen::Vector3d kUp(0, 1, 0);
constexpr double kStemGravitropism = 0.15;
constexpr double kFillInfluence = 6.0;     // fill: influence radius in kill distances
constexpr double kMaxFillCells = 262144;   // fill: attraction-point grid and node grid size cap
constexpr double kFillShell = 3.0;        // fill: shell depth (kill distances) below the boundary
constexpr double kRimKill = 1.0;          // fill: kill distance (internodes) in the boundary shell
constexpr int kFillTries = 3;              // fill: a point whose nodes went stale this often is dropped

std::string metres(double v) {
  std::ostringstream s;
  s.precision(3);
  s << v << " m";
  return s.str();
}

Eigen::Vector3d any_perpendicular(const Eigen::Vector3d& v) {
  const Eigen::Vector3d a = std::abs(v.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ();
  return v.cross(a).normalized();
}

Eigen::Vector3d rotate(const Eigen::Vector3d& v, const Eigen::Vector3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis) * v;
}

// A random deviation of `dir` by a normal angle (sd in degrees) about a random perpendicular axis.
Eigen::Vector3d perturb(const Eigen::Vector3d& dir, double sd_deg, Rng& rng) {
  if (sd_deg <= 0) return dir;
  const double spin = rng.uniform(0.0, 2.0 * std::numbers::pi);
  const double angle = rng.normal(0.0, sd_deg) * kDeg;
  const Eigen::Vector3d axis = rotate(any_perpendicular(dir), dir, spin);
  return rotate(dir, axis, angle).normalized();
}

// Central-difference gradient of the SDF (unit length where defined).
Eigen::Vector3d sdf_gradient(const GrowthVolume& v, const Eigen::Vector3d& p, double h) {
  Eigen::Vector3d g;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    e[k] = h;
    g[k] = v.distance(p + e) - v.distance(p - e);
  }
  const double n = g.norm();
  return n > 1e-12 ? Eigen::Vector3d(g / n) : Eigen::Vector3d::Zero();
}

struct Node {
  Eigen::Vector3d pos;
  int parent;
};

enum class ShootState : std::uint8_t { Active, Stale, Dead };

struct Shoot {
  int level = 0;
  int tip = 0;            // node at the apex
  int length = 0;         // internodes grown
  Eigen::Vector3d heading = kUp;
  double carry = 0.0;     // fractional growth carried to the next cycle
  double roll = 0.0;      // phyllotaxis angle of the last bud ring (radians)
  ShootState state = ShootState::Active;
};

struct Bud {
  int node;
  int shoot;              // shoot the bud sits on (whose apex dominates it)
  int index;              // shoot length when the bud was made
  Eigen::Vector3d dir;
  int age = 0;
};

class Simulation {
 public:
  Simulation(const GrowthVolume& v, const GrowthParameters& p, std::uint64_t seed)
      : vol_(v), p_(p), rng_(seed) {
    scale_ = v.height / 10.0;
    base_length_ = p.internode_length * scale_;
    centre_ = v.bounds.center();
    crown_radius_ = std::max(1e-3, 0.5 * std::max(v.bounds.sizes().x(), v.bounds.sizes().z()));
    prune_height_ = p.low_branch_pruning * v.height;
    nodes_.reserve(static_cast<std::size_t>(std::min(p.max_internodes, 200000)) + 1);
    nodes_.push_back({Eigen::Vector3d::Zero(), -1});
    init_grid();
    Shoot trunk;
    trunk.tip = 0;
    trunk.roll = rng_.uniform(0.0, 2.0 * std::numbers::pi);
    shoots_.push_back(trunk);
  }

  void run(Progress& progress) {
    progress.begin("growth: cycles", static_cast<std::size_t>(p_.cycles));
    for (int t = 0; t < p_.cycles; ++t) {
      stats_.cycles = t + 1;
      process_buds(t);
      const bool grew = grow_shoots(t);
      progress.update(static_cast<std::size_t>(t + 1));
      if (stats_.internode_cap_reached) break;
      if (static_cast<int>(nodes_.size()) - 1 >= p_.max_internodes) {
        // Checked between cycles, so the cap never cuts a cycle short on one side of the crown.
        stats_.internode_cap_reached = true;
        break;
      }
      if (!grew && buds_.empty()) break;
    }
    progress.end();
    stats_.shoots = static_cast<int>(shoots_.size());
    stats_.internode_length = base_length_;
    if (!stats_.internode_cap_reached) fill_gaps(progress);
  }

  const std::vector<Node>& nodes() const { return nodes_; }
  const std::vector<int>& stale_nodes() const { return stale_nodes_; }
  GrowthStats& stats() { return stats_; }

 private:
  bool inside(const Eigen::Vector3d& q) const { return q.y() <= vol_.height && vol_.distance(q) <= 0.0; }

  // Space competition (the light-free stand-in for Stava's shadow/light exposure): a coarse
  // grid of cells two internodes wide; a cell holds at most `crowding` nodes, and a bud whose
  // next node falls in a full cell dies (shaded out). This is what ends growth in the interior
  // while buds at the boundary go stale.
  void init_grid() {
    cell_ = 2.0 * base_length_;
    const Eigen::Vector3d ext = vol_.bounds.sizes();
    while ((ext / cell_).maxCoeff() > 256.0) cell_ *= 1.25;
    lo_ = vol_.bounds.min();
    for (int k = 0; k < 3; ++k) dims_[k] = std::max(1, static_cast<int>(std::ceil(ext[k] / cell_)) + 1);
    grid_.assign(static_cast<std::size_t>(dims_[0]) * static_cast<std::size_t>(dims_[1]) * static_cast<std::size_t>(dims_[2]), 0);
  }
  std::uint16_t* cell(const Eigen::Vector3d& q) {
    std::size_t idx = 0;
    for (int k = 2; k >= 0; --k) {
      const int c = std::clamp(static_cast<int>(std::floor((q[k] - lo_[k]) / cell_)), 0, dims_[k] - 1);
      idx = idx * static_cast<std::size_t>(dims_[k]) + static_cast<std::size_t>(c);
    }
    return &grid_[idx];
  }

  // Vigour of a shoot from apical control (Stava et al.): each branching level divides the
  // growth rate by that level's control AC(k, t) = base * age_factor^t * level_factor^k.
  double vigour(int level, int t) const {
    double v = 1.0;
    const double age = std::pow(p_.apical_control_age_factor, t);
    for (int k = 0; k < level; ++k) {
      v /= p_.apical_control_base * age * std::pow(p_.apical_control_level_factor, k);
    }
    return std::clamp(v, 0.02, 5.0);
  }

  // Direction of the light: up and out of the crown (light-free stand-in for Stava's light).
  // The outward part fades in over the inner half of the crown radius, so shoots near the
  // axis (and the stem itself) are not pushed to one side by noise.
  Eigen::Vector3d light_dir(const Eigen::Vector3d& q, int level) const {
    Eigen::Vector3d l = kUp;
    if (level == 0) return l;
    Eigen::Vector3d out = q - centre_;
    out.y() = 0;
    const double n = out.norm();
    if (n > 1e-9) l += 0.8 * std::min(1.0, n / (0.5 * crown_radius_)) * out / n;
    return l.normalized();
  }

  void process_buds(int t) {
    std::size_t keep = 0;
    for (std::size_t i = 0; i < buds_.size(); ++i) {
      Bud b = buds_[i];
      b.age += 1;
      const Node& at = nodes_[static_cast<std::size_t>(b.node)];
      if (b.age > p_.max_bud_age || at.pos.y() < prune_height_ || rng_.uniform() < p_.lateral_bud_kill_probability) {
        ++stats_.dead_buds;
        continue;
      }
      const Shoot& owner = shoots_[static_cast<std::size_t>(b.shoot)];
      // Apical dominance: inhibition by the live apex falls with distance and bud age.
      double inhibition = 0.0;
      if (owner.state == ShootState::Active) {
        const int d = owner.length - b.index;
        inhibition = p_.apical_dominance_base * std::pow(p_.apical_dominance_distance_factor, d) *
                     std::pow(p_.apical_dominance_age_factor, b.age);
      }
      const double sprout = std::clamp(1.0 - inhibition, 0.0, 1.0);
      if (rng_.uniform() < sprout) {
        Shoot s;
        s.level = owner.level + 1;
        s.tip = b.node;
        s.heading = b.dir;
        s.roll = rng_.uniform(0.0, 2.0 * std::numbers::pi);
        shoots_.push_back(s);
        continue;
      }
      buds_[keep++] = b;
    }
    buds_.resize(keep);
    (void)t;
  }

  void add_lateral_buds(Shoot& s, int node, int shoot_index) {
    s.roll += rng_.normal(p_.roll_angle_mean, p_.roll_angle_variance) * kDeg;
    const int n = p_.lateral_buds;
    const Eigen::Vector3d ref = any_perpendicular(s.heading);
    for (int j = 0; j < n; ++j) {
      const double phi = s.roll + j * 2.0 * std::numbers::pi / n;
      const double angle =
          std::clamp(std::abs(rng_.normal(p_.branching_angle_mean, p_.branching_angle_variance)), 0.0, 180.0);
      const Eigen::Vector3d axis = rotate(ref, s.heading, phi);
      buds_.push_back({node, shoot_index, s.length, rotate(s.heading, axis, angle * kDeg).normalized(), 0});
    }
  }

  bool grow_shoots(int t) {
    bool grew = false;
    const double length = base_length_ * std::pow(p_.internode_length_age_factor, t);
    const std::size_t count = shoots_.size();
    for (std::size_t si = 0; si < count; ++si) {
      Shoot& s = shoots_[si];
      if (s.state != ShootState::Active) continue;
      // The stem's apex is spared until it clears the pruned bole: below it no lateral may
      // take over, and one unlucky draw would leave a bare pole.
      const bool spared = s.level == 0 && nodes_[static_cast<std::size_t>(s.tip)].pos.y() < prune_height_ + length;
      if (!spared && rng_.uniform() < p_.apical_bud_kill_probability) {
        s.state = ShootState::Dead;
        ++stats_.dead_buds;
        continue;
      }
      const double want = p_.growth_rate * vigour(s.level, t) + s.carry;
      const int n = std::min(static_cast<int>(std::floor(want)), 32);
      s.carry = want - std::floor(want);
      for (int k = 0; k < n; ++k) {
        if (static_cast<int>(nodes_.size()) - 1 >= 2 * p_.max_internodes) {
          stats_.internode_cap_reached = true;  // hard stop: a cycle may overshoot the cap at most 2x
          return grew;
        }
        const Eigen::Vector3d from = nodes_[static_cast<std::size_t>(s.tip)].pos;
        Eigen::Vector3d d = perturb(s.heading, p_.apical_angle_variance, rng_);
        // The stem is orthotropic: it always turns up (at least kStemGravitropism), so it stays
        // near the crown axis; negative gravitropism (weeping) acts on the laterals only.
        const double gravi = s.level == 0 ? std::max(p_.gravitropism, kStemGravitropism) : p_.gravitropism;
        d = (d + p_.phototropism * light_dir(from, s.level) + gravi * kUp).normalized();
        if (!d.allFinite()) d = s.heading;
        Eigen::Vector3d q = from + d * length;
        if (!inside(q) && s.level == 0) {
          // The stem must find its way up a thin trunk zone: before giving up, try sliding
          // along the boundary (the heading without its outward part), then turning inward.
          const Eigen::Vector3d g = sdf_gradient(vol_, q, 0.25 * length);
          const Eigen::Vector3d slid = d - std::max(0.0, d.dot(g)) * g;
          const std::array<Eigen::Vector3d, 3> candidates{(slid + 0.5 * kUp), (kUp - 0.5 * g), (kUp - 1.5 * g)};
          for (const Eigen::Vector3d& c : candidates) {
            if (c.norm() < 1e-6) continue;
            const Eigen::Vector3d dc = c.normalized();
            const Eigen::Vector3d qc = from + dc * length;
            if (inside(qc)) {
              d = dc;
              q = qc;
              break;
            }
          }
        }
        std::uint16_t* occupancy = nullptr;
        if (inside(q)) {
          occupancy = cell(q);
          if (*occupancy >= p_.crowding && s.level > 0) {  // the stem is never shaded out
            s.state = ShootState::Dead;  // shaded out by its neighbours
            ++stats_.crowded_buds;
            break;
          }
        }
        if (!inside(q)) {
          // The method's core rule: a bud whose next internode leaves the volume goes stale.
          // Its last, shorter internode (half length) still grows when that stays inside, so the
          // crown reaches closer to the boundary.
          const Eigen::Vector3d half = from + d * (0.5 * length);
          if (inside(half) && static_cast<int>(nodes_.size()) - 1 < 2 * p_.max_internodes) {
            nodes_.push_back({half, s.tip});
            s.tip = static_cast<int>(nodes_.size()) - 1;
            s.length += 1;
            grew = true;
          }
          s.state = ShootState::Stale;
          ++stats_.stale_buds;
          stale_nodes_.push_back(s.tip);
          break;
        }
        const int id = static_cast<int>(nodes_.size());
        if (*occupancy < 0xffff) *occupancy += 1;
        nodes_.push_back({q, s.tip});
        s.tip = id;
        s.heading = d;
        s.length += 1;
        grew = true;
        add_lateral_buds(s, id, static_cast<int>(si));
      }
    }
    return grew;
  }

  // Space colonization (Runions, Lane & Prusinkiewicz 2007, "Modeling trees with a space
  // colonization algorithm") continuing the growth into the parts of the volume the cycles left
  // empty (Stava's light-driven model would grow toward such gaps; our light-free cycles do not).
  // Attraction points on a jittered grid of spacing dk (the kill distance, a few internodes, so
  // the density follows the volume's scale) fill the volume above the pruned bole; every point
  // within dk of a node is removed. Each remaining point pulls its nearest node within the
  // influence radius; a pulled node grows one internode toward the mean direction of its
  // points, under the same containment rule (a step leaving the volume makes the node stale
  // for the fill). New nodes kill the points within dk. Runs until no node grows.
  void fill_gaps(Progress& progress) {
    if (p_.fill_cycles <= 0 || nodes_.size() < 2) return;
    const double len = base_length_ * std::pow(p_.internode_length_age_factor, std::max(0, stats_.cycles - 1));
    const double dk = p_.fill_kill_distance * len;
    const double di = kFillInfluence * dk;
    const Eigen::Vector3d lo = vol_.bounds.min();
    const Eigen::Vector3d ext = vol_.bounds.sizes().cwiseMax(1e-6);
    // Attraction points: a jittered grid, at most ~kMaxFillPoints^... cells (spacing grows for huge volumes).
    double sp = dk;
    while ((ext / sp).prod() > kMaxFillCells) sp *= 1.2;
    std::array<int, 3> pd{};
    for (int k = 0; k < 3; ++k) pd[k] = std::max(1, static_cast<int>(std::ceil(ext[k] / sp)));
    std::vector<Eigen::Vector3d> pts;
    std::vector<double> kill;  // per point kill distance
    const double y_min = std::max(prune_height_, lo.y());
    for (int iz = 0; iz < pd[2]; ++iz) {
      for (int iy = 0; iy < pd[1]; ++iy) {
        for (int ix = 0; ix < pd[0]; ++ix) {
          const Eigen::Vector3d q = lo + sp * Eigen::Vector3d(ix + rng_.uniform(0.15, 0.85), iy + rng_.uniform(0.15, 0.85),
                                                              iz + rng_.uniform(0.15, 0.85));
          if (q.y() < y_min) continue;
          // Only the outer shell of the crown is filled: leaves grow where the light is (a
          // real crown's interior is mostly bare wood), and the shell is what is seen.
          const double dq = std::max(vol_.distance(q), q.y() - vol_.height);
          if (dq > 0.0 || dq < -kFillShell * dk) continue;
          pts.push_back(q);
          // Points along the boundary must come nearer (one internode): the rim is what the
          // silhouette is made of.
          kill.push_back(dq > -dk ? kRimKill * len : dk);
        }
      }
    }
    if (pts.empty()) return;

    // Nodes in a hash grid of cell dk (nodes are only added).
    const double c = std::max(dk, std::cbrt(ext.prod() / kMaxFillCells));
    std::array<int, 3> nd{};
    for (int k = 0; k < 3; ++k) nd[k] = std::max(1, static_cast<int>(std::ceil(ext[k] / c)) + 1);
    std::vector<std::vector<int>> bucket(static_cast<std::size_t>(nd[0]) * static_cast<std::size_t>(nd[1]) *
                                         static_cast<std::size_t>(nd[2]));
    auto cell_of = [&](const Eigen::Vector3d& q) {
      std::array<int, 3> ci{};
      for (int k = 0; k < 3; ++k) ci[k] = std::clamp(static_cast<int>(std::floor((q[k] - lo[k]) / c)), 0, nd[k] - 1);
      return ci;
    };
    auto bucket_at = [&](int x, int y, int z) -> std::vector<int>& {
      return bucket[(static_cast<std::size_t>(z) * static_cast<std::size_t>(nd[1]) + static_cast<std::size_t>(y)) *
                        static_cast<std::size_t>(nd[0]) + static_cast<std::size_t>(x)];
    };
    // A node may sprout in the fill when it is above the pruned bole (the bole stays bare).
    std::vector<std::uint8_t> can_grow;
    auto add_to_grid = [&](int id) {
      const Eigen::Vector3d& q = nodes_[static_cast<std::size_t>(id)].pos;
      const auto ci = cell_of(q);
      bucket_at(ci[0], ci[1], ci[2]).push_back(id);
      can_grow.push_back(id > 0 && q.y() >= prune_height_ ? 1 : 0);
    };
    for (int id = 0; id < static_cast<int>(nodes_.size()); ++id) add_to_grid(id);
    // Only leaf-bearing nodes (the thin twigs, as make_foliage places leaves) fill space: a bare
    // limb passing a gap leaves it empty in the silhouette. Nodes precede their children.
    std::vector<int> tips(nodes_.size(), 0);
    std::vector<std::uint8_t> has_child(nodes_.size(), 0);
    for (std::size_t i = 1; i < nodes_.size(); ++i) has_child[static_cast<std::size_t>(nodes_[i].parent)] = 1;
    for (std::size_t i = nodes_.size(); i-- > 0;) {
      if (!has_child[i]) tips[i] += 1;
      if (nodes_[i].parent >= 0) tips[static_cast<std::size_t>(nodes_[i].parent)] += tips[i];
    }
    std::vector<std::uint8_t> leafy(nodes_.size());
    for (std::size_t i = 0; i < nodes_.size(); ++i) leafy[i] = i > 0 && tips[i] <= p_.foliage_tip_count ? 1 : 0;

    // Nearest growable node within `radius` (ring search; -1 if none).
    auto nearest = [&](const Eigen::Vector3d& q, double radius, const std::vector<std::uint8_t>& allowed) {
      const auto ci = cell_of(q);
      const int rings = static_cast<int>(std::ceil(radius / c));
      int best = -1;
      double best_d2 = radius * radius;
      for (int r = 0; r <= rings; ++r) {
        if (best >= 0 && (r - 1) * c > std::sqrt(best_d2)) break;  // farther rings cannot be closer
        for (int z = std::max(0, ci[2] - r); z <= std::min(nd[2] - 1, ci[2] + r); ++z) {
          for (int y = std::max(0, ci[1] - r); y <= std::min(nd[1] - 1, ci[1] + r); ++y) {
            for (int x = std::max(0, ci[0] - r); x <= std::min(nd[0] - 1, ci[0] + r); ++x) {
              if (std::max({std::abs(x - ci[0]), std::abs(y - ci[1]), std::abs(z - ci[2])}) != r) continue;
              for (int id : bucket_at(x, y, z)) {
                if (!allowed[static_cast<std::size_t>(id)]) continue;
                const double d2 = (nodes_[static_cast<std::size_t>(id)].pos - q).squaredNorm();
                if (d2 < best_d2 || (d2 == best_d2 && id < best)) {
                  best_d2 = d2;
                  best = id;
                }
              }
            }
          }
        }
      }
      return best;
    };

    // Points already within the kill distance of a leafy node are filled.
    std::size_t keep = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (nearest(pts[i], kill[i], leafy) < 0) {
        pts[keep] = pts[i];
        kill[keep] = kill[i];
        ++keep;
      }
    }
    pts.resize(keep);
    kill.resize(keep);
    stats_.fill_points = static_cast<int>(pts.size());
    if (pts.empty()) return;
    std::vector<int> owner(pts.size());
    std::vector<std::uint8_t> failures(pts.size(), 0);
    for (std::size_t i = 0; i < pts.size(); ++i) owner[i] = nearest(pts[i], di, can_grow);

    std::vector<Eigen::Vector3d> pull;  // per node, sum of unit directions to its points
    std::vector<int> pulled;
    progress.begin("growth: filling the volume", static_cast<std::size_t>(p_.fill_cycles));
    const int cap = 2 * p_.max_internodes;
    for (int step = 0; step < p_.fill_cycles && !pts.empty(); ++step) {
      stats_.fill_steps = step + 1;
      pull.assign(nodes_.size(), Eigen::Vector3d::Zero());
      pulled.clear();
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const int o = owner[i];
        if (o < 0) continue;
        const Eigen::Vector3d d = pts[i] - nodes_[static_cast<std::size_t>(o)].pos;
        if (pull[static_cast<std::size_t>(o)].isZero()) pulled.push_back(o);
        pull[static_cast<std::size_t>(o)] += d.normalized();
      }
      if (pulled.empty()) break;
      std::sort(pulled.begin(), pulled.end());
      const std::size_t first_new = nodes_.size();
      for (int o : pulled) {
        if (static_cast<int>(nodes_.size()) - 1 >= cap) {
          stats_.internode_cap_reached = true;
          break;
        }
        const Eigen::Vector3d from = nodes_[static_cast<std::size_t>(o)].pos;
        Eigen::Vector3d d = pull[static_cast<std::size_t>(o)];
        if (d.norm() < 0.3) {  // points on opposite sides: head for the nearest one instead
          double best = std::numeric_limits<double>::max();
          for (std::size_t i = 0; i < pts.size(); ++i) {
            if (owner[i] != o) continue;
            const double d2 = (pts[i] - from).squaredNorm();
            if (d2 < best) {
              best = d2;
              d = pts[i] - from;
            }
          }
        }
        d = perturb(d.normalized(), 0.5 * p_.apical_angle_variance, rng_);
        d = (d + 0.5 * p_.gravitropism * kUp).normalized();
        if (!d.allFinite()) continue;
        Eigen::Vector3d q = from + d * len;
        if (!inside(q)) q = from + d * (0.5 * len);  // a last, shorter internode at the boundary
        if (!inside(q)) {
          // Containment as in the cycles: this node cannot grow that way (stale for the fill).
          can_grow[static_cast<std::size_t>(o)] = 0;
          ++stats_.stale_buds;
          stale_nodes_.push_back(o);
          continue;
        }
        const int id = static_cast<int>(nodes_.size());
        nodes_.push_back({q, o});
        add_to_grid(id);
        ++stats_.fill_internodes;
      }
      // New nodes kill the points within dk and may become the nearest node of others.
      keep = 0;
      for (std::size_t i = 0; i < pts.size(); ++i) {
        bool killed = false;
        int o = owner[i];
        double od2 = o >= 0 ? (nodes_[static_cast<std::size_t>(o)].pos - pts[i]).squaredNorm() : di * di;
        for (std::size_t n = first_new; n < nodes_.size(); ++n) {
          const double d2 = (nodes_[n].pos - pts[i]).squaredNorm();
          if (d2 <= kill[i] * kill[i]) {
            killed = true;
            break;
          }
          if (d2 < od2) {
            od2 = d2;
            o = static_cast<int>(n);
          }
        }
        if (killed) continue;
        if (o >= 0 && !can_grow[static_cast<std::size_t>(o)]) {
          // Its node went stale: after a few tries the point is unreachable (a thin pocket).
          if (++failures[i] >= kFillTries) continue;
          o = nearest(pts[i], di, can_grow);
        }
        pts[keep] = pts[i];
        kill[keep] = kill[i];
        owner[keep] = o;
        failures[keep] = failures[i];
        ++keep;
      }
      pts.resize(keep);
      kill.resize(keep);
      owner.resize(keep);
      failures.resize(keep);
      progress.update(static_cast<std::size_t>(step + 1));
      if (nodes_.size() == first_new || stats_.internode_cap_reached) break;
    }
    progress.end();
  }

  const GrowthVolume& vol_;
  const GrowthParameters& p_;
  Rng rng_;
  double scale_ = 1.0;
  double base_length_ = 0.3;
  double prune_height_ = 0.0;
  Eigen::Vector3d centre_;
  double crown_radius_ = 1.0;
  std::vector<Node> nodes_;
  std::vector<Shoot> shoots_;
  std::vector<Bud> buds_;
  std::vector<int> stale_nodes_;
  GrowthStats stats_;
  double cell_ = 1.0;
  Eigen::Vector3d lo_ = Eigen::Vector3d::Zero();
  std::array<int, 3> dims_{1, 1, 1};
  std::vector<std::uint16_t> grid_;
};

// Bends each lateral axis down by its weight (Stava et al.'s gravity bending): the moment of
// the wood it carries (length * r^2 * lever arm) over its stiffness (r^4 of its base, as for a
// beam), rotating its whole subtree about its junction. A rotation that would move any node
// out of the volume is halved, then skipped, so containment still holds.
int bend_by_gravity(Skeleton& sk, const GrowthVolume& vol, double strength) {
  if (strength <= 0 || sk.size() < 3) return 0;
  const std::vector<int> pre = sk.preorder();
  const std::size_t n = sk.size();
  std::vector<int> pos(n), size(n, 1);
  for (std::size_t k = 0; k < pre.size(); ++k) pos[static_cast<std::size_t>(pre[k])] = static_cast<int>(k);
  for (auto it = pre.rbegin(); it != pre.rend(); ++it) {
    const int p = sk.node(*it).parent;
    if (p >= 0) size[static_cast<std::size_t>(p)] += size[static_cast<std::size_t>(*it)];
  }
  constexpr double kStiffness = 2e-3;  // calibrated: strength 1 droops a long thin limb by ~45 deg
  int bent = 0;
  std::vector<Eigen::Vector3d> moved;
  for (const Branch& axis : sk.axes()) {
    if (axis.order < 1 || axis.nodes.size() < 2) continue;
    const int pivot_id = axis.nodes[0];
    const int first = axis.nodes[1];
    const Eigen::Vector3d pivot = sk.node(pivot_id).position;
    const int begin = pos[static_cast<std::size_t>(first)];
    const int end = begin + size[static_cast<std::size_t>(first)];
    double moment = 0;
    for (int k = begin; k < end; ++k) {
      const auto& nd = sk.node(pre[static_cast<std::size_t>(k)]);
      const Eigen::Vector3d& a = sk.node(nd.parent).position;
      const Eigen::Vector3d mid = 0.5 * (a + nd.position) - pivot;
      moment += (nd.position - a).norm() * nd.radius * nd.radius * std::hypot(mid.x(), mid.z());
    }
    const double r0 = sk.node(first).radius;
    if (r0 <= 0) continue;
    const Eigen::Vector3d chord = sk.node(axis.nodes.back()).position - pivot;
    const Eigen::Vector3d horiz(chord.x(), 0, chord.z());
    if (horiz.norm() < 1e-9 || chord.norm() < 1e-9) continue;
    // Never past hanging straight down.
    const double from_down = std::acos(std::clamp(-chord.y() / chord.norm(), -1.0, 1.0));
    double theta = std::min({strength * kStiffness * moment / std::pow(r0, 4), 0.8 * from_down, 1.0});
    if (theta < 1e-4) continue;
    const Eigen::Vector3d rot_axis = kUp.cross(horiz).normalized();
    for (int attempt = 0; attempt < 3; ++attempt, theta *= 0.5) {
      const Eigen::Matrix3d r = Eigen::AngleAxisd(theta, rot_axis).toRotationMatrix();
      moved.clear();
      bool ok = true;
      for (int k = begin; k < end && ok; ++k) {
        const Eigen::Vector3d q = pivot + r * (sk.node(pre[static_cast<std::size_t>(k)]).position - pivot);
        ok = q.y() <= vol.height && vol.distance(q) <= 0.0;
        moved.push_back(q);
      }
      if (!ok) continue;
      for (int k = begin; k < end; ++k) {
        sk.node(pre[static_cast<std::size_t>(k)]).position = moved[static_cast<std::size_t>(k - begin)];
      }
      ++bent;
      break;
    }
  }
  return bent;
}

}  // namespace

void check_growth_volume(const GrowthVolume& volume) {
  if (!volume.distance) throw InputError("volume", "no distance function");
  if (!std::isfinite(volume.height) || volume.height < 0.1) {
    throw InputError("volume", "volume too small to grow in: crown height " + metres(volume.height) +
                                   " (needs at least 0.1 m)");
  }
  if (volume.bounds.isEmpty()) throw InputError("volume", "volume too small to grow in: empty bounds");
  const Eigen::Vector3d ext = volume.bounds.sizes();
  const double width = std::min(ext.x(), ext.z());
  if (!std::isfinite(width) || width < 0.05) {
    throw InputError("volume", "volume too thin to grow in: crown width " + metres(width) +
                                   " (needs at least 0.05 m)");
  }
}

void assign_pipe_radii(Skeleton& sk, double exponent, double root_radius, double tip_radius) {
  if (sk.empty()) return;
  const std::vector<int> pre = sk.preorder();
  std::vector<double> area(sk.size(), 0.0);  // r^n
  for (auto it = pre.rbegin(); it != pre.rend(); ++it) {
    const auto& nd = sk.node(*it);
    double a = 0;
    for (int c : nd.children) a += area[static_cast<std::size_t>(c)];
    area[static_cast<std::size_t>(*it)] = nd.children.empty() ? 1.0 : a;
  }
  const double root_r = std::pow(area[static_cast<std::size_t>(sk.root())], 1.0 / exponent);
  const double k = root_radius > 0 ? root_radius / root_r : tip_radius;
  for (int id : pre) sk.node(id).radius = k * std::pow(area[static_cast<std::size_t>(id)], 1.0 / exponent);
}

GrowthResult grow_skeleton(const GrowthVolume& volume, const GrowthParameters& params, std::uint64_t seed,
                           Progress& progress) {
  check_growth_volume(volume);
  validate_parameters(params, "parameters");
  Simulation sim(volume, params, seed);
  sim.run(progress);
  GrowthResult out;
  out.stats = sim.stats();
  const auto& nodes = sim.nodes();
  if (nodes.size() < 4 && out.stats.stale_buds == 0) {
    // Nothing was stopped by the volume: the parameters themselves grow (almost) nothing.
    throw InputError(params.name, "the parameters grow only " + std::to_string(nodes.size() - 1) +
                                      " internodes in " + std::to_string(out.stats.cycles) +
                                      " cycles (raise growth_rate or cycles)");
  }
  if (nodes.size() < 4) {
    throw InputError("volume", "volume too thin to grow in: only " + std::to_string(nodes.size() - 1) +
                                   " internodes of " + metres(out.stats.internode_length) +
                                   " fit (is the root at the bottom of the volume?)");
  }
  out.skeleton.set_up(UpAxis::Y);
  for (const Node& nd : nodes) out.skeleton.add_node(nd.pos, 0.0, nd.parent);
  out.stats.internodes = static_cast<int>(nodes.size()) - 1;
  assign_pipe_radii(out.skeleton, params.pipe_exponent, volume.trunk_radius, params.tip_radius);
  out.stats.bent_branches = bend_by_gravity(out.skeleton, volume, params.gravity_bending);
  out.stale_nodes = sim.stale_nodes();
  return out;
}

CrownFill crown_fill(const GrowthVolume& volume, const Skeleton& skeleton, const Mesh& foliage, int max_side) {
  CrownFill f;
  const Aabb3d& b = volume.bounds;
  ViewBox box{b.min().x(), b.max().x(), b.min().y(), std::max(b.max().y(), volume.height)};
  const double w = box.x_max - box.x_min, h = box.y_max - box.y_min;
  if (w <= 0 || h <= 0) return f;
  f.width = std::max(8, static_cast<int>(std::lround(max_side * std::min(1.0, w / h))));
  f.height = std::max(8, static_cast<int>(std::lround(max_side * std::min(1.0, h / w))));
  const auto vol = volume_front_silhouette(volume.distance, b, box, f.width, f.height);
  auto tree = rasterize_front_silhouette(foliage, box, f.width, f.height);
  rasterize_skeleton_front_silhouette(skeleton, box, f.width, f.height, tree);
  std::size_t inter = 0, uni = 0, nv = 0;
  for (std::size_t i = 0; i < vol.size(); ++i) {
    inter += (vol[i] && tree[i]) ? 1 : 0;
    uni += (vol[i] || tree[i]) ? 1 : 0;
    nv += vol[i] ? 1 : 0;
  }
  f.covered_fraction = nv ? static_cast<double>(inter) / static_cast<double>(nv) : 0.0;
  f.iou = uni ? static_cast<double>(inter) / static_cast<double>(uni) : 0.0;
  return f;
}

GrownTree grow_tree(const GrowthVolume& volume, const GrowthParameters& params, const FoliageOptions& foliage,
                    Season season, std::uint64_t seed, Progress& progress) {
  GrowthResult g = grow_skeleton(volume, params, seed, progress);
  GrownTree t;
  t.stats = g.stats;
  t.stale_nodes = std::move(g.stale_nodes);
  t.skeleton = std::move(g.skeleton);
  // Foliage draws from its own stream so changing leaf options never changes the branches.
  Rng leaf_rng(seed ^ 0x9e3779b97f4a7c15ULL);
  progress.begin("growth: leaves");
  FoliageOptions fo = foliage;
  if (!fo.clip_distance) {
    // Leaves end where the volume ends (the height limit included), like the branches.
    fo.clip_distance = [&volume](const Eigen::Vector3d& q) {
      return std::max(volume.distance(q), q.y() - volume.height);
    };
  }
  t.foliage = make_foliage(t.skeleton, fo, season, leaf_rng);
  progress.end();
  t.leaf_cards = static_cast<int>(t.foliage.triangle_count() / 2);
  t.fill = crown_fill(volume, t.skeleton, t.foliage);
  return t;
}

}  // namespace treerecon

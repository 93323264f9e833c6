// Leaf cards at the scan's leaf points (scan_foliage.h).
#include "treerecon/fit/scan_foliage.h"

#include <algorithm>
#include <cmath>
#include <future>
#include <numbers>

#include <Eigen/Eigenvalues>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include "treerecon/cloud/filters.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/random.h"

namespace treerecon {

namespace {

// A card is about this many leaf-point spacings long: cells then hold a dozen points or so,
// enough for a plane, and a card's corners stay within a few spacings of the points.
constexpr double kCellSpacings = 4.0;
// Points that fix a card's plane: a cell with fewer borrows its nearest leaf points.
constexpr std::size_t kPlanePoints = 8;

struct Cell {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();
  std::size_t count = 0;
  std::int64_t key = 0;
};

std::int64_t cell_key(const Eigen::Vector3f& p, float inv) {
  // 21 bits per axis: +-1e6 cells, far beyond one tree (positions are relative to the origin).
  constexpr std::int64_t kHalf = 1 << 20;
  auto c = [&](float x) { return std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(x * inv)) + kHalf, 0, 2 * kHalf - 1); };
  return c(p.x()) << 42 | c(p.y()) << 21 | c(p.z());
}

}  // namespace

ScanFoliage scan_foliage(const PointCloud& cloud, const std::vector<bool>& leaf, const ScanFoliageOptions& o) {
  ScanFoliage out;
  out.mesh.name = "leaves";
  out.mesh.origin = cloud.origin();
  out.mesh.up = cloud.up();
  const SeasonLook look = season_look(o.season);
  if (o.season == Season::Winter || leaf.size() != cloud.size()) return out;
  std::vector<Eigen::Vector3f> pts;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (leaf[i] && cloud.positions()[i].allFinite()) pts.push_back(cloud.positions()[i]);
  }
  if (pts.size() < o.min_points) return out;
  // The material's leaf texture (PNG encoding) meanwhile, on its own thread: it does not depend
  // on the points.
  std::future<Material> material = std::async(std::launch::async, leaf_material);
  const KdTree tree(pts);
  double size = o.leaf_size;
  if (!(size > 0)) size = std::clamp(kCellSpacings * estimate_spacing(tree, 2000, o.seed), o.min_leaf_size, o.max_leaf_size);
  out.leaf_size = size;
  // Cells by sorting (key, point) pairs: the cells in key order, each summing its points in
  // input order (as one serial pass over the points would).
  const float inv = static_cast<float>(1.0 / size);
  std::vector<std::pair<std::int64_t, std::uint32_t>> keyed(pts.size());
  tbb::parallel_for(std::size_t{0}, pts.size(), [&](std::size_t i) {
    keyed[i] = {cell_key(pts[i], inv), static_cast<std::uint32_t>(i)};
  });
  tbb::parallel_sort(keyed.begin(), keyed.end());  // unique pairs: a deterministic order
  std::vector<std::size_t> first;                  // each cell's first pair
  for (std::size_t i = 0; i < keyed.size(); ++i) {
    if (i == 0 || keyed[i].first != keyed[i - 1].first) first.push_back(i);
  }
  first.push_back(keyed.size());
  std::vector<Cell> cells(first.size() - 1);
  tbb::parallel_for(std::size_t{0}, cells.size(), [&](std::size_t ci) {
    Cell& c = cells[ci];
    c.key = keyed[first[ci]].first;
    for (std::size_t i = first[ci]; i < first[ci + 1]; ++i) {
      const Eigen::Vector3d p = pts[keyed[i].second].cast<double>();
      c.sum += p;
      c.outer += p * p.transpose();
      ++c.count;
    }
  });
  out.cells = cells.size();
  Rng rng(o.seed);
  // Cards in a random order (so a prefix is an even thinning, thin_cards), each cell kept with the
  // season's density.
  std::vector<std::size_t> order(cells.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.below(i)]);
  const double keep = std::clamp(look.density * o.density_scale, 0.0, 1.0);
  Mesh& mesh = out.mesh;
  mesh.materials.push_back(material.get());
  // The draws in card order (serial: one random stream), then each card's plane on its own
  // (parallel), then the cards appended in order: the same bytes as one serial loop.
  struct Card {
    std::size_t cell;
    double tint, shade, twist;
    Eigen::Vector3d base = Eigen::Vector3d::Zero(), tip = base, half = base, normal = base;
  };
  std::vector<Card> cards;
  cards.reserve(order.size());
  for (std::size_t ci : order) {
    const double draw = rng.uniform(), tint = rng.uniform(), shade = rng.uniform(0.9, 1.05), twist = rng.uniform(-0.3, 0.3);
    if (cells[ci].count < o.min_points || draw >= keep) continue;
    cards.push_back({.cell = ci, .tint = tint, .shade = shade, .twist = twist});
  }
  // Visited in cell (key) order, not card order: neighbouring cells' nearest-point queries then
  // touch the same part of the tree (the card order is random).
  std::vector<std::uint32_t> by_cell(cards.size());
  for (std::size_t q = 0; q < cards.size(); ++q) by_cell[q] = static_cast<std::uint32_t>(q);
  std::sort(by_cell.begin(), by_cell.end(), [&](std::uint32_t a, std::uint32_t b) { return cards[a].cell < cards[b].cell; });
  constexpr std::size_t kCardsPerTask = 256;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, cards.size(), kCardsPerTask), [&](const auto& range) {
    for (std::size_t r = range.begin(); r != range.end(); ++r) {
      Card& card = cards[by_cell[r]];
      const Cell& c = cells[card.cell];
      const double n = static_cast<double>(c.count);
      const Eigen::Vector3d centre = c.sum / n;
      // The plane of the leaf points around the cell (its own, or on sparse scans its neighbours'
      // too: kPlanePoints nearest).
      Eigen::Matrix3d cov = c.outer / n - centre * centre.transpose();
      if (c.count < kPlanePoints) {
        std::uint32_t idx[kPlanePoints];
        float sq[kPlanePoints];
        const std::size_t k = tree.knn(centre.cast<float>(), kPlanePoints, idx, sq);
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (std::size_t j = 0; j < k; ++j) mean += pts[idx[j]].cast<double>();
        mean /= static_cast<double>(std::max<std::size_t>(k, 1));
        cov.setZero();
        for (std::size_t j = 0; j < k; ++j) {
          const Eigen::Vector3d d = pts[idx[j]].cast<double>() - mean;
          cov += d * d.transpose();
        }
      }
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
      Eigen::Vector3d along = eig.eigenvectors().col(2), normal = eig.eigenvectors().col(0);
      if (!along.allFinite() || !normal.allFinite() || along.norm() < 0.5) {
        along = Eigen::Vector3d::UnitX();
        normal = Eigen::Vector3d::UnitY();
      }
      // A little twist about the normal so a crown of cards does not show the grid's directions.
      along = Eigen::AngleAxisd(card.twist, normal) * along;
      const Eigen::Vector3d side = normal.cross(along).normalized();
      const double len = size, wid = size / o.leaf_aspect;
      card.base = centre - 0.5 * len * along;
      card.tip = centre + 0.5 * len * along;
      card.half = 0.5 * wid * side;
      card.normal = normal;
    }
  });
  mesh.positions.reserve(4 * cards.size());
  mesh.normals.reserve(4 * cards.size());
  mesh.colors.reserve(4 * cards.size());
  mesh.uvs.reserve(4 * cards.size());
  mesh.indices.reserve(6 * cards.size());
  for (const Card& card : cards) {
    append_leaf_card(mesh, card.base, card.tip, card.half, card.normal, leaf_color(look, card.tint, card.shade));
  }
  out.cards = cards.size();
  if (mesh.indices.empty()) {
    mesh.materials.clear();
  } else {
    mesh.submeshes.push_back({0, 0, static_cast<std::uint32_t>(mesh.indices.size())});
  }
  return out;
}

Mesh thin_cards(const Mesh& foliage, double share) {
  Mesh out = foliage;
  const std::size_t cards = foliage.indices.size() / 6;
  const std::size_t keep = static_cast<std::size_t>(std::llround(std::clamp(share, 0.0, 1.0) * static_cast<double>(cards)));
  out.positions.resize(std::min(out.positions.size(), 4 * keep));
  if (!out.normals.empty()) out.normals.resize(out.positions.size());
  if (!out.uvs.empty()) out.uvs.resize(out.positions.size());
  if (!out.colors.empty()) out.colors.resize(out.positions.size());
  out.indices.resize(6 * keep);
  out.submeshes.clear();
  if (out.indices.empty()) {
    out.materials.clear();
  } else {
    out.submeshes.push_back({0, 0, static_cast<std::uint32_t>(out.indices.size())});
  }
  return out;
}

}  // namespace treerecon

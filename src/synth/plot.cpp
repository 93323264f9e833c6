#include "treerecon/synth/plot.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "io/ply_format.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/core/random.h"
#include "treerecon/synth/dataset.h"
#include "treerecon/synth/ray_caster.h"
#include "treerecon/synth/scanner.h"

namespace treerecon::synth {

namespace {

// Crown envelopes may overlap by this share of their radii, so neighbouring branches interlock
// as in a real stand while every tree keeps its own space.
constexpr double kCrownOverlap = 0.1;
constexpr int kPlacementTries = 2000;  // random positions tried per tree before giving up
constexpr double kDefaultCover = 0.35;  // share of the default plot under crown discs
constexpr double kReliefWavelength = 20.0;  // m
constexpr double kGroundMesh = 0.5;         // m, ground triangle size
constexpr double kGroundMargin = 6.0;       // m of ground beyond the plot
constexpr double kRootSink = 0.1;           // m: roots go this far into the ground (no gap on slopes)
constexpr double kStationHeight = 1.5;      // m above the ground
constexpr double kStationSpacing = 12.0;    // m between TLS stations (default grid)
constexpr double kStationClearance = 0.8;   // m from any tree base
constexpr double kMinElevationDeg = -50.0, kMaxElevationDeg = 85.0;  // TLS vertical field of view
constexpr double kAlsLineSpacing = 60.0;    // m between flight lines
constexpr double kAlsSwath = 1.3;           // strip width / line spacing (30 % overlap)
constexpr double kAlsSigma = 0.03;          // m, ALS range noise

std::uint64_t mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

struct Terrain {
  double gx = 0, gy = 0;      // slope gradient
  double relief = 0, phase_x = 0, phase_y = 0;
  double z(double x, double y) const {
    const double k = 2 * M_PI / kReliefWavelength;
    return gx * x + gy * y + relief * std::sin(k * x + phase_x) * std::cos(k * y + phase_y);
  }
};

}  // namespace

SynthPlot make_plot(const PlotSpec& spec, Progress& progress) {
  if (spec.trees < 1) throw InputError("--plot", "the plot needs at least 1 tree");
  if (spec.species.empty()) throw InputError("--species", "no species given");
  if (!(spec.height_min > 0) || spec.height_max < spec.height_min) throw InputError("--height", "bad tree height range");
  SynthPlot plot;
  plot.spec = spec;
  const auto n = static_cast<std::size_t>(spec.trees);
  double size = spec.size;
  Rng rng(mix(spec.seed ^ 0x91075eedull));

  // Trees grown in parallel (each from its own seed).
  std::vector<SynthTree> grown(n);
  std::vector<double> heights(n);
  for (std::size_t i = 0; i < n; ++i) heights[i] = rng.uniform(spec.height_min, spec.height_max);
  progress.begin("synth: growing " + std::to_string(n) + " plot trees", n);
  std::atomic<std::size_t> done{0};
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
    TreeSpec ts;
    ts.species = spec.species[i % spec.species.size()];
    ts.seed = spec.seed * 1000003ull + i;
    ts.height = heights[i];
    ts.max_cycles = spec.max_cycles;
    ts.leaves = spec.leaves;
    grown[i] = make_tree(ts);
    progress.update(++done);
  });
  progress.end();

  // Terrain and placement.
  Terrain terrain;
  const double dir = rng.uniform(0, 2 * M_PI);
  const double grad = std::tan(spec.slope_deg * M_PI / 180.0);
  terrain.gx = grad * std::cos(dir);
  terrain.gy = grad * std::sin(dir);
  terrain.relief = spec.relief;
  terrain.phase_x = rng.uniform(0, 2 * M_PI);
  terrain.phase_y = rng.uniform(0, 2 * M_PI);

  // Default side: the crowns' discs (radius (1 - overlap) x reach) cover kDefaultCover of the plot
  // (random sequential packing jams near 0.55, so placement succeeds quickly).
  if (!(size > 0)) {
    double discs = 0;
    for (const SynthTree& g : grown) {
      double reach = 0;
      const Mesh m = g.meshes().front();
      for (const auto& p : m.positions) reach = std::max(reach, std::hypot(static_cast<double>(p.x()), static_cast<double>(p.y())));
      discs += M_PI * std::pow((1 - kCrownOverlap) * reach, 2);
    }
    size = std::sqrt(discs / kDefaultCover);
  }
  plot.size = size;
  std::vector<Mesh> meshes(n);
  for (std::size_t i = 0; i < n; ++i) {
    PlotTree t;
    t.id = static_cast<int>(i + 1);
    t.species = grown[i].spec.species;
    t.seed = grown[i].spec.seed;
    t.dbh = grown[i].summary.dbh;
    Mesh m = grown[i].meshes().front();
    double reach = 0, top = 0, bottom = 0;
    const double angle = rng.uniform(0, 2 * M_PI), c = std::cos(angle), s = std::sin(angle);
    for (auto& p : m.positions) {
      const Eigen::Vector3d q = m.origin + p.cast<double>();
      p = Eigen::Vector3f(static_cast<float>(c * q.x() - s * q.y()), static_cast<float>(s * q.x() + c * q.y()), static_cast<float>(q.z()));
      reach = std::max(reach, std::hypot(static_cast<double>(p.x()), static_cast<double>(p.y())));
      top = std::max(top, static_cast<double>(p.z()));
      bottom = std::min(bottom, static_cast<double>(p.z()));
    }
    m.origin.setZero();
    m.normals.clear();
    t.height = top - bottom;
    t.crown_radius = reach;
    bool placed = false;
    for (int k = 0; k < kPlacementTries && !placed; ++k) {
      const Eigen::Vector2d xy(rng.uniform(0, size), rng.uniform(0, size));
      placed = true;
      for (const PlotTree& o : plot.trees) {
        if ((o.base.head<2>() - xy).norm() < (1 - kCrownOverlap) * (o.crown_radius + reach)) {
          placed = false;
          break;
        }
      }
      if (placed) t.base = Eigen::Vector3d(xy.x(), xy.y(), terrain.z(xy.x(), xy.y()) - kRootSink);
    }
    if (!placed) {
      throw InputError("--plot-size", std::to_string(spec.trees) + " trees do not fit a " + std::to_string(size) +
                                          " m plot without overlapping crowns; give a larger --plot-size");
    }
    m.origin = t.base;
    meshes[i] = std::move(m);
    plot.trees.push_back(t);
  }

  RayCaster caster;
  for (std::size_t i = 0; i < n; ++i) caster.add_meshes({meshes[i]}, true, static_cast<std::uint32_t>(i + 1));
  {
    const double lo = -kGroundMargin, hi = size + kGroundMargin;
    const int cells = static_cast<int>(std::ceil((hi - lo) / kGroundMesh));
    std::vector<Eigen::Vector3d> v;
    std::vector<std::uint32_t> idx;
    for (int j = 0; j <= cells; ++j) {
      for (int i = 0; i <= cells; ++i) {
        const double x = lo + i * kGroundMesh, y = lo + j * kGroundMesh;
        v.emplace_back(x, y, terrain.z(x, y));
      }
    }
    const auto at = [cells](int i, int j) { return static_cast<std::uint32_t>(j * (cells + 1) + i); };
    for (int j = 0; j < cells; ++j) {
      for (int i = 0; i < cells; ++i) {
        idx.insert(idx.end(), {at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j), at(i + 1, j + 1), at(i, j + 1)});
      }
    }
    caster.add_triangles(v, idx, Surface::Ground, 0);
  }
  caster.commit();

  // Rays of the whole scan, in a fixed order (stations or flight lines, then the grid).
  std::vector<CastRay> rays;
  NoiseModel noise = tls_noise();
  if (spec.scanner == PlotScanner::Tls) {
    const int per_side = spec.stations > 0 ? spec.stations : std::max(2, static_cast<int>(std::lround(size / kStationSpacing)));
    const double step = spec.angular_step_deg * M_PI / 180.0;
    const int cols = std::max(8, static_cast<int>(std::lround(2 * M_PI / step)));
    const int rows = std::max(2, static_cast<int>(std::lround((kMaxElevationDeg - kMinElevationDeg) * M_PI / 180.0 / step)));
    for (int sy = 0; sy < per_side; ++sy) {
      for (int sx = 0; sx < per_side; ++sx) {
        // Stations on a grid inside the plot, half a spacing from its edges.
        double x = size * (sx + 0.5) / per_side;
        const double y = size * (sy + 0.5) / per_side;
        // Not inside a stem: step aside (+X) until clear of every trunk.
        for (bool clear = false; !clear;) {
          clear = true;
          for (const PlotTree& t : plot.trees) {
            if ((t.base.head<2>() - Eigen::Vector2d(x, y)).norm() < kStationClearance) {
              clear = false;
              x += kStationClearance;
              break;
            }
          }
        }
        const Eigen::Vector3d o(x, y, terrain.z(x, y) + kStationHeight);
        for (int r = 0; r < rows; ++r) {
          const double el = kMinElevationDeg * M_PI / 180.0 + (r + 0.5) * step;
          for (int c = 0; c < cols; ++c) {
            const double az = (c + 0.5) * 2 * M_PI / cols;
            CastRay ray;
            ray.origin = o;
            ray.direction = Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
            ray.t_max = noise.max_range;
            rays.push_back(ray);
          }
        }
      }
    }
  } else {
    noise = fixed_noise(kAlsSigma);
    noise.dropout = 0.02;
    const double cell = 1.0 / std::sqrt(spec.als_density);
    double lo = -1.0, hi = size + 1.0;
    for (const PlotTree& t : plot.trees) {
      lo = std::min({lo, t.base.x() - t.crown_radius - 1, t.base.y() - t.crown_radius - 1});
      hi = std::max({hi, t.base.x() + t.crown_radius + 1, t.base.y() + t.crown_radius + 1});
    }
    const int cells = static_cast<int>(std::ceil((hi - lo) / cell));
    Rng jitter(mix(spec.seed ^ 0xa15ull));
    const double z0 = terrain.z(0.5 * size, 0.5 * size) + spec.als_altitude;
    for (int j = 0; j < cells; ++j) {
      for (int i = 0; i < cells; ++i) {
        const double x = lo + (i + jitter.uniform()) * cell, y = lo + (j + jitter.uniform()) * cell;
        // Flight lines along +Y at x_line; each covers kAlsSwath x the line spacing, so
        // neighbouring strips overlap (as flown) and no wedge above a strip's edge goes unseen.
        const double nearest = std::floor(x / kAlsLineSpacing);
        for (double k = nearest - 1; k <= nearest + 1; k += 1) {
          const double x_line = (k + 0.5) * kAlsLineSpacing;
          if (std::abs(x - x_line) > 0.5 * kAlsSwath * kAlsLineSpacing) continue;
          CastRay ray;
          ray.origin = Eigen::Vector3d(x_line, y, z0);
          ray.direction = Eigen::Vector3d(x - x_line, 0, -spec.als_altitude).normalized();
          ray.t_max = 2 * spec.als_altitude + 1000;
          rays.push_back(ray);
        }
      }
    }
  }
  plot.rays = rays.size();
  progress.begin("synth: scanning the plot (" + std::to_string(rays.size()) + " rays)");
  std::vector<CastHit> hits;
  caster.intersect(rays, hits);
  progress.end();

  const double cos_start = std::cos(noise.grazing_start_deg * M_PI / 180.0);
  const std::uint64_t base = mix(spec.seed ^ 0x9107ull);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const CastHit& h = hits[i];
    if (!h.hit() || h.t < noise.min_range || h.t > noise.max_range) continue;
    const Eigen::Vector3d& d = rays[i].direction;
    Rng r(mix(base ^ i));
    const double cos_inc = std::abs(h.normal.dot(d));
    double p_drop = noise.dropout;
    if (cos_inc < cos_start) {
      const double s = 1.0 - cos_inc / cos_start;
      p_drop += (1.0 - p_drop) * s * s * (3.0 - 2.0 * s);
    }
    if (r.uniform() < p_drop) continue;
    const double t = h.t + r.normal(0.0, noise.sigma(h.t));
    plot.cloud.add_world(rays[i].origin + d * t);
    plot.cloud.intensity().push_back(static_cast<float>(surface_reflectance(h.surface) * cos_inc));
    plot.tree.push_back(h.surface == Surface::Ground ? 0 : static_cast<std::int32_t>(h.tag));
  }
  for (std::int32_t id : plot.tree) {
    if (id > 0) ++plot.trees[static_cast<std::size_t>(id - 1)].points;
  }
  return plot;
}

void write_plot(const std::string& dir, const SynthPlot& plot) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw IoError(dir, "cannot create the folder: " + ec.message());
  const auto at = [&dir](const std::string& name) { return (fs::path(dir) / name).string(); };
  const PointCloud& c = plot.cloud;
  write_file_atomically(at("plot.ply"), [&](std::ostream& out) {
    io::ply::BinaryWriter w(out);
    w.text("ply\nformat binary_little_endian 1.0\ncomment written by treerecon " TREERECON_VERSION " synth --plot\n");
    w.text("comment tree: id of the tree the point is on (truth.csv), 0 = ground\n");
    w.text("element vertex " + std::to_string(c.size()) + "\n");
    w.text("property double x\nproperty double y\nproperty double z\nproperty float intensity\nproperty int tree\nend_header\n");
    for (std::size_t i = 0; i < c.size(); ++i) {
      const Eigen::Vector3d p = c.world(i);
      w.put(p.x());
      w.put(p.y());
      w.put(p.z());
      w.put(c.intensity()[i]);
      w.put(plot.tree[i]);
    }
    w.flush();
  });
  write_file_atomically(at("truth.csv"), [&](std::ostream& out) {
    out << "id,x,y,z,height,dbh,crown_radius,species,seed,points\n";
    char buf[256];
    for (const PlotTree& t : plot.trees) {
      std::snprintf(buf, sizeof buf, "%d,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,", t.id, t.base.x(), t.base.y(), t.base.z(), t.height,
                    t.dbh, t.crown_radius);
      out << buf << t.species << ',' << t.seed << ',' << t.points << '\n';
    }
  });
  nlohmann::json j;
  j["generator"] = std::string("treerecon ") + TREERECON_VERSION + " synth --plot";
  j["frame"] = "metres, Z up, the plot's corner at the origin";
  j["trees"] = plot.spec.trees;
  j["size_m"] = plot.size;
  j["seed"] = plot.spec.seed;
  j["species"] = plot.spec.species;
  j["leaves"] = plot.spec.leaves;
  j["scanner"] = plot.spec.scanner == PlotScanner::Tls ? "tls" : "als";
  j["slope_deg"] = plot.spec.slope_deg;
  j["relief_m"] = plot.spec.relief;
  j["rays"] = plot.rays;
  j["points"] = c.size();
  std::size_t ground = 0;
  for (std::int32_t id : plot.tree) ground += id == 0;
  j["ground_points"] = ground;
  j["files"] = {{"cloud", "plot.ply"}, {"truth", "truth.csv"}};
  write_file_atomically(at("plot.json"), [&](std::ostream& out) { out << j.dump(2) << '\n'; });
}

std::vector<std::int32_t> read_tree_labels(const std::string& ply_path) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(ply_path);
  io::ply::Reader r(bytes.data(), bytes.size(), ply_path);
  const int e = r.header().find("vertex");
  if (e < 0) throw InputError(ply_path, "no vertex element");
  const int p = r.header().elements[static_cast<std::size_t>(e)].find("tree");
  if (p < 0) throw InputError(ply_path, "no per-point 'tree' property (write it with treerecon synth --plot)");
  r.seek_element(static_cast<std::size_t>(e));
  std::vector<std::int32_t> out;
  while (r.next_record()) out.push_back(static_cast<std::int32_t>(r.value(static_cast<std::size_t>(p))));
  return out;
}

}  // namespace treerecon::synth

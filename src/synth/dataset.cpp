#include "treerecon/synth/dataset.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/core/random.h"
#include "treerecon/growth/foliage.h"
#include "treerecon/growth/parameters.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/qsm_io.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/mesh/tube_mesher.h"
#include "treerecon/sdf/volume.h"

namespace treerecon::synth {

namespace {

// glTF/growth frame (Y up, camera looking -Z) -> scan frame (Z up, front camera looking +Y).
Eigen::Vector3d y_up_to_z_up(const Eigen::Vector3d& p) { return {p.x(), -p.z(), p.y()}; }

void write_json(const std::string& path, const nlohmann::json& j) {
  write_file_atomically(path, [&](std::ostream& out) { out << j.dump(2) << '\n'; });
}

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }


Aabb3d tree_bounds(const std::vector<Mesh>& meshes) {
  Aabb3d b;
  for (const Mesh& m : meshes) {
    for (const auto& p : m.positions) b.extend(m.origin + p.cast<double>());
  }
  return b;
}

}  // namespace

std::vector<Mesh> SynthTree::meshes() const {
  Mesh m = bark;
  if (foliage.triangle_count() > 0) m.append(foliage);
  return {m};
}

SynthTree make_tree(const TreeSpec& spec, Progress& progress) {
  SynthTree t;
  t.spec = spec;
  GrowthParameters params = load_species(spec.species);
  params.cycles = std::min(params.cycles, std::max(1, spec.max_cycles));
  Rng rng(spec.seed ^ 0x5e1f5eedull);
  const double h = spec.height > 0 ? spec.height : rng.uniform(4.0, 7.0);
  if (!std::isfinite(h) || h < 0.5 || h > 60.0) throw InputError("--height", "tree height must be in 0.5..60 m");
  t.height = h;

  // A seeded crown: a trunk primitive up to the crown base, then a cone (excurrent species,
  // apical control > 1.5) or a half-ellipse profile, sides drawn independently so the crown
  // is not symmetric.
  const bool cone = params.apical_control_base > 1.5;
  const double base = h * rng.uniform(0.2, 0.35);
  const double width = h * (cone ? rng.uniform(0.18, 0.26) : rng.uniform(0.25, 0.4));
  const double trunk_r = h * rng.uniform(0.014, 0.02);
  std::vector<VolumePrimitive> prims;
  prims.push_back({0.0, base, std::max(0.1, 2 * trunk_r), std::max(0.1, 2 * trunk_r)});
  constexpr int slices = 10;
  for (int i = 0; i < slices; ++i) {
    const double s = (i + 0.5) / slices;
    const double w = cone ? width * (1.0 - 0.85 * s) : width * std::sqrt(std::max(0.05, 1.0 - (2 * s - 1) * (2 * s - 1)));
    VolumePrimitive p;
    p.y0 = base + (h - base) * i / slices;
    p.y1 = base + (h - base) * (i + 1) / slices;
    p.left = w * rng.uniform(0.85, 1.15);
    p.right = w * rng.uniform(0.85, 1.15);
    prims.push_back(p);
  }
  const Volume volume(prims, PrimitiveKind::Cylinder, 0.1 * h, Asymmetry{spec.seed, 0.2}, "crown volume");
  GrowthVolume gv;
  gv.distance = [&volume](const Eigen::Vector3d& p) { return volume.distance(p); };
  gv.bounds = volume.bounds();
  gv.height = volume.height();
  gv.trunk_radius = trunk_r;

  GrowthResult g = grow_skeleton(gv, params, spec.seed, progress);
  t.stats = g.stats;
  Mesh foliage;
  if (spec.leaves) {
    FoliageOptions fo = foliage_options(params, h);
    Rng leaf_rng(spec.seed ^ 0x9e3779b97f4a7c15ULL);  // the growth module's leaf stream
    foliage = make_foliage(g.skeleton, fo, Season::Summer, leaf_rng);
  }

  t.skeleton = std::move(g.skeleton);
  for (std::size_t i = 0; i < t.skeleton.size(); ++i) {
    auto& n = t.skeleton.node(static_cast<int>(i));
    n.position = y_up_to_z_up(n.position);
  }
  t.skeleton.set_up(UpAxis::Z);
  for (auto& p : foliage.positions) p = y_up_to_z_up(p.cast<double>()).cast<float>();
  for (auto& n : foliage.normals) n = y_up_to_z_up(n.cast<double>()).cast<float>();
  foliage.up = UpAxis::Z;
  t.foliage = std::move(foliage);

  t.bark = mesh_skeleton(t.skeleton, TubeOptions{});
  t.bark.name = "tree";
  t.cylinders = CylinderModel::from_skeleton(t.skeleton);
  t.summary = t.cylinders.summary();
  return t;
}

PinholeCamera front_camera(const Aabb3d& tree, int width, int height) {
  const double fov_y = 30.0;
  const double ty = std::tan(0.5 * fov_y * M_PI / 180.0);
  const double tx = ty * width / height;
  const Eigen::Vector3d c = tree.center();
  const double hz = 0.5 * tree.sizes().z() * 1.05, hx = 0.5 * tree.sizes().x() * 1.05;
  const double d = std::max(hz / ty, hx / tx);
  const Eigen::Vector3d pos(c.x(), tree.min().y() - d, c.z());
  return PinholeCamera::look_at(pos, pos + Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(), fov_y, width, height);
}

RgbImage render_photo(const RayCaster& caster, const PinholeCamera& camera, std::uint64_t seed) {
  RgbImage img;
  img.width = camera.width;
  img.height = camera.height;
  img.pixels.assign(3 * static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height), 0);
  const std::size_t n = static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height);
  std::vector<CastRay> rays(n);
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      CastRay& r = rays[static_cast<std::size_t>(y) * static_cast<std::size_t>(img.width) + static_cast<std::size_t>(x)];
      r.origin = camera.position;
      r.direction = camera.ray_direction(x + 0.5, y + 0.5);
    }
  }
  std::vector<CastHit> hits;
  caster.intersect(rays, hits);
  const Eigen::Vector3d sun = Eigen::Vector3d(-0.45, -0.55, 0.7).normalized();
  const auto hash = [seed](std::uint64_t v) {
    v ^= seed * 0x9e3779b97f4a7c15ull;
    v = (v ^ (v >> 30)) * 0xbf58476d1ce4e5b9ull;
    v = (v ^ (v >> 27)) * 0x94d049bb133111ebull;
    return static_cast<double>((v ^ (v >> 31)) >> 11) / 9007199254740992.0;  // [0, 1)
  };
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1024), [&](const tbb::blocked_range<std::size_t>& range) {
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      const CastHit& h = hits[i];
      const Eigen::Vector3d& d = rays[i].direction;
      Eigen::Vector3d rgb;
      if (!h.hit()) {
        const double up = std::clamp(d.z(), 0.0, 1.0);  // sky: pale at the horizon, deeper above
        rgb = Eigen::Vector3d(200, 220, 240) * (1 - up) + Eigen::Vector3d(90, 140, 215) * up;
      } else {
        const Eigen::Vector3d p = rays[i].origin + d * h.t;
        CastRay shadow;
        shadow.origin = p + h.normal * 1e-3;
        shadow.direction = sun;
        const bool lit = !caster.occluded(shadow);
        const double diffuse = lit ? std::max(0.0, h.normal.dot(sun)) : 0.0;
        const double shade = 0.35 + 0.65 * diffuse;
        Eigen::Vector3d albedo;
        if (h.surface == Surface::Ground) {
          // Grass with a little texture from a hash of a 5 cm grid.
          const auto gx = static_cast<std::int64_t>(std::floor(p.x() / 0.05));
          const auto gy = static_cast<std::int64_t>(std::floor(p.y() / 0.05));
          const double v = hash(static_cast<std::uint64_t>(gx * 73856093) ^ static_cast<std::uint64_t>(gy * 19349663));
          albedo = Eigen::Vector3d(95, 120, 60) * (0.85 + 0.3 * v);
        } else if (h.surface == Surface::Leaves) {
          const double v = hash(h.triangle / 2 + 0x1eaf);
          albedo = Eigen::Vector3d(60, 115, 40) * (0.75 + 0.5 * v);
        } else {
          const double v = hash(h.triangle + 0xba4c);
          albedo = Eigen::Vector3d(105, 82, 62) * (0.9 + 0.2 * v);
        }
        rgb = albedo * shade;
      }
      for (int k = 0; k < 3; ++k) img.pixels[3 * i + static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(std::clamp(std::lround(rgb[k]), 0L, 255L));
    }
  });
  return img;
}

nlohmann::json write_tree_folder(const std::string& dir, const SynthTree& tree, const SensorSetup& sensors,
                                 std::uint64_t seed) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw IoError(dir, "cannot create the folder: " + ec.message());
  const auto at = [&dir](const std::string& name) { return (fs::path(dir) / name).string(); };

  const std::vector<Mesh> meshes = tree.meshes();
  write_skeleton(at("skeleton.json"), tree.skeleton);
  write_qsm(at("cylinders.csv"), tree.cylinders);
  write_tree_summary(tree_summary_path(at("cylinders.csv")), tree.summary);
  write_meshes(at("tree.glb"), meshes);

  const Aabb3d box = tree_bounds(meshes);
  RayCaster caster;
  caster.add_meshes(meshes, true);
  const std::vector<ScanView> views = ring_views(box, sensors.views, sensors.noise);
  double reach = 0.5 * std::hypot(box.sizes().x(), box.sizes().y());
  for (const auto& v : views) reach = std::max(reach, (v.position - box.center()).head<2>().norm());
  if (sensors.ground) caster.add_ground(0.0, reach + 2.0, box.center().x(), box.center().y());
  caster.commit();

  // Frame the scans a little below the root so the ground around the base is seen.
  Aabb3d frame = box;
  frame.extend(Eigen::Vector3d(box.min().x(), box.min().y(), box.min().z() - 0.3));
  PointCloud merged;
  nlohmann::json scans = nlohmann::json::array();
  for (std::size_t k = 0; k < views.size(); ++k) {
    const SimulatedScan s = simulate_scan(caster, views[k], frame, sensors.noise, sensors.columns, sensors.rows, seed, k);
    char name[32];
    std::snprintf(name, sizeof name, "scan_%02zu", k);
    write_point_cloud(at(std::string(name) + ".ply"), s.cloud);
    nlohmann::json j;
    j["file"] = std::string(name) + ".ply";
    j["sensor_position"] = vec(s.view.position);
    j["target"] = vec(s.view.target);
    j["noise"] = sensors.noise.name();
    j["fov_deg"] = {s.fov_x_deg, s.fov_y_deg};
    j["grid"] = {s.columns, s.rows};
    j["rays"] = s.rays;
    j["points"] = s.cloud.size();
    j["misses"] = s.misses;
    j["out_of_range"] = s.out_of_range;
    j["dropped"] = s.dropped;
    j["bark_points"] = s.bark_points;
    j["leaf_points"] = s.leaf_points;
    j["ground_points"] = s.ground_points;
    write_json(at(std::string(name) + ".json"), j);
    scans.push_back(j);
    merged.positions().insert(merged.positions().end(), s.cloud.positions().begin(), s.cloud.positions().end());
    merged.intensity().insert(merged.intensity().end(), s.cloud.intensity().begin(), s.cloud.intensity().end());
  }
  write_point_cloud(at("merged.ply"), merged);

  const PinholeCamera camera = front_camera(box, sensors.photo_width, sensors.photo_height);
  write_png(at("mask.png"), rasterize_silhouette(meshes, camera));
  write_png(at("photo.png"), render_photo(caster, camera, seed));
  nlohmann::json cam = camera.to_json();
  cam["frame"] = "metres, Z up, root at the origin; rotation rows = camera right, down, forward (OpenCV)";
  cam["images"] = {"mask.png", "photo.png"};
  write_json(at("camera.json"), cam);

  nlohmann::json truth;
  truth["species"] = tree.spec.species;
  truth["seed"] = tree.spec.seed;
  truth["leaves"] = tree.spec.leaves;
  truth["frame"] = "metres, Z up, root at the origin";
  truth["height_m"] = box.max().z() - std::min(0.0, box.min().z());
  truth["crown_volume_height_m"] = tree.height;
  truth["volume_m3"] = tree.summary.total_volume;
  truth["trunk_volume_m3"] = tree.summary.trunk_volume;
  truth["branch_volume_m3"] = tree.summary.branch_volume;
  truth["volume_by_order_m3"] = tree.summary.volume_by_order;
  truth["dbh_m"] = std::isfinite(tree.summary.dbh) ? nlohmann::json(tree.summary.dbh) : nlohmann::json(nullptr);
  truth["cylinders"] = tree.cylinders.size();
  truth["skeleton_nodes"] = tree.skeleton.size();
  truth["tips"] = tree.skeleton.tip_count();
  truth["max_branch_order"] = tree.summary.max_branch_order;
  truth["bark_area_m2"] = tree.bark.surface_area();
  truth["triangles"] = meshes.front().triangle_count();
  truth["scans"] = scans;
  truth["merged_points"] = merged.size();
  write_json(at("truth.json"), truth);
  return truth;
}

}  // namespace treerecon::synth

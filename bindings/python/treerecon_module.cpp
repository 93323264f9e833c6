// `import treerecon`: the one-call pipelines of pipeline.h for Python (issue #18). Inputs are
// numpy arrays (converted once, no other copy) or paths; outputs numpy arrays and dicts. The GIL
// is released during the work; InputError -> ValueError, IoError -> OSError, Cancelled ->
// treerecon.Cancelled.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <optional>
#include <string>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/qsm_io.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/pipeline.h"

namespace py = pybind11;
using namespace treerecon;

namespace {

// One tree from either pipeline: its meshes (LOD 0 first), skeleton, cylinders, summary, report.
struct PyTree {
  std::vector<Mesh> lods;
  Skeleton skeleton;
  CylinderModel cylinders;
  std::optional<TreeSummary> summary;
  nlohmann::json report;
  std::vector<std::string> warnings;
};

py::object json_to_py(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(j.dump());
}

py::array_t<float> vertices_of(const Mesh& m) {
  py::array_t<float> a({static_cast<py::ssize_t>(m.positions.size()), static_cast<py::ssize_t>(3)});
  auto v = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < m.positions.size(); ++i)
    for (int k = 0; k < 3; ++k) v(static_cast<py::ssize_t>(i), k) = m.positions[i][k];
  return a;
}

py::array_t<std::uint32_t> faces_of(const Mesh& m) {
  const auto n = static_cast<py::ssize_t>(m.indices.size() / 3);
  py::array_t<std::uint32_t> a({n, static_cast<py::ssize_t>(3)});
  std::copy(m.indices.begin(), m.indices.begin() + 3 * n, a.mutable_data());
  return a;
}

py::dict skeleton_of(const Skeleton& s) {
  const auto n = static_cast<py::ssize_t>(s.size());
  py::array_t<double> nodes({n, static_cast<py::ssize_t>(3)});
  py::array_t<std::int32_t> parents(n);
  py::array_t<double> radii(n);
  auto nv = nodes.mutable_unchecked<2>();
  auto pv = parents.mutable_unchecked<1>();
  auto rv = radii.mutable_unchecked<1>();
  for (py::ssize_t i = 0; i < n; ++i) {
    const auto& node = s.node(static_cast<int>(i));
    for (int k = 0; k < 3; ++k) nv(i, k) = node.position[k];
    pv(i) = node.parent;
    rv(i) = node.radius;
  }
  py::dict d;
  d["nodes"] = nodes;
  d["parents"] = parents;
  d["radii"] = radii;
  return d;
}

// TreeQSM's column names, as in the QSM CSV (io/qsm_io.h); indices as written there (1-based,
// 0 = none).
py::dict cylinders_of(const CylinderModel& model) {
  const auto& c = model.cylinders();
  const auto n = static_cast<py::ssize_t>(c.size());
  auto col = [&](auto f) {
    using T = decltype(f(c.front()));
    py::array_t<T> a(n);
    auto v = a.template mutable_unchecked<1>();
    for (py::ssize_t i = 0; i < n; ++i) v(i) = f(c[static_cast<std::size_t>(i)]);
    return a;
  };
  py::dict d;
  if (c.empty()) return d;
  d["radius"] = col([](const QsmCylinder& q) { return q.radius; });
  d["length"] = col([](const QsmCylinder& q) { return q.length; });
  d["start_x"] = col([](const QsmCylinder& q) { return q.start.x(); });
  d["start_y"] = col([](const QsmCylinder& q) { return q.start.y(); });
  d["start_z"] = col([](const QsmCylinder& q) { return q.start.z(); });
  d["axis_x"] = col([](const QsmCylinder& q) { return q.axis.x(); });
  d["axis_y"] = col([](const QsmCylinder& q) { return q.axis.y(); });
  d["axis_z"] = col([](const QsmCylinder& q) { return q.axis.z(); });
  d["parent"] = col([](const QsmCylinder& q) { return q.parent + 1; });
  d["extension"] = col([](const QsmCylinder& q) { return q.extension + 1; });
  d["branch"] = col([](const QsmCylinder& q) { return q.branch + 1; });
  d["branch_order"] = col([](const QsmCylinder& q) { return q.branch_order; });
  d["position_in_branch"] = col([](const QsmCylinder& q) { return q.position_in_branch + 1; });
  d["mad"] = col([](const QsmCylinder& q) { return q.mad; });
  d["SurfCov"] = col([](const QsmCylinder& q) { return q.surface_coverage; });
  d["added"] = col([](const QsmCylinder& q) { return static_cast<std::int32_t>(q.added); });
  d["UnmodRadius"] = col([](const QsmCylinder& q) { return q.unmodified_radius; });
  return d;
}

py::dict summary_of(const TreeSummary& s) {
  py::dict d;
  d["total_volume"] = s.total_volume;
  d["trunk_volume"] = s.trunk_volume;
  d["branch_volume"] = s.branch_volume;
  d["height"] = s.height;
  d["trunk_length"] = s.trunk_length;
  d["branch_length"] = s.branch_length;
  d["branch_count"] = s.branch_count;
  d["max_branch_order"] = s.max_branch_order;
  d["total_area"] = s.total_area;
  d["dbh"] = s.dbh;
  d["volume_by_order"] = s.volume_by_order;
  d["crown_base_height"] = s.crown_base_height;
  d["crown_projection_area_convex"] = s.crown_projection_area_convex;
  d["crown_projection_area_concave"] = s.crown_projection_area_concave;
  d["crown_diameter_mean"] = s.crown_diameter_mean;
  d["crown_volume"] = s.crown_volume;
  return d;
}

// A Progress whose listener calls a Python callable (with the GIL) and that is cancelled when the
// callable returns False or raises (the exception is re-raised after the call).
struct PyProgress {
  Progress progress{Progress::Output::None};
  py::object callback;
  std::shared_ptr<py::error_already_set> error;

  explicit PyProgress(py::object cb) : callback(std::move(cb)) {
    if (callback.is_none()) return;
    progress.set_listener([this](const std::string& step, std::size_t done, std::size_t total) {
      py::gil_scoped_acquire gil;
      if (error) return;
      try {
        py::object r = callback(step, done, total);
        if (r.is(py::bool_(false))) progress.cancel();
      } catch (py::error_already_set& e) {
        error = std::make_shared<py::error_already_set>(std::move(e));
        progress.cancel();
      }
    });
  }
  void rethrow() {
    if (error) throw *error;
  }
};

template <class F>
auto run_released(PyProgress& p, F&& work) {
  try {
    py::gil_scoped_release release;
    return work(p.progress);
  } catch (const Cancelled&) {
    p.rethrow();
    throw;
  }
}

PointCloud cloud_from_array(const py::array_t<double, py::array::c_style | py::array::forcecast>& a) {
  if (a.ndim() != 2 || a.shape(1) != 3)
    throw InputError("points", "expected an N x 3 array, got shape with " + std::to_string(a.ndim()) + " dimensions");
  const auto n = static_cast<std::size_t>(a.shape(0));
  const double* d = a.data();
  PointCloud c;
  if (n == 0) return c;
  c.reserve(n);
  // As the readers do: georeferenced coordinates get a rounded origin so float positions keep
  // their precision.
  constexpr double kOriginFrom = 1e4;
  const Eigen::Vector3d first(d[0], d[1], d[2]);
  if (first.allFinite() && first.cwiseAbs().maxCoeff() > kOriginFrom)
    c.set_origin(Eigen::Vector3d(std::round(first.x()), std::round(first.y()), std::round(first.z())));
  for (std::size_t i = 0; i < n; ++i) c.add_world(Eigen::Vector3d(d[3 * i], d[3 * i + 1], d[3 * i + 2]));
  c.validate("points");
  return c;
}

Mask mask_from_array(const py::array& arr) {
  // True (bool arrays) is tree, as white is.
  const py::object src = arr.dtype().is(py::dtype::of<bool>()) ? arr.attr("astype")("uint8").attr("__mul__")(255)
                                                               : py::object(arr);
  auto a = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(src);
  if (!a || a.ndim() != 2) throw InputError("mask", "expected an H x W array (white or True = tree)");
  Mask m(static_cast<int>(a.shape(1)), static_cast<int>(a.shape(0)));
  std::copy(a.data(), a.data() + m.pixels.size(), m.pixels.begin());
  return m;
}

PhotoOptions photo_options(double height, const std::string& species, const std::string& season, std::uint64_t seed,
                           bool lod, const std::string& model, double leaf_density, double leaf_size, bool measure) {
  PhotoOptions o;
  o.volume.height_m = height;
  o.grow.species = species;
  o.grow.season = parse_season(season);
  o.grow.seed = seed;
  o.grow.lod = lod;
  if (model != "silhouette" && model != "volume") throw InputError("model", "must be 'silhouette' or 'volume'");
  o.grow.model = model == "volume" ? TreeModel::Volume : TreeModel::Silhouette;
  o.grow.leaf_density = leaf_density;
  o.grow.leaf_size = leaf_size;
  o.grow.measure = measure;
  return o;
}

PyTree from_photo_tree(PhotoTree&& t, const Progress& p) {
  PyTree out;
  out.lods = std::move(t.lods);
  out.skeleton = std::move(t.tree.skeleton);
  out.cylinders = CylinderModel::from_skeleton(out.skeleton);
  out.summary = out.cylinders.summary();
  out.report = t.report.to_json();
  if (t.iou_mask) out.report["metrics"]["iou_mask"] = *t.iou_mask;
  out.warnings = p.warnings();
  return out;
}

}  // namespace

PYBIND11_MODULE(treerecon, m) {
  m.doc() = "treerecon: trees from photos and scans (pipeline.h). See docs/embedding.md.";
  m.attr("__version__") = TREERECON_VERSION;
  static py::exception<Cancelled> cancelled(m, "Cancelled");
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const IoError& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    } catch (const Cancelled& e) {
      cancelled(e.what());
    }
  });

  py::class_<PyTree>(m, "Tree", "A reconstructed tree: mesh (LOD 0), skeleton, cylinders, summary, report")
      .def_property_readonly("vertices", [](const PyTree& t) { return vertices_of(t.lods.front()); },
                             "V x 3 float32, metres")
      .def_property_readonly("faces", [](const PyTree& t) { return faces_of(t.lods.front()); }, "F x 3 uint32")
      .def_property_readonly("lod_count", [](const PyTree& t) { return t.lods.size(); })
      .def("lod", [](const PyTree& t, std::size_t i) {
        if (i >= t.lods.size()) throw py::index_error("no such level of detail");
        return py::make_tuple(vertices_of(t.lods[i]), faces_of(t.lods[i]));
      }, "(vertices, faces) of level of detail i")
      .def("parts", [](const PyTree& t, std::size_t i) {
        if (i >= t.lods.size()) throw py::index_error("no such level of detail");
        const Mesh& mesh = t.lods[i];
        py::list out;  // (material name, first face, face count), e.g. ("bark", 0, 5000)
        if (mesh.submeshes.empty()) {
          out.append(py::make_tuple(mesh.materials.empty() ? std::string() : mesh.materials.front().name, 0,
                                    mesh.indices.size() / 3));
        }
        for (const Submesh& s : mesh.submeshes) {
          const std::string name = s.material < mesh.materials.size() ? mesh.materials[s.material].name : std::string();
          out.append(py::make_tuple(name, s.first_index / 3, s.index_count / 3));
        }
        return out;
      }, "[(material, first face, face count)] of level of detail i")
      .def_property_readonly("skeleton", [](const PyTree& t) { return skeleton_of(t.skeleton); },
                             "dict: nodes (N x 3), parents (N, -1 for the root), radii (N)")
      .def_property_readonly("cylinders", [](const PyTree& t) { return cylinders_of(t.cylinders); },
                             "dict of numpy columns, TreeQSM's names (as in the QSM CSV)")
      .def_property_readonly("summary", [](const PyTree& t) { return t.summary ? py::object(summary_of(*t.summary)) : py::none(); })
      .def_property_readonly("report", [](const PyTree& t) { return json_to_py(t.report); })
      .def_property_readonly("warnings", [](const PyTree& t) { return t.warnings; })
      .def("save", [](const PyTree& t, const std::string& path) {
        py::gil_scoped_release release;
        if (t.lods.size() > 1) write_meshes(path, t.lods); else write_mesh(path, t.lods.front());
      }, py::arg("path"), "Writes the mesh (.glb, .obj, .ply; every LOD in .glb/.obj)")
      .def("save_cylinders", [](const PyTree& t, const std::string& path) {
        write_qsm(path, t.cylinders);
        if (t.summary) write_tree_summary(tree_summary_path(path), *t.summary);
      }, py::arg("path"), "Writes the cylinder table (.csv) and NAME_tree.csv beside it");

  m.def("read_point_cloud", [](const std::string& path) {
    PointCloud c;
    {
      py::gil_scoped_release release;
      c = read_point_cloud(path, ReadOptions{.drop_non_finite = true});
    }
    py::array_t<double> a({static_cast<py::ssize_t>(c.size()), static_cast<py::ssize_t>(3)});
    auto v = a.mutable_unchecked<2>();
    for (std::size_t i = 0; i < c.size(); ++i) {
      const Eigen::Vector3d w = c.world(i);
      for (int k = 0; k < 3; ++k) v(static_cast<py::ssize_t>(i), k) = w[k];
    }
    return a;
  }, py::arg("path"), "Reads .ply .xyz .txt .las .laz: N x 3 float64 world coordinates (non-finite points dropped)");

  m.def("write_mesh", [](const std::string& path, py::array_t<float, py::array::c_style | py::array::forcecast> vertices,
                         py::array_t<std::uint32_t, py::array::c_style | py::array::forcecast> faces) {
    if (vertices.ndim() != 2 || vertices.shape(1) != 3) throw InputError("vertices", "expected V x 3");
    if (faces.ndim() != 2 || faces.shape(1) != 3) throw InputError("faces", "expected F x 3");
    Mesh mesh;
    mesh.name = "mesh";
    const float* v = vertices.data();
    for (py::ssize_t i = 0; i < vertices.shape(0); ++i) mesh.positions.emplace_back(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
    mesh.indices.assign(faces.data(), faces.data() + faces.size());
    for (std::uint32_t i : mesh.indices)
      if (i >= mesh.positions.size()) throw InputError("faces", "index " + std::to_string(i) + " >= vertex count");
    py::gil_scoped_release release;
    write_mesh(path, mesh);
  }, py::arg("path"), py::arg("vertices"), py::arg("faces"), "Writes a triangle mesh (.glb .obj .ply)");

  m.def("tree_from_cloud", [](py::array_t<double, py::array::c_style | py::array::forcecast> points,
                              std::optional<std::string> units, const std::string& up, const std::string& method,
                              bool leaves, const std::string& season, std::uint64_t seed, int subdivide, int segments,
                              bool measure, py::object progress) {
    PointCloud cloud = cloud_from_array(points);  // the one conversion
    CloudOptions o;
    if (units) o.metres_per_unit = metres_per_unit(parse_length_unit(*units, "units"));
    o.up = parse_up_choice(up, "up");
    o.method = parse_skeleton_method(method, "method");
    o.leaves = leaves;
    o.season = parse_season(season);
    o.seed = seed;
    o.subdivide = subdivide;
    o.segments = segments;
    o.measure = measure;
    PyProgress p(progress);
    CloudTree t = run_released(p, [&](Progress& pr) { return tree_from_cloud(std::move(cloud), o, "points", pr); });
    PyTree out;
    out.lods.push_back(std::move(t.mesh));
    out.skeleton = std::move(t.skeleton);
    out.cylinders = std::move(t.cylinders);
    out.summary = t.summary;
    out.report = t.report.to_json();
    out.warnings = p.progress.warnings();
    return out;
  }, py::arg("points"), py::kw_only(), py::arg("units") = py::none(), py::arg("up") = "auto",
     py::arg("method") = "graph", py::arg("leaves") = true, py::arg("season") = "summer", py::arg("seed") = 1,
     py::arg("subdivide") = 0, py::arg("segments") = 16, py::arg("measure") = false, py::arg("progress") = py::none(),
     "A tree scan (N x 3, one tree) -> Tree; progress(step, done, total) returning False cancels");

  m.def("tree_from_photo", [](py::object input, double height, const std::string& species, const std::string& season,
                              std::uint64_t seed, bool lod, const std::string& model, double leaf_density,
                              double leaf_size, bool measure, py::object progress) {
    PhotoOptions o = photo_options(height, species, season, seed, lod, model, leaf_density, leaf_size, measure);
    PyProgress p(progress);
    if (py::isinstance<py::array>(input)) {
      const Mask mask = mask_from_array(input.cast<py::array>());
      return from_photo_tree(run_released(p, [&](Progress& pr) { return tree_from_mask(mask, o, "mask", pr); }),
                             p.progress);
    }
    const std::string path = py::str(input);
    return from_photo_tree(run_released(p, [&](Progress& pr) { return tree_from_photo(path, o, pr); }), p.progress);
  }, py::arg("input"), py::kw_only(), py::arg("height") = 10.0, py::arg("species") = "oak",
     py::arg("season") = "summer", py::arg("seed") = 1, py::arg("lod") = false, py::arg("model") = "silhouette",
     py::arg("leaf_density") = 1.0, py::arg("leaf_size") = 1.0, py::arg("measure") = false,
     py::arg("progress") = py::none(),
     "A photo or mask file (path), or a mask array (H x W, white/True = tree) -> Tree");

  m.def("tree_from_mask", [](py::array mask_array, double height, const std::string& species, const std::string& season,
                             std::uint64_t seed, bool lod, const std::string& model, double leaf_density,
                             double leaf_size, bool measure, py::object progress) {
    PhotoOptions o = photo_options(height, species, season, seed, lod, model, leaf_density, leaf_size, measure);
    const Mask mask = mask_from_array(mask_array);
    PyProgress p(progress);
    return from_photo_tree(run_released(p, [&](Progress& pr) { return tree_from_mask(mask, o, "mask", pr); }),
                           p.progress);
  }, py::arg("mask"), py::kw_only(), py::arg("height") = 10.0, py::arg("species") = "oak",
     py::arg("season") = "summer", py::arg("seed") = 1, py::arg("lod") = false, py::arg("model") = "silhouette",
     py::arg("leaf_density") = 1.0, py::arg("leaf_size") = 1.0, py::arg("measure") = false,
     py::arg("progress") = py::none(), "A silhouette array (H x W, white/True = tree) -> Tree");
}

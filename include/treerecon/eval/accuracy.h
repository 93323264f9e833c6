#pragma once
// Accuracy of a reconstruction against synthetic ground truth (a tree folder written by
// `treerecon synth`, docs/synth.md). The reconstruction is a mesh, a skeleton or a cylinder
// table (QSM); what can be measured depends on the kind:
//   radius error by radius class   skeleton, cylinders (truth axis samples matched to the
//                                  nearest reconstructed axis within the tolerance)
//   skeleton precision / recall    skeleton, cylinders (lengths within the tolerance)
//   volume, per-order volume, DBH  skeleton, cylinders (cylinder volumes, TreeQSM's DBH);
//                                  meshes: enclosed bark volume against the truth mesh's, DBH
//                                  from a circle fitted to the stem's section at 1.3 m
//   surface distances both ways    all (skeletons and cylinders are meshed as tubes)
//   silhouette IoU                 all (drawn with the truth's camera against mask.png)
// Frames: the truth is Z-up with the root at the origin; Y-up inputs (glTF, `treerecon image`
// output, skeletons marked "up": "y") are turned Z-up the way the glTF writer turns Z-up
// into Y-up, so the single-view pipeline's front view lands on the truth's front camera.
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "treerecon/core/cylinder_model.h"
#include "treerecon/core/mesh.h"
#include "treerecon/core/skeleton.h"
#include "treerecon/eval/camera.h"
#include "treerecon/eval/surface_distance.h"
#include "treerecon/image/image.h"

namespace treerecon {

struct GroundTruth {
  std::string dir;
  Skeleton skeleton;
  CylinderModel cylinders;
  TreeSummary summary;
  std::vector<Mesh> meshes;  // bark (+ leaves), Z-up
  std::optional<Mask> mask;
  std::optional<PinholeCamera> camera;
};

// Reads DIR/skeleton.json, DIR/cylinders.csv, DIR/tree.glb and, when present, DIR/mask.png
// with DIR/camera.json. Throws IoError when DIR or a required file is missing, InputError
// when one is malformed (naming the file).
GroundTruth load_ground_truth(const std::string& dir);

enum class ReconstructionKind { Mesh, Skeleton, Cylinders };
std::string to_string(ReconstructionKind kind);

struct Reconstruction {
  ReconstructionKind kind = ReconstructionKind::Mesh;
  std::string path;
  std::vector<Mesh> meshes;              // Z-up; for skeletons and cylinders, their tubes
  std::optional<Skeleton> skeleton;      // Z-up
  std::optional<CylinderModel> cylinders;
};

// By extension: .csv -> cylinder table, .json -> skeleton, .glb/.obj -> mesh, .ply -> mesh
// when it has faces, else a skeleton (vertices + edges). Throws InputError/IoError.
Reconstruction load_reconstruction(const std::string& path);
// Builds the derived parts (tubes, cylinders) of an in-memory reconstruction.
Reconstruction reconstruction_from_skeleton(Skeleton skeleton, const std::string& path = "skeleton");
Reconstruction reconstruction_from_cylinders(CylinderModel cylinders, const std::string& path = "cylinders");
Reconstruction reconstruction_from_meshes(std::vector<Mesh> meshes, const std::string& path = "mesh");

// Closed tubes for a cylinder table (one per cylinder, 12 sides).
Mesh mesh_cylinders(const CylinderModel& model);

struct AccuracyOptions {
  double tolerance = 0.05;   // m: skeleton match distance
  double min_radius = 0.01;  // m: truth axes thinner than this are left out of recall
  double step = 0.01;        // m: axis sampling step
  std::vector<double> radius_classes = {0.0, 0.01, 0.025, 0.05, 0.1};  // class lower bounds (m)
  SurfaceDistanceOptions surface;  // sample spacing, "invented surface" threshold
};

struct RadiusClassError {
  double r_min = 0, r_max = 0;   // truth radius class [r_min, r_max)
  std::size_t samples = 0;       // truth axis samples in the class
  std::size_t matched = 0;       // with a reconstructed axis within the tolerance
  double mean_abs = 0, median_abs = 0;   // |r_rec - r_true| (m)
  double mean_signed = 0;                // r_rec - r_true (m): bias
  double mean_rel = 0, median_rel = 0;   // |r_rec - r_true| / r_true
  double mean_signed_rel = 0;            // (r_rec - r_true) / r_true
};

struct AccuracyResult {
  ReconstructionKind kind = ReconstructionKind::Mesh;
  std::vector<RadiusClassError> radius;  // empty for meshes
  std::optional<double> precision, recall;
  double truth_volume = 0, volume = 0;   // m^3
  std::string volume_method;             // "cylinders" or "mesh"
  std::vector<double> truth_volume_by_order, volume_by_order;
  std::optional<double> truth_dbh, dbh;  // m
  SurfaceDistances surface;              // points = reconstruction samples -> truth surface;
                                         // surface = truth surface -> reconstruction samples
  double missed_share = 0;    // share of the truth's bark area farther than the threshold from the reconstruction
  double invented_share = 0;  // share of the reconstruction's area farther than it from the truth
  double far_threshold = 0;   // m
  std::optional<double> iou;

  double volume_error() const { return volume - truth_volume; }
  double volume_rel_error() const { return truth_volume > 0 ? volume_error() / truth_volume : 0.0; }
  nlohmann::json to_json() const;
};

AccuracyResult evaluate(const Reconstruction& reconstruction, const GroundTruth& truth,
                        const AccuracyOptions& options = {});

// Enclosed volume of the non-leaf submeshes (divergence theorem; exact for closed meshes).
double mesh_enclosed_volume(const std::vector<Mesh>& meshes);
// Diameter of a circle fitted (Kasa least squares) to one loop of the section of the non-leaf
// surface by the plane through `point` with `normal`: of the closed loops within `search` m of
// the point, the one whose centroid is nearest. nullopt when no loop of 6+ points is found.
std::optional<double> mesh_section_diameter(const std::vector<Mesh>& meshes, const Eigen::Vector3d& point,
                                            const Eigen::Vector3d& normal, double search);

}  // namespace treerecon

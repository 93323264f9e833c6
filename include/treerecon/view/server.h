#pragma once
// `treerecon view`: a local web viewer, skeleton editor and mask tool served over HTTP
// (docs/view.md). The mask tool's requests (/api/mask/*) compute silhouette masks of a photo
// (automatic, GrabCut from a box, refinement with strokes) and save them as <stem>_mask.png.
//
// Security model: the server listens on 127.0.0.1 only. Requests name files by their plain
// file name (no folder part), and only the files given on the command line or written by the
// server (outputs of runs and saves, uploads) can be named; a name with '/', '\', "..", NUL or
// a control character is refused with 400, an unknown name with 404. Nothing else on disk is
// reachable. Request bodies are limited (413 above the limit); requests whose Host is not the
// loopback address or whose Origin is another site get 403 (DNS rebinding, cross-site POSTs).
// Malformed requests get a 4xx with {"error": "..."}; handler failures never end the process.
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "treerecon/core/point_cloud.h"
#include "treerecon/core/progress.h"
#include "treerecon/core/report.h"
#include "treerecon/image/image.h"
#include "treerecon/sdf/volume.h"
#include "treerecon/skeleton/edit.h"

namespace treerecon {

enum class ViewFileKind : std::uint8_t { Cloud, Skeleton, Mesh, Volume, Image, Table, EditScript };
std::string to_string(ViewFileKind kind);
// By extension (and for .json by content: a volume, an edit script or a skeleton; for .csv a
// header line that is not x,y,z... makes a table). Throws InputError for anything else.
ViewFileKind view_file_kind(const std::string& path);

struct ViewFile {
  std::string name;  // the request name: the file name, made unique ("tree.json", "tree~2.json")
  std::string path;  // on disk
  ViewFileKind kind = ViewFileKind::Cloud;
  bool written = false;  // written by this server (run outputs, saves, uploads)
};

// "" when `name` is an acceptable request name (a plain file name, at most 255 bytes), else
// why not ("contains '/'", "is '..'", ...).
std::string request_name_problem(const std::string& name);

struct ViewGrowRequest {
  std::string species = "oak";
  std::string season = "summer";
  std::uint64_t seed = 1;
};
// Grows a tree in `volume` and writes it to `output` (.glb), in place of the library's
// tree_from_volume (pipeline.h), which the server calls when none is set (tests pass a light
// stand-in); `mask` is the silhouette when the volume was built from a photo or mask.
using ViewGrowFunction = std::function<void(const Volume& volume, const std::optional<Mask>& mask,
                                            const std::string& source, const ViewGrowRequest& request,
                                            const std::string& output, Progress& progress, Report& report)>;

struct ViewServerOptions {
  int port = 0;                                 // 0: any free port
  std::string output_dir = ".";                 // run outputs, saves and uploads go here
  std::size_t max_upload_bytes = 64u << 20;     // request bodies above this get 413
  std::size_t max_request_points = 20'000'000;  // clouds above this are refused (memory)
  bool grow = true;                             // false: grow requests get 501
  ViewGrowFunction grow_function;               // unset: tree_from_volume (pipeline.h)
  bool quiet = false;                           // no request log on stderr
};

// The compact cloud the page draws (little endian): magic "TRVC", u32 version 1, u32 point
// count n, u32 flags (1: colours follow, 2: the cloud is Y-up), f64 origin[3], f32 bounds
// min[3] max[3] (relative to the origin), then f32 positions[3n] relative to the origin, then
// (flag 1) u8 rgb[3n]. Points are in a seeded random order, so every prefix is a uniform
// subsample: the page draws a prefix while the camera moves (level of detail). `order[i]` is
// the input index of output point i.
std::vector<std::uint8_t> encode_view_cloud(const PointCloud& cloud, std::uint64_t seed,
                                            std::vector<std::uint32_t>* order = nullptr);

// The draft as the page edits it: {"root": id, "up": "z"|"y", "nodes": [{"id", "p": [x,y,z],
// "r", "parent"}]} with live nodes only; ids are the stable draft ids the edit script uses.
nlohmann::json draft_to_json(const SkeletonDraft& draft);

class ViewServer {
 public:
  // Registers `files` (throws InputError for a missing file or an unsupported kind).
  ViewServer(const std::vector<std::string>& files, ViewServerOptions options);
  ~ViewServer();
  ViewServer(const ViewServer&) = delete;
  ViewServer& operator=(const ViewServer&) = delete;

  // Binds 127.0.0.1:port and returns the port; throws IoError when it cannot.
  int bind();
  // Serves until stop() (call bind() first).
  void run();
  // Thread-safe; waits for a running job to finish its current step.
  void stop();
  std::string url() const;
  std::vector<ViewFile> files() const;
  // The first photo given on the command line (not a mask), which the page opens in the mask
  // tool; "" when there is none.
  std::string mask_photo() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace treerecon

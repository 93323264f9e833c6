#include "treerecon/view/server.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include <httplib.h>

#include "treerecon/cloud/clean.h"
#include "treerecon/core/error.h"
#include "treerecon/core/png.h"
#include "treerecon/core/file.h"
#include "treerecon/core/random.h"
#include "treerecon/eval/surface_distance.h"
#include "treerecon/image/grabcut.h"
#include "treerecon/image/mask.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/pipeline.h"
#include "treerecon/sdf/glsl.h"
#include "treerecon/skeleton/skeletonize.h"
#include "view/assets.h"

namespace fs = std::filesystem;

namespace treerecon {

std::string to_string(ViewFileKind kind) {
  switch (kind) {
    case ViewFileKind::Cloud: return "cloud";
    case ViewFileKind::Skeleton: return "skeleton";
    case ViewFileKind::Mesh: return "mesh";
    case ViewFileKind::Volume: return "volume";
    case ViewFileKind::Image: return "image";
    case ViewFileKind::Table: return "table";
    case ViewFileKind::EditScript: return "edits";
  }
  return "unknown";
}

namespace {

bool is_cloud_extension(const std::string& ext) {
  return ext == "ply" || ext == "xyz" || ext == "txt" || ext == "asc" || ext == "las" || ext == "csv";
}

// A .csv is a table (QSM cylinders, residuals) unless its first line is numbers or starts with x.
bool csv_is_table(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) return false;
  std::string first = line.substr(0, line.find_first_of(",; \t"));
  for (char& c : first) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (first.empty() || first == "x" || first == "//x" || first == "#x") return false;
  char* end = nullptr;
  std::strtod(first.c_str(), &end);
  return end == first.c_str();  // not a number: a header
}

ViewFileKind json_kind(const std::string& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) throw IoError(path, "cannot read: " + ec.message());
  if (size > (8u << 20)) return ViewFileKind::Skeleton;  // volumes and edit scripts are small
  const auto bytes = read_file_bytes(path);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(bytes.begin(), bytes.end());
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
  if (j.is_object() && j.contains("primitives")) return ViewFileKind::Volume;
  if (j.is_object() && j.contains("edits")) return ViewFileKind::EditScript;
  if (j.is_object() && j.contains("nodes")) return ViewFileKind::Skeleton;
  throw InputError(path, "a JSON file the viewer does not know (expected a skeleton, VOLUME.json or an edit script)");
}

}  // namespace

ViewFileKind view_file_kind(const std::string& path) {
  const std::string ext = file_extension(path);
  if (ext == "json") return json_kind(path);
  if (ext == "glb" || ext == "obj") return ViewFileKind::Mesh;
  if (ext == "png" || ext == "jpg" || ext == "jpeg") return ViewFileKind::Image;
  if (ext == "csv" && csv_is_table(path)) return ViewFileKind::Table;
  if (ext == "ply") {
    // A PLY with faces is a mesh, one with an edge element a skeleton, else a cloud.
    std::ifstream in(path, std::ios::binary);
    std::string line;
    for (int i = 0; i < 200 && std::getline(in, line); ++i) {
      if (line.rfind("element face", 0) == 0) {
        std::istringstream s(line.substr(12));
        std::size_t n = 0;
        if (s >> n && n > 0) return ViewFileKind::Mesh;
      }
      if (line.rfind("element edge", 0) == 0) return ViewFileKind::Skeleton;
      if (line.rfind("end_header", 0) == 0) break;
    }
    return ViewFileKind::Cloud;
  }
  if (is_cloud_extension(ext)) return ViewFileKind::Cloud;
  throw InputError(path, "the viewer does not open '." + ext +
                             "' files (clouds .ply .xyz .txt .asc .csv .las .laz, skeletons .json .ply, meshes .glb .obj .ply, "
                             "VOLUME.json, photos and masks .jpg .png, tables .csv, edit scripts .json)");
}

std::string request_name_problem(const std::string& name) {
  if (name.empty()) return "is empty";
  if (name.size() > 255) return "is longer than 255 bytes";
  if (name == "." || name == "..") return "is '" + name + "'";
  for (const char c : name) {
    if (c == '/') return "contains '/' (request names are plain file names)";
    if (c == '\\') return "contains '\\' (request names are plain file names)";
    if (c == '\0') return "contains a NUL byte";
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) return "contains a control character";
  }
  if (name.find("..") != std::string::npos) return "contains '..'";
  return "";
}

std::vector<std::uint8_t> encode_view_cloud(const PointCloud& cloud, std::uint64_t seed, std::vector<std::uint32_t>* order) {
  const std::size_t n = cloud.size();
  if (n > 0xffffffffu) throw InputError("cloud", "more than 2^32 points");
  std::vector<std::uint32_t> perm(n);
  for (std::size_t i = 0; i < n; ++i) perm[i] = static_cast<std::uint32_t>(i);
  // Fisher-Yates with the portable Rng, so the order (and every prefix subsample) is reproducible.
  Rng rng(seed);
  for (std::size_t i = n; i > 1; --i) std::swap(perm[i - 1], perm[rng.below(i)]);
  const bool colors = cloud.has_colors();
  const std::size_t header = 64;
  std::vector<std::uint8_t> out(header + 12 * n + (colors ? 3 * n : 0), 0);
  auto put = [&out](std::size_t at, const void* p, std::size_t bytes) { std::memcpy(out.data() + at, p, bytes); };
  const std::uint32_t version = 1, count = static_cast<std::uint32_t>(n);
  const std::uint32_t flags = (colors ? 1u : 0u) | (cloud.up() == UpAxis::Y ? 2u : 0u);
  put(0, "TRVC", 4);
  put(4, &version, 4);
  put(8, &count, 4);
  put(12, &flags, 4);
  put(16, cloud.origin().data(), 24);
  Aabb3f b = cloud.bounds();
  if (b.isEmpty()) b = Aabb3f(Eigen::Vector3f::Zero(), Eigen::Vector3f::Zero());
  put(40, b.min().data(), 12);
  put(52, b.max().data(), 12);
  const auto& pos = cloud.positions();
  float* p = reinterpret_cast<float*>(out.data() + header);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& q = pos[perm[i]];
    p[3 * i] = q.x();
    p[3 * i + 1] = q.y();
    p[3 * i + 2] = q.z();
  }
  if (colors) {
    std::uint8_t* c = out.data() + header + 12 * n;
    for (std::size_t i = 0; i < n; ++i) std::memcpy(c + 3 * i, cloud.colors()[perm[i]].data(), 3);
  }
  if (order) *order = std::move(perm);
  return out;
}

nlohmann::json draft_to_json(const SkeletonDraft& d) {
  nlohmann::json nodes = nlohmann::json::array();
  for (std::size_t i = 0; i < d.nodes.size(); ++i) {
    const auto& n = d.nodes[i];
    if (!n.alive) continue;
    nodes.push_back({{"id", i}, {"p", {n.position.x(), n.position.y(), n.position.z()}}, {"r", n.radius}, {"parent", n.parent}});
  }
  return {{"root", d.root}, {"up", d.up == UpAxis::Y ? "y" : "z"}, {"next_id", d.nodes.size()}, {"nodes", std::move(nodes)}};
}

// ---------------------------------------------------------------------------------------------

namespace {

// A request failure with its HTTP status; the message goes back as {"error": ...}.
struct HttpError {
  int status;
  std::string message;
};

// Not "application/json": cpp-httplib would compress it on the fly with brotli, which costs far
// more than sending the bytes over the loopback (seconds for a few MB).
constexpr const char* kJsonMime = "application/x-treerecon-json";

std::string mime_of(const std::string& path) {
  const std::string ext = file_extension(path);
  if (ext == "png") return "image/png";
  if (ext == "jpg" || ext == "jpeg") return "image/jpeg";
  if (ext == "glb") return "model/gltf-binary";
  if (ext == "json") return kJsonMime;
  if (ext == "csv" || ext == "xyz" || ext == "txt" || ext == "asc") return "application/octet-stream";
  return "application/octet-stream";
}

std::string stem_of(const std::string& name) { return fs::path(name).stem().string(); }

struct CloudEntry {
  PointCloud cloud;
  std::vector<std::uint8_t> encoded;
  std::vector<std::uint32_t> order;
};

struct Job {
  int id = 0;
  std::string task;
  std::string state = "running";  // running, done, failed, cancelled
  std::string step;
  std::vector<std::string> warnings;  // the library's warnings, as the CLI prints them
  std::size_t done = 0, total = 0;
  std::string error;
  std::vector<std::string> outputs;
  nlohmann::json report;
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
  double seconds = 0;
};

}  // namespace

struct ViewServer::Impl {
  ViewServerOptions options;
  httplib::Server http;
  int port = 0;
  fs::path cache_dir;

  mutable std::mutex files_mutex;
  std::vector<ViewFile> files;

  std::mutex cache_mutex;
  std::mutex cloud_load_mutex;
  std::thread preload_thread;
  std::atomic<bool> stopping{false};
  std::map<std::string, std::shared_ptr<CloudEntry>> clouds;
  std::map<std::string, std::shared_ptr<Skeleton>> skeletons;
  std::map<std::string, std::string> converted_meshes;  // name -> .glb in cache_dir
  std::map<std::string, std::shared_ptr<std::vector<float>>> errors;  // "cloud|mesh"

  // The mask tool: decoded photos (at most two, by name), one mask computation at a time (GrabCut
  // holds the photo, its working copy and several masks: bounded memory on a small machine).
  std::map<std::string, std::shared_ptr<const RgbImage>> photos;
  std::mutex mask_mutex;
  std::string mask_photo;  // the first photo given on the command line: the page opens the mask tool with it

  std::mutex job_mutex;
  std::map<int, Job> jobs;
  int next_job = 1;
  bool job_running = false;
  std::shared_ptr<Progress> job_progress;  // the running job's, for /api/job/cancel
  std::thread job_thread;

  // Registers a file under a unique name; returns the name.
  std::string add_file(const std::string& path, bool written, std::optional<ViewFileKind> kind = std::nullopt) {
    const ViewFileKind k = kind ? *kind : view_file_kind(path);
    std::lock_guard lock(files_mutex);
    for (const auto& f : files) {
      std::error_code ec;
      if (fs::equivalent(f.path, path, ec)) return f.name;
    }
    const fs::path p(path);
    std::string name = p.filename().string();
    if (!request_name_problem(name).empty()) throw InputError(path, "file name " + request_name_problem(name));
    auto taken = [&](const std::string& n) {
      return std::any_of(files.begin(), files.end(), [&](const ViewFile& f) { return f.name == n; });
    };
    for (int i = 2; taken(name); ++i) name = p.stem().string() + "~" + std::to_string(i) + p.extension().string();
    files.push_back({name, path, k, written});
    return name;
  }

  ViewFile lookup(const std::string& name) const {
    const std::string problem = request_name_problem(name);
    if (!problem.empty()) throw HttpError{400, "file name " + problem};
    std::lock_guard lock(files_mutex);
    for (const auto& f : files)
      if (f.name == name) return f;
    throw HttpError{404, "no file named '" + name + "' is open in this viewer"};
  }

  ViewFile lookup(const std::string& name, ViewFileKind kind) const {
    ViewFile f = lookup(name);
    if (f.kind != kind) throw HttpError{400, "'" + name + "' is a " + to_string(f.kind) + ", not a " + to_string(kind)};
    return f;
  }

  // An output path in output_dir for a name chosen by the page.
  std::string output_path(const std::string& name, const std::vector<std::string>& extensions) {
    const std::string problem = request_name_problem(name);
    if (!problem.empty()) throw HttpError{400, "output name " + problem};
    if (name[0] == '.') throw HttpError{400, "output name starts with '.'"};
    const std::string ext = file_extension(name);
    if (std::find(extensions.begin(), extensions.end(), ext) == extensions.end()) {
      std::string list;
      for (const auto& e : extensions) list += (list.empty() ? "." : ", .") + e;
      throw HttpError{400, "output name '" + name + "' must end in " + list};
    }
    const fs::path p = fs::path(options.output_dir) / name;
    std::error_code ec;
    if (fs::exists(p, ec)) {
      // Never overwrite a file this server did not write.
      std::lock_guard lock(files_mutex);
      const bool ours = std::any_of(files.begin(), files.end(), [&](const ViewFile& f) {
        std::error_code e2;
        return f.written && fs::equivalent(f.path, p, e2);
      });
      if (!ours) throw HttpError{409, "'" + name + "' already exists in the output folder and was not written by this viewer"};
    }
    return p.string();
  }

  std::shared_ptr<CloudEntry> cloud(const std::string& name) {
    const ViewFile f = lookup(name, ViewFileKind::Cloud);
    // One cloud read at a time, so the preload and a page request never read the same file twice.
    std::lock_guard load(cloud_load_mutex);
    {
      std::lock_guard lock(cache_mutex);
      auto it = clouds.find(name);
      if (it != clouds.end()) return it->second;
    }
    auto e = std::make_shared<CloudEntry>();
    ReadStats stats;
    e->cloud = read_point_cloud(f.path, ReadOptions{.drop_non_finite = true}, &stats);
    if (e->cloud.size() > options.max_request_points)
      throw HttpError{413, name + " has " + std::to_string(e->cloud.size()) + " points; the viewer's limit is " +
                               std::to_string(options.max_request_points)};
    e->encoded = encode_view_cloud(e->cloud, 1, &e->order);
    std::lock_guard lock(cache_mutex);
    return clouds.emplace(name, e).first->second;
  }

  std::shared_ptr<Skeleton> skeleton(const std::string& name) {
    const ViewFile f = lookup(name, ViewFileKind::Skeleton);
    {
      std::lock_guard lock(cache_mutex);
      auto it = skeletons.find(name);
      if (it != skeletons.end()) return it->second;
    }
    auto s = std::make_shared<Skeleton>(read_skeleton(f.path));
    std::lock_guard lock(cache_mutex);
    return skeletons.emplace(name, s).first->second;
  }

  std::string mesh_glb(const std::string& name) {
    const ViewFile f = lookup(name, ViewFileKind::Mesh);
    if (file_extension(f.path) == "glb") return f.path;
    std::lock_guard lock(cache_mutex);
    auto it = converted_meshes.find(name);
    if (it != converted_meshes.end()) return it->second;
    const std::vector<Mesh> meshes = read_meshes(f.path);
    const std::string out = (cache_dir / (std::to_string(converted_meshes.size()) + ".glb")).string();
    write_meshes(out, meshes);
    converted_meshes[name] = out;
    return out;
  }

  std::shared_ptr<std::vector<float>> cloud_error(const std::string& cloud_name, const std::string& mesh_name) {
    const std::string key = cloud_name + "|" + mesh_name;
    {
      std::lock_guard lock(cache_mutex);
      auto it = errors.find(key);
      if (it != errors.end()) return it->second;
    }
    auto c = cloud(cloud_name);
    const ViewFile m = lookup(mesh_name, ViewFileKind::Mesh);
    const std::vector<Mesh> meshes = read_meshes(m.path);
    SurfaceDistanceOptions o;
    o.sample_spacing = 0.01;
    const std::vector<float> d = point_to_surface_distances(meshes, c->cloud, o);
    auto out = std::make_shared<std::vector<float>>(d.size());
    for (std::size_t i = 0; i < d.size(); ++i) (*out)[i] = d[c->order[i]];
    std::lock_guard lock(cache_mutex);
    return errors.emplace(key, out).first->second;
  }

  // A photo for the mask tool, decoded once (at most two are cached by name).
  std::shared_ptr<const RgbImage> photo(const std::string& name);
  // The mask sent as body[key] (base64 PNG), the photo's size; empty when absent or null.
  Mask request_mask(const nlohmann::json& body, const char* key, const RgbImage& photo);
  void mask_routes(const std::function<httplib::Server::Handler(httplib::Server::Handler)>& wrap);

  nlohmann::json file_list() const {
    nlohmann::json arr = nlohmann::json::array();
    std::lock_guard lock(files_mutex);
    for (const auto& f : files) {
      std::error_code ec;
      const auto size = fs::file_size(f.path, ec);
      arr.push_back({{"name", f.name}, {"kind", to_string(f.kind)}, {"written", f.written}, {"bytes", ec ? 0 : size}});
    }
    return arr;
  }

  // --- jobs ---

  int start_job(const std::string& task, std::function<std::vector<std::string>(Progress&, Report&)> work) {
    std::lock_guard lock(job_mutex);
    if (job_running) throw HttpError{409, "another run is in progress; wait for it to finish"};
    if (job_thread.joinable()) job_thread.join();
    const int id = next_job++;
    Job j;
    j.id = id;
    j.task = task;
    jobs[id] = j;
    job_running = true;
    job_progress = std::make_shared<Progress>(Progress::Output::None);
    job_thread = std::thread([this, id, task, work = std::move(work), shared = job_progress] {
      Progress& progress = *shared;
      progress.set_listener([this, id](const std::string& step, std::size_t done, std::size_t total) {
        std::lock_guard l(job_mutex);
        Job& job = jobs[id];
        job.step = step;
        job.done = done;
        job.total = total;
      });
      progress.set_warning_listener([this, id](const std::string& warning) {
        std::lock_guard l(job_mutex);
        jobs[id].warnings.push_back(warning);
      });
      Report report;
      report.set_command(task);
      std::vector<std::string> outputs;
      std::string error;
      bool cancelled = false;
      try {
        outputs = work(progress, report);
      } catch (const Cancelled& e) {
        cancelled = true;
        error = e.what();
      } catch (const HttpError& e) {
        error = e.message;
      } catch (const std::exception& e) {
        error = e.what();
      }
      std::lock_guard l(job_mutex);
      Job& job = jobs[id];
      job.state = cancelled ? "cancelled" : error.empty() ? "done" : "failed";
      job.error = error;
      job.outputs = outputs;
      job.report = report.to_json();
      job.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - job.start).count();
      job_running = false;
      job_progress.reset();
      if (!options.quiet) {
        std::fprintf(stderr, "view: %s %s%s\n", task.c_str(), error.empty() ? "done" : "failed: ", error.c_str());
      }
    });
    return id;
  }

  nlohmann::json job_json(int id) {
    std::lock_guard lock(job_mutex);
    auto it = jobs.find(id);
    if (it == jobs.end()) throw HttpError{404, "no run with id " + std::to_string(id)};
    const Job& j = it->second;
    const double secs =
        j.state == "running" ? std::chrono::duration<double>(std::chrono::steady_clock::now() - j.start).count() : j.seconds;
    return {{"id", j.id},         {"task", j.task},       {"state", j.state},     {"step", j.step},
            {"done", j.done},     {"total", j.total},     {"error", j.error},     {"outputs", j.outputs},
            {"report", j.report}, {"seconds", secs},      {"warnings", j.warnings}};
  }

  // Asks the running job to stop at its next progress step; a no-op when it has ended.
  nlohmann::json cancel_job(int id) {
    std::lock_guard lock(job_mutex);
    auto it = jobs.find(id);
    if (it == jobs.end()) throw HttpError{404, "no run with id " + std::to_string(id)};
    const bool running = it->second.state == "running" && job_running && job_progress;
    if (running) job_progress->cancel();
    return {{"id", id}, {"cancelling", running}};
  }

  int run_task(const nlohmann::json& body);
  void routes();
};

namespace {

const nlohmann::json& need(const nlohmann::json& body, const char* key) {
  if (!body.contains(key)) throw HttpError{400, std::string("missing \"") + key + "\""};
  return body[key];
}
std::string need_string(const nlohmann::json& body, const char* key) {
  const auto& v = need(body, key);
  if (!v.is_string()) throw HttpError{400, std::string("\"") + key + "\" must be a string"};
  return v.get<std::string>();
}
double opt_number(const nlohmann::json& body, const char* key, double fallback, double lo, double hi) {
  if (!body.contains(key) || body[key].is_null()) return fallback;
  if (!body[key].is_number()) throw HttpError{400, std::string("\"") + key + "\" must be a number"};
  const double v = body[key].get<double>();
  if (!std::isfinite(v) || v < lo || v > hi)
    throw HttpError{400, std::string("\"") + key + "\" must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]"};
  return v;
}
std::optional<double> maybe_number(const nlohmann::json& body, const char* key, double lo, double hi) {
  if (!body.contains(key) || body[key].is_null()) return std::nullopt;
  return opt_number(body, key, 0, lo, hi);
}

nlohmann::json parse_body(const httplib::Request& req) {
  try {
    return nlohmann::json::parse(req.body);
  } catch (const nlohmann::json::exception& e) {
    throw HttpError{400, std::string("the request body is not valid JSON: ") + e.what()};
  }
}

std::string query(const httplib::Request& req, const char* key) {
  if (!req.has_param(key)) throw HttpError{400, std::string("missing query parameter '") + key + "'"};
  return req.get_param_value(key);
}

void send_json(httplib::Response& res, const nlohmann::json& j) {
  res.set_content(j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), kJsonMime);
}

void send_file(httplib::Response& res, const std::string& path, const std::string& mime) {
  const auto bytes = read_file_bytes(path);
  res.set_content(reinterpret_cast<const char*>(bytes.data()), bytes.size(), mime.c_str());
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// The mask tool (docs/view.md, "Mask tool").

namespace {

// Photos above this many pixels are refused: the tool holds the photo (3 bytes a pixel), several
// masks and their PNGs at full size.
constexpr std::size_t kMaxMaskToolPixels = 50'000'000;
constexpr std::size_t kPhotoCacheSize = 2;  // decoded photos kept (at most ~300 MB at the pixel limit)
// Strokes: at most this many points in one request, brush radius in pixels within these limits,
// and at most this many pixel tests when drawing them (about half a second).
constexpr std::size_t kMaxStrokePoints = 50'000;
constexpr double kMinBrushRadius = 0.5, kMaxBrushRadius = 1000;
constexpr double kMaxStrokeWork = 5e8;
// GrabCut's working copy (longer side, px) a request may ask for: coarser is faster, finer
// follows thin branches; the default is GrabCutOptions::work_size.
constexpr double kMinWorkSize = 160, kMaxWorkSize = 1600;
constexpr double kMaxCoordinate = 1e6;  // px: box and stroke coordinates beyond this are malformed

constexpr char kBase64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

std::string base64_encode(const std::vector<std::uint8_t>& in) {
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < in.size(); i += 3) {
    const std::uint32_t a = in[i], b = i + 1 < in.size() ? in[i + 1] : 0, c = i + 2 < in.size() ? in[i + 2] : 0;
    const std::uint32_t v = (a << 16) | (b << 8) | c;
    out += kBase64[(v >> 18) & 63];
    out += kBase64[(v >> 12) & 63];
    out += i + 1 < in.size() ? kBase64[(v >> 6) & 63] : '=';
    out += i + 2 < in.size() ? kBase64[v & 63] : '=';
  }
  return out;
}

// Accepts plain base64 or a data URL ("data:image/png;base64,..."); whitespace is skipped.
std::vector<std::uint8_t> base64_decode(std::string_view text, const std::string& what) {
  if (text.rfind("data:", 0) == 0) {
    const auto comma = text.find(',');
    if (comma == std::string_view::npos) throw HttpError{400, what + " is a data URL without data"};
    text.remove_prefix(comma + 1);
  }
  std::vector<std::uint8_t> out;
  out.reserve(text.size() / 4 * 3);
  std::uint32_t acc = 0;
  int bits = 0;
  bool padding = false;
  for (const char ch : text) {
    if (ch == ' ' || ch == '\n' || ch == '\r' || ch == '\t') continue;
    if (ch == '=') {
      padding = true;
      continue;
    }
    const char* at = std::strchr(kBase64, ch);
    if (padding || ch == '\0' || !at) throw HttpError{400, what + " is not base64"};
    acc = (acc << 6) | static_cast<std::uint32_t>(at - kBase64);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<std::uint8_t>((acc >> bits) & 0xff));
    }
  }
  return out;
}

std::uint32_t big_endian(const std::uint8_t* p, int bytes) {
  std::uint32_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  return v;
}

bool is_png(const std::vector<std::uint8_t>& b) {
  static const std::uint8_t sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  return b.size() >= 24 && std::memcmp(b.data(), sig, 8) == 0 && std::memcmp(b.data() + 12, "IHDR", 4) == 0;
}

// Width and height from a PNG's IHDR or a JPEG's frame header, read before decoding so a small
// file that decodes to gigabytes is refused; nullopt when the header is not found.
std::optional<std::pair<std::uint32_t, std::uint32_t>> image_size(const std::vector<std::uint8_t>& b) {
  if (is_png(b)) return std::pair{big_endian(b.data() + 16, 4), big_endian(b.data() + 20, 4)};
  if (b.size() < 4 || b[0] != 0xff || b[1] != 0xd8) return std::nullopt;
  for (std::size_t i = 2; i + 9 < b.size();) {
    if (b[i] != 0xff) return std::nullopt;
    const std::uint8_t marker = b[i + 1];
    if (marker == 0xff) {  // fill byte
      ++i;
      continue;
    }
    if (marker == 0xd8 || marker == 0x01 || (marker >= 0xd0 && marker <= 0xd7)) {  // no length
      i += 2;
      continue;
    }
    const std::uint32_t length = big_endian(b.data() + i + 2, 2);
    const bool frame = marker >= 0xc0 && marker <= 0xcf && marker != 0xc4 && marker != 0xc8 && marker != 0xcc;
    if (frame) return std::pair{big_endian(b.data() + i + 7, 2), big_endian(b.data() + i + 5, 2)};
    if (length < 2) return std::nullopt;
    i += 2 + length;
  }
  return std::nullopt;
}

// Refuses an image too large for the mask tool, from its header.
void check_mask_tool_size(const std::string& name, const std::vector<std::uint8_t>& bytes) {
  const auto size = image_size(bytes);
  if (size && static_cast<std::size_t>(size->first) * size->second > kMaxMaskToolPixels)
    throw HttpError{413, name + " is " + std::to_string(size->first) + " x " + std::to_string(size->second) +
                             " pixels; the mask tool's limit is " + std::to_string(kMaxMaskToolPixels / 1'000'000) +
                             " megapixels (scale it down first)"};
}

nlohmann::json parse_object(const httplib::Request& req) {
  nlohmann::json body = parse_body(req);
  if (!body.is_object()) throw HttpError{400, "expected a JSON object"};
  return body;
}

double finite_number(const nlohmann::json& v, const std::string& what) {
  if (!v.is_number()) throw HttpError{400, what + " must be a number"};
  const double d = v.get<double>();
  if (!std::isfinite(d) || std::abs(d) > kMaxCoordinate) throw HttpError{400, what + " is out of range"};
  return d;
}

PixelBox request_box(const nlohmann::json& body) {
  const auto& b = need(body, "box");
  if (!b.is_array() || b.size() != 4) throw HttpError{400, "\"box\" must be [x0, y0, x1, y1] in photo pixels"};
  double v[4];
  for (int i = 0; i < 4; ++i) v[i] = finite_number(b[i], "\"box\"[" + std::to_string(i) + "]");
  return PixelBox{static_cast<int>(std::floor(std::min(v[0], v[2]))), static_cast<int>(std::floor(std::min(v[1], v[3]))),
                  static_cast<int>(std::ceil(std::max(v[0], v[2]))), static_cast<int>(std::ceil(std::max(v[1], v[3])))};
}

// Stroke labels at the photo's size: 0 untouched, 1 add, 2 remove. Strokes are
// [{"mode": "add"|"remove", "radius": px, "points": [[x, y], ...]}] in photo pixels (pixel (i, j)
// covers [i, i+1) x [j, j+1)); a pixel is painted when its centre is within the radius of the
// polyline; later strokes paint over earlier ones.
std::vector<std::uint8_t> stroke_labels(const nlohmann::json& body, int width, int height) {
  std::vector<std::uint8_t> labels;
  if (!body.contains("strokes") || body["strokes"].is_null()) return labels;
  const auto& strokes = body["strokes"];
  if (!strokes.is_array()) throw HttpError{400, "\"strokes\" must be an array of {\"mode\", \"radius\", \"points\"}"};
  struct Stroke {
    std::uint8_t label;
    double radius;
    std::vector<std::pair<double, double>> points;
  };
  std::vector<Stroke> parsed;
  std::size_t total_points = 0;
  double work = 0;
  for (std::size_t k = 0; k < strokes.size(); ++k) {
    const auto& s = strokes[k];
    const std::string what = "stroke " + std::to_string(k);
    if (!s.is_object()) throw HttpError{400, what + " must be an object"};
    const std::string mode = need_string(s, "mode");
    if (mode != "add" && mode != "remove") throw HttpError{400, what + ": \"mode\" must be add or remove"};
    Stroke st{static_cast<std::uint8_t>(mode == "add" ? 1 : 2), finite_number(need(s, "radius"), what + " radius"), {}};
    if (st.radius < kMinBrushRadius || st.radius > kMaxBrushRadius)
      throw HttpError{400, what + ": \"radius\" must be in [0.5, 1000] pixels"};
    const auto& pts = need(s, "points");
    if (!pts.is_array() || pts.empty()) throw HttpError{400, what + ": \"points\" must be a non-empty array of [x, y]"};
    total_points += pts.size();
    if (total_points > kMaxStrokePoints)
      throw HttpError{413, "more than " + std::to_string(kMaxStrokePoints) + " stroke points in one request"};
    for (const auto& p : pts) {
      if (!p.is_array() || p.size() != 2) throw HttpError{400, what + ": each point must be [x, y]"};
      st.points.emplace_back(finite_number(p[0], what + " x"), finite_number(p[1], what + " y"));
    }
    for (std::size_t i = 0; i < st.points.size(); ++i) {
      const auto& a = st.points[i];
      const auto& b = st.points[i + 1 < st.points.size() ? i + 1 : i];
      const double w = std::min<double>(width, std::abs(a.first - b.first) + 2 * st.radius + 2);
      const double h = std::min<double>(height, std::abs(a.second - b.second) + 2 * st.radius + 2);
      work += w * h;
    }
    parsed.push_back(std::move(st));
  }
  if (work > kMaxStrokeWork) throw HttpError{413, "the strokes are too large to draw in one request (split them)"};
  labels.assign(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), 0);
  for (const auto& st : parsed) {
    const double r2 = st.radius * st.radius;
    for (std::size_t i = 0; i < st.points.size(); ++i) {
      const auto [ax, ay] = st.points[i];
      const auto [bx, by] = st.points[i + 1 < st.points.size() ? i + 1 : i];
      const int x0 = std::max(0, static_cast<int>(std::floor(std::min(ax, bx) - st.radius)));
      const int x1 = std::min(width - 1, static_cast<int>(std::ceil(std::max(ax, bx) + st.radius)));
      const int y0 = std::max(0, static_cast<int>(std::floor(std::min(ay, by) - st.radius)));
      const int y1 = std::min(height - 1, static_cast<int>(std::ceil(std::max(ay, by) + st.radius)));
      const double dx = bx - ax, dy = by - ay, len2 = dx * dx + dy * dy;
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          const double px = x + 0.5 - ax, py = y + 0.5 - ay;
          const double t = len2 > 0 ? std::clamp((px * dx + py * dy) / len2, 0.0, 1.0) : 0.0;
          const double ex = px - t * dx, ey = py - t * dy;
          if (ex * ex + ey * ey <= r2) labels[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + x] = st.label;
        }
    }
  }
  return labels;
}

nlohmann::json mask_answer(const Mask& m, double seconds, const std::vector<std::string>& warnings) {
  return {{"mask", base64_encode(encode_png(m))}, {"width", m.width},     {"height", m.height},
          {"pixels", m.count()},                  {"seconds", seconds}, {"warnings", warnings}};
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

std::shared_ptr<const RgbImage> ViewServer::Impl::photo(const std::string& name) {
  const ViewFile f = lookup(name, ViewFileKind::Image);
  {
    std::lock_guard lock(cache_mutex);
    auto it = photos.find(name);
    if (it != photos.end()) return it->second;
  }
  check_mask_tool_size(name, read_file_bytes(f.path));
  auto img = std::make_shared<const RgbImage>(load_image(f.path).rgb);
  if (img->empty()) throw InputError(name, "the photo is empty");
  std::lock_guard lock(cache_mutex);
  if (photos.size() >= kPhotoCacheSize) photos.clear();
  return photos.emplace(name, img).first->second;
}

Mask ViewServer::Impl::request_mask(const nlohmann::json& body, const char* key, const RgbImage& img) {
  if (!body.contains(key) || body[key].is_null()) return Mask();
  if (!body[key].is_string()) throw HttpError{400, std::string("\"") + key + "\" must be a base64 PNG"};
  const std::string what = std::string("\"") + key + "\"";
  const std::vector<std::uint8_t> bytes = base64_decode(body[key].get_ref<const std::string&>(), what);
  if (!is_png(bytes)) throw InputError("mask", "the mask is not a PNG");
  const auto size = image_size(bytes);
  if (static_cast<int>(size->first) != img.width || static_cast<int>(size->second) != img.height)
    throw InputError("mask", "the mask is " + std::to_string(size->first) + " x " + std::to_string(size->second) +
                                 ", the photo " + std::to_string(img.width) + " x " + std::to_string(img.height));
  // Decoded in memory (8-bit RGBA; grey and 16-bit PNGs are expanded): tree = light and opaque.
  const png::Rgba rgba = png::decode_rgba(bytes);
  if (rgba.width != img.width || rgba.height != img.height) throw InputError("mask", "the mask PNG cannot be decoded");
  Mask m(img.width, img.height);
  for (std::size_t i = 0; i < m.pixels.size(); ++i) {
    const std::uint8_t* px = &rgba.pixels[4 * i];
    const int grey = px[0] + px[1] + px[2];
    m.pixels[i] = grey >= 3 * 128 && px[3] >= 128 ? 255 : 0;
  }
  return m;
}

void ViewServer::Impl::mask_routes(const std::function<httplib::Server::Handler(httplib::Server::Handler)>& wrap) {
  using httplib::Request;
  using httplib::Response;
  // Every answer: {"mask": base64 PNG (255 tree, 0 background) at the photo's size, "width",
  // "height", "pixels" (tree pixels), "seconds", "warnings"}. The work is short (GrabCut on a
  // 640 px copy): it runs in the request, one at a time.
  // Opening a photo: its size as the server decodes it, already turned upright by its EXIF
  // orientation as browsers draw it ("orientation" is what the page still has to undo: 1;
  // "exif_orientation" the tag that was applied); decodes (and caches) it for the requests that follow.
  http.Post("/api/mask/open", wrap([this](const Request& req, Response& res) {
              const nlohmann::json body = parse_object(req);
              const std::string name = need_string(body, "photo");
              const ViewFile f = lookup(name, ViewFileKind::Image);
              const auto img = photo(name);
              send_json(res, {{"photo", name},
                              {"width", img->width},
                              {"height", img->height},
                              {"orientation", 1},
                              {"exif_orientation", exif_orientation(read_file_bytes(f.path))}});
            }));
  http.Post("/api/mask/auto", wrap([this](const Request& req, Response& res) {
              const nlohmann::json body = parse_object(req);
              const std::string name = need_string(body, "photo");
              const ViewFile f = lookup(name, ViewFileKind::Image);
              photo(name);  // the size check, and the cache for the box and refine requests
              std::lock_guard lock(mask_mutex);
              const auto t0 = std::chrono::steady_clock::now();
              MaskResult r = extract_mask(f.path, MaskOptions{}, nullptr);
              nlohmann::json j = mask_answer(r.mask, seconds_since(t0), r.warnings);
              j["mode"] = r.mode;
              send_json(res, j);
            }));
  http.Post("/api/mask/box", wrap([this](const Request& req, Response& res) {
              const nlohmann::json body = parse_object(req);
              const std::string name = need_string(body, "photo");
              const auto img = photo(name);
              const PixelBox box = request_box(body);
              GrabCutOptions o;
              o.iterations = static_cast<int>(opt_number(body, "iterations", o.iterations, 1, 10));
              o.work_size = static_cast<int>(opt_number(body, "work_size", o.work_size, kMinWorkSize, kMaxWorkSize));
              std::lock_guard lock(mask_mutex);
              const auto t0 = std::chrono::steady_clock::now();
              const Mask m = mask_from_box(*img, box, name, o);
              std::vector<std::string> warnings;
              if (m.count() == 0) warnings.push_back("GrabCut found no tree in the box; draw it closer around the tree");
              send_json(res, mask_answer(m, seconds_since(t0), warnings));
            }));
  http.Post("/api/mask/refine", wrap([this](const Request& req, Response& res) {
              const nlohmann::json body = parse_object(req);
              const std::string name = need_string(body, "photo");
              const auto img = photo(name);
              const std::string method = body.contains("method") ? need_string(body, "method") : "grabcut";
              if (method != "grabcut" && method != "paint") throw HttpError{400, "\"method\" must be grabcut or paint"};
              GrabCutOptions o;
              o.iterations = static_cast<int>(opt_number(body, "iterations", o.iterations, 1, 10));
              o.work_size = static_cast<int>(opt_number(body, "work_size", o.work_size, kMinWorkSize, kMaxWorkSize));
              const Mask current = request_mask(body, "mask", *img);
              const std::vector<std::uint8_t> labels = stroke_labels(body, img->width, img->height);
              std::lock_guard lock(mask_mutex);
              const auto t0 = std::chrono::steady_clock::now();
              Mask out;
              if (method == "paint") {
                out = current.empty() ? Mask(img->width, img->height) : current;
                for (std::size_t i = 0; i < labels.size(); ++i)
                  if (labels[i]) out.pixels[i] = labels[i] == 1 ? 255 : 0;
              } else {
                Mask add, remove;
                if (!labels.empty()) {
                  add = Mask(img->width, img->height);
                  remove = Mask(img->width, img->height);
                  for (std::size_t i = 0; i < labels.size(); ++i) {
                    add.pixels[i] = labels[i] == 1 ? 255 : 0;
                    remove.pixels[i] = labels[i] == 2 ? 255 : 0;
                  }
                }
                out = refine_mask(*img, current, add, remove, name, o);
              }
              std::vector<std::string> warnings;
              if (out.count() == 0) warnings.push_back("the mask is empty");
              send_json(res, mask_answer(out, seconds_since(t0), warnings));
            }));
  http.Post("/api/mask/save", wrap([this](const Request& req, Response& res) {
              const nlohmann::json body = parse_object(req);
              const std::string name = need_string(body, "photo");
              const auto img = photo(name);
              const std::string out_name = body.contains("output") ? need_string(body, "output") : stem_of(name) + "_mask.png";
              const std::string path = output_path(out_name, {"png"});
              if (out_name == name) throw HttpError{400, "cannot save the mask over the photo"};
              const Mask m = request_mask(body, "mask", *img);
              if (m.empty()) throw HttpError{400, "missing \"mask\""};
              if (m.count() == 0) throw InputError(out_name, "the mask is empty: nothing to save");
              write_png(path, m);
              const std::string saved = add_file(path, true, ViewFileKind::Image);
              {
                std::lock_guard lock(cache_mutex);
                photos.erase(saved);  // written again under this name: decode it again when opened
              }
              send_json(res, {{"name", saved}, {"pixels", m.count()}, {"width", m.width}, {"height", m.height}});
            }));
}

int ViewServer::Impl::run_task(const nlohmann::json& body) {
  if (!body.is_object()) throw HttpError{400, "expected a JSON object"};
  const std::string task = need_string(body, "task");
  const std::string input = need_string(body, "input");
  const std::string output_name = need_string(body, "output");
  if (task == "clean") {
    const ViewFile f = lookup(input, ViewFileKind::Cloud);
    const std::string out = output_path(output_name, {"ply", "xyz", "las"});
    CleanOptions o;
    if (body.contains("sor") && body["sor"].is_boolean()) o.sor = body["sor"].get<bool>();
    if (auto k = maybe_number(body, "sor_k", 1, 1000)) o.sor_k = static_cast<std::size_t>(*k);
    o.sor_std_ratio = maybe_number(body, "sor_std", 0.01, 100);
    if (auto m = maybe_number(body, "min_cluster", 0, 1e9)) o.min_cluster = static_cast<std::size_t>(*m);
    o.voxel = maybe_number(body, "voxel", 0, 100);
    if (body.contains("ground")) {
      const std::string g = need_string(body, "ground");
      if (g != "auto" && g != "none") throw HttpError{400, "\"ground\" must be auto or none"};
      o.ground = g == "auto";
    }
    if (body.contains("normals") && body["normals"].is_boolean()) o.normals = body["normals"].get<bool>();
    return start_job("clean", [this, f, out, o](Progress& progress, Report& report) {
      ReadStats stats;
      PointCloud in;
      progress.begin("clean: reading " + fs::path(f.path).filename().string());
      {
        auto s = report.stage("read");
        in = read_point_cloud(f.path, ReadOptions{.drop_non_finite = true}, &stats);
      }
      report.set("points/read", in.size());
      PointCloud cleaned = clean_point_cloud(CleanInput{std::move(in), f.path, stats.dropped_non_finite}, std::nullopt, o,
                                             progress, report);
      {
        auto s = report.stage("write");
        write_point_cloud(out, cleaned);
      }
      return std::vector<std::string>{add_file(out, true, ViewFileKind::Cloud)};
    });
  }
  if (task == "skeleton") {
    const ViewFile f = lookup(input, ViewFileKind::Cloud);
    const std::string out = output_path(output_name, {"json", "ply"});
    SkeletonOptions o;
    const std::string method = body.contains("method") ? need_string(body, "method") : "graph";
    if (method != "graph" && method != "l1") throw HttpError{400, "\"method\" must be graph or l1"};
    o.method = parse_skeleton_method(method);
    o.samples = static_cast<std::size_t>(opt_number(body, "samples", 0, 0, 1e6));
    o.node_spacing = opt_number(body, "spacing", 0, 0, 100);
    o.seed = static_cast<std::uint64_t>(opt_number(body, "seed", 1, 0, 9e15));
    return start_job("skeleton", [this, f, out, o](Progress& progress, Report& report) {
      PointCloud cloud;
      progress.begin("skeleton: reading " + fs::path(f.path).filename().string());
      {
        auto s = report.stage("read");
        cloud = read_point_cloud(f.path);
      }
      const Skeleton sk = skeletonize(cloud, f.path, o, progress, report);
      {
        auto s = report.stage("write");
        write_skeleton(out, sk);
      }
      return std::vector<std::string>{add_file(out, true, ViewFileKind::Skeleton)};
    });
  }
  if (task == "grow") {
    if (!options.grow) throw HttpError{501, "this server was started without tree growth"};
    const ViewFile f = lookup(input);
    if (f.kind != ViewFileKind::Volume && f.kind != ViewFileKind::Image)
      throw HttpError{400, "grow needs a VOLUME.json, a photo or a mask, not a " + to_string(f.kind)};
    const std::string out = output_path(output_name, {"glb"});
    ViewGrowRequest g;
    if (body.contains("species")) g.species = need_string(body, "species");
    if (body.contains("season")) g.season = need_string(body, "season");
    if (g.season != "spring" && g.season != "summer" && g.season != "autumn" && g.season != "winter")
      throw HttpError{400, "\"season\" must be spring, summer, autumn or winter"};
    if (!request_name_problem(g.species).empty() || g.species.find('.') != std::string::npos)
      throw HttpError{400, "\"species\" must be a preset name"};
    g.seed = static_cast<std::uint64_t>(opt_number(body, "seed", 1, 0, 9e15));
    const double height = opt_number(body, "height", 10.0, 0.1, 200.0);
    const bool force_mask = body.contains("mask") && body["mask"].is_boolean() && body["mask"].get<bool>();
    std::string mask_out, volume_out;
    if (f.kind == ViewFileKind::Image) {
      mask_out = output_path(stem_of(output_name) + "_mask.png", {"png"});
      volume_out = output_path(stem_of(output_name) + "_volume.json", {"json"});
    }
    return start_job("grow", [this, f, out, g, height, force_mask, mask_out, volume_out](Progress& progress, Report& report) {
      std::vector<std::string> outputs;
      Volume v;
      std::optional<Mask> mask;
      if (f.kind == ViewFileKind::Volume) {
        v = load_volume(f.path);
      } else {
        // The same sequence as `treerecon image` (pipeline.h), warnings included.
        MaskOptions mo;
        mo.force_mask = force_mask;
        VolumeOptions vo;
        vo.height_m = height;
        PhotoVolume pv = volume_from_photo(f.path, mo, vo, progress, &report);
        v = std::move(pv.volume);
        write_png(mask_out, pv.mask.mask);
        save_volume(volume_out, v);
        outputs.push_back(add_file(mask_out, true, ViewFileKind::Image));
        outputs.push_back(add_file(volume_out, true, ViewFileKind::Volume));
        mask = std::move(pv.mask.mask);
      }
      if (options.grow_function) {
        options.grow_function(v, mask, f.path, g, out, progress, report);
      } else {
        GrowOptions go;
        go.species = g.species;
        go.season = parse_season(g.season);
        go.seed = g.seed;
        const PhotoTree t = tree_from_volume(v, go, f.path, progress, &report, mask ? &*mask : nullptr);
        auto s = report.stage("write");
        write_meshes(out, t.lods);
      }
      outputs.push_back(add_file(out, true, ViewFileKind::Mesh));
      return outputs;
    });
  }
  throw HttpError{400, "unknown task '" + task + "' (expected clean, skeleton or grow)"};
}

void ViewServer::Impl::routes() {
  using httplib::Request;
  using httplib::Response;
  // Every handler: HttpError -> its status, bad input -> 422, anything else -> 500 (the
  // process keeps serving).
  auto wrap = [this](std::function<void(const Request&, Response&)> f) {
    return [this, f](const Request& req, Response& res) {
      try {
        f(req, res);
      } catch (const HttpError& e) {
        res.status = e.status;
        send_json(res, {{"error", e.message}});
      } catch (const InputError& e) {
        res.status = 422;
        send_json(res, {{"error", e.what()}});
      } catch (const IoError& e) {
        res.status = 500;
        send_json(res, {{"error", e.what()}});
      } catch (const std::exception& e) {
        res.status = 500;
        send_json(res, {{"error", std::string("internal error: ") + e.what()}});
      }
      if (!options.quiet && res.status >= 400) {
        std::fprintf(stderr, "view: %s %s -> %d\n", req.method.c_str(), req.path.c_str(), res.status);
      }
    };
  };

  // Loopback only, and no other site's pages: a Host other than ours (DNS rebinding) or a
  // foreign Origin (a cross-site request from the browser) is refused before routing.
  http.set_pre_routing_handler([this](const Request& req, Response& res) {
    const std::string p = std::to_string(port);
    const std::string host = req.get_header_value("Host");
    const bool host_ok = host == "127.0.0.1:" + p || host == "localhost:" + p;
    const std::string origin = req.get_header_value("Origin");
    const bool origin_ok = origin.empty() || origin == "http://127.0.0.1:" + p || origin == "http://localhost:" + p;
    if (host_ok && origin_ok) return httplib::Server::HandlerResponse::Unhandled;
    res.status = 403;
    send_json(res, {{"error", host_ok ? "requests from other sites are refused" : "Host must be 127.0.0.1:" + p}});
    return httplib::Server::HandlerResponse::Handled;
  });
  http.set_error_handler([](const Request&, Response& res) {
    if (res.body.empty()) {
      const std::string msg = res.status == 413 ? "the request body is larger than the upload limit"
                              : res.status == 404 ? "not found"
                                                  : "bad request";
      send_json(res, {{"error", msg}});
    }
  });
  http.set_exception_handler([](const Request&, Response& res, std::exception_ptr) {
    res.status = 500;
    send_json(res, {{"error", "internal error"}});
  });

  mask_routes(wrap);

  auto asset = [](const std::string& path, Response& res) {
    const auto* a = view_assets::find(path);
    if (!a) throw HttpError{404, "not found"};
    res.set_content(a->data, a->size, a->mime);
    res.set_header("Cache-Control", "no-cache");
  };
  http.Get("/", wrap([asset](const Request&, Response& res) { asset("/index.html", res); }));
  http.Get("/favicon.ico", [](const Request&, Response& res) { res.status = 204; });
  http.Get(R"(/(index\.html|main\.js|style\.css|three/[A-Za-z0-9_./]+))",
           wrap([asset](const Request& req, Response& res) { asset(req.path, res); }));

  http.Get("/api/files", wrap([this](const Request&, Response& res) {
             nlohmann::json j;
             j["files"] = file_list();
             j["grow"] = static_cast<bool>(options.grow);
             j["max_upload_bytes"] = options.max_upload_bytes;
             j["output_dir"] = fs::absolute(options.output_dir).string();
             j["mask_photo"] = mask_photo.empty() ? nlohmann::json(nullptr) : nlohmann::json(mask_photo);
             send_json(res, j);
           }));
  http.Get("/api/raw", wrap([this](const Request& req, Response& res) {
             const ViewFile f = lookup(query(req, "name"));
             send_file(res, f.path, mime_of(f.path));
           }));
  http.Get("/api/cloud", wrap([this](const Request& req, Response& res) {
             auto c = cloud(query(req, "name"));
             res.set_content(reinterpret_cast<const char*>(c->encoded.data()), c->encoded.size(), "application/octet-stream");
           }));
  http.Get("/api/cloud_error", wrap([this](const Request& req, Response& res) {
             auto e = cloud_error(query(req, "cloud"), query(req, "mesh"));
             res.set_content(reinterpret_cast<const char*>(e->data()), e->size() * sizeof(float), "application/octet-stream");
           }));
  http.Get("/api/skeleton", wrap([this](const Request& req, Response& res) {
             auto s = skeleton(query(req, "name"));
             send_json(res, draft_to_json(make_draft(*s)));
           }));
  http.Get("/api/mesh", wrap([this](const Request& req, Response& res) {
             send_file(res, mesh_glb(query(req, "name")), "model/gltf-binary");
           }));
  http.Get("/api/volume", wrap([this](const Request& req, Response& res) {
             const ViewFile f = lookup(query(req, "name"), ViewFileKind::Volume);
             const Volume v = load_volume(f.path);
             send_json(res, {{"volume", v.to_json()}, {"glsl", volume_to_glsl(v)}});
           }));
  http.Get("/api/table", wrap([this](const Request& req, Response& res) {
             const ViewFile f = lookup(query(req, "name"), ViewFileKind::Table);
             std::ifstream in(f.path);
             if (!in) throw IoError(f.path, "cannot open");
             nlohmann::json rows = nlohmann::json::array();
             std::string line;
             std::vector<std::string> columns;
             std::size_t total = 0;
             while (std::getline(in, line)) {
               if (!line.empty() && line.back() == '\r') line.pop_back();
               if (line.empty()) continue;
               std::vector<std::string> cells;
               std::stringstream s(line);
               std::string cell;
               while (std::getline(s, cell, ',')) cells.push_back(cell);
               if (columns.empty()) {
                 columns = cells;
                 continue;
               }
               if (++total <= 2000) rows.push_back(cells);
             }
             send_json(res, {{"columns", columns}, {"rows", rows}, {"total_rows", total}});
           }));
  http.Get("/api/job", wrap([this](const Request& req, Response& res) {
             const std::string id = query(req, "id");
             int v = 0;
             std::size_t used = 0;
             try {
               v = std::stoi(id, &used);
             } catch (const std::exception&) {
               used = 0;
             }
             if (used == 0 || used != id.size()) throw HttpError{400, "'id' must be a number"};
             send_json(res, job_json(v));
           }));
  http.Post("/api/job/cancel", wrap([this](const Request& req, Response& res) {
              const nlohmann::json body = parse_body(req);
              if (!body.contains("id") || !body["id"].is_number_integer()) throw HttpError{400, "'id' must be a number"};
              send_json(res, cancel_job(body["id"].get<int>()));
            }));

  http.Post("/api/edit", wrap([this](const Request& req, Response& res) {
              const nlohmann::json body = parse_body(req);
              if (!body.is_object()) throw HttpError{400, "expected {\"skeleton\": name, \"edits\": {\"edits\": [...]}}"};
              auto s = skeleton(need_string(body, "skeleton"));
              try {
                const SkeletonDraft d = apply_edits(*s, need(body, "edits"), "edits");
                send_json(res, {{"draft", draft_to_json(d)}});
              } catch (const InputError& e) {
                throw HttpError{422, e.what()};
              }
            }));
  http.Post("/api/save", wrap([this](const Request& req, Response& res) {
              const nlohmann::json body = parse_body(req);
              if (!body.is_object()) throw HttpError{400, "expected {\"skeleton\", \"edits\", \"output\"}"};
              const std::string name = need_string(body, "skeleton");
              auto s = skeleton(name);
              const nlohmann::json& script = need(body, "edits");
              const std::string out = need_string(body, "output");
              const std::string skel_path = output_path(out, {"json", "ply"});
              const std::string script_path = output_path(stem_of(out) + ".edits.json", {"json"});
              Skeleton edited;
              try {
                edited = apply_edit_script(*s, script, "edits");
              } catch (const InputError& e) {
                throw HttpError{422, e.what()};
              }
              write_file_atomically(script_path, [&](std::ostream& o) { o << script.dump(2) << "\n"; });
              write_skeleton(skel_path, edited);
              const std::string a = add_file(script_path, true, ViewFileKind::EditScript);
              const std::string b = add_file(skel_path, true, ViewFileKind::Skeleton);
              {
                std::lock_guard lock(cache_mutex);
                skeletons.erase(b);  // saved again under the same name: reload
              }
              send_json(res, {{"script", a}, {"skeleton", b}, {"nodes", edited.size()}});
            }));
  http.Post("/api/run", wrap([this](const Request& req, Response& res) {
              const int id = run_task(parse_body(req));
              send_json(res, {{"job", id}});
            }));
  http.Post("/api/upload", wrap([this](const Request& req, Response& res) {
              const std::string name = query(req, "name");
              const std::string path =
                  output_path(name, {"png", "jpg", "jpeg", "ply", "xyz", "txt", "las", "json", "glb", "obj", "csv"});
              if (req.body.empty()) throw HttpError{400, "the upload is empty"};
              write_file_atomically(path, [&](std::ostream& o) { o.write(req.body.data(), static_cast<std::streamsize>(req.body.size())); });
              try {
                send_json(res, {{"name", add_file(path, true)}});
              } catch (const Error& e) {
                fs::remove(path);
                throw HttpError{422, e.what()};
              }
            }));
}

ViewServer::ViewServer(const std::vector<std::string>& files, ViewServerOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
  for (const auto& f : files) {
    require_readable_file(f);
    impl_->add_file(f, false);
  }
  // The first photo given (not a mask: grey levels, no transparency) opens in the mask tool.
  for (const auto& f : impl_->files) {
    if (f.kind != ViewFileKind::Image) continue;
    try {
      check_mask_tool_size(f.name, read_file_bytes(f.path));
      const LoadedImage li = load_image(f.path);
      if (!li.looks_like_mask && !li.has_transparency) {
        impl_->mask_photo = f.name;
        break;
      }
    } catch (const std::exception&) {
      // Unreadable or too large: the page reports it when the photo is opened.
    }
  }
  std::error_code ec;
  fs::create_directories(impl_->options.output_dir, ec);
  if (!fs::is_directory(impl_->options.output_dir))
    throw IoError(impl_->options.output_dir, "the output folder cannot be created");
  impl_->cache_dir = fs::temp_directory_path() / ("treerecon-view-" + std::to_string(::getpid()) + "-" +
                                                  std::to_string(reinterpret_cast<std::uintptr_t>(this) & 0xffffff));
  fs::create_directories(impl_->cache_dir, ec);
  impl_->http.set_payload_max_length(impl_->options.max_upload_bytes);
  impl_->http.set_read_timeout(10, 0);
  impl_->http.set_write_timeout(30, 0);
  impl_->routes();
}

ViewServer::~ViewServer() {
  stop();
  std::error_code ec;
  fs::remove_all(impl_->cache_dir, ec);
}

int ViewServer::bind() {
  const std::string host = "127.0.0.1";  // never another interface
  if (impl_->options.port == 0) {
    impl_->port = impl_->http.bind_to_any_port(host);
    if (impl_->port <= 0) throw IoError("127.0.0.1", "cannot bind a port");
  } else {
    if (impl_->options.port < 1 || impl_->options.port > 65535)
      throw InputError("--port", "must be 1..65535, not " + std::to_string(impl_->options.port));
    if (!impl_->http.bind_to_port(host, impl_->options.port))
      throw IoError("127.0.0.1:" + std::to_string(impl_->options.port), "cannot listen (port in use?)");
    impl_->port = impl_->options.port;
  }
  return impl_->port;
}

void ViewServer::run() {
  // Read and encode the given clouds while the browser loads the page.
  impl_->preload_thread = std::thread([impl = impl_.get()] {
    std::vector<ViewFile> given;
    {
      std::lock_guard lock(impl->files_mutex);
      given = impl->files;
    }
    for (const auto& f : given) {
      if (impl->stopping) break;
      if (f.kind != ViewFileKind::Cloud) continue;
      try {
        impl->cloud(f.name);
      } catch (...) {
        // Reported when the page asks for it.
      }
    }
  });
  impl_->http.listen_after_bind();
}

void ViewServer::stop() {
  impl_->stopping = true;
  impl_->http.stop();
  if (impl_->preload_thread.joinable() && impl_->preload_thread.get_id() != std::this_thread::get_id()) {
    impl_->preload_thread.join();
  }
  std::thread t;
  {
    std::lock_guard lock(impl_->job_mutex);
    t = std::move(impl_->job_thread);
  }
  if (t.joinable()) t.join();
}

std::string ViewServer::url() const { return "http://127.0.0.1:" + std::to_string(impl_->port) + "/"; }

std::string ViewServer::mask_photo() const { return impl_->mask_photo; }

std::vector<ViewFile> ViewServer::files() const {
  std::lock_guard lock(impl_->files_mutex);
  return impl_->files;
}

}  // namespace treerecon

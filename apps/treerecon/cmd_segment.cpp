// treerecon segment PLOT -o DIR: individual trees from a plot scan (docs/segment.md).
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "command.h"
#include "up_common.h"
#include "treerecon/cloud/segment.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/core/png.h"
#include "treerecon/eval/crown.h"
#include "treerecon/io/las_writer.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon::cli {
namespace {

namespace fs = std::filesystem;

struct SegmentArgs {
  std::string input, output, mode = "auto", up = "z", truth, preview;
  std::uint64_t seed = 1;
};

// The per-point integer property `name` of a binary little-endian or ASCII PLY (the truth of
// `synth --plot`). Throws InputError when the file has none.
std::vector<std::int32_t> read_ply_property(const std::string& path, const std::string& name) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  const std::string head(reinterpret_cast<const char*>(bytes.data()), std::min<std::size_t>(bytes.size(), 1 << 16));
  const std::size_t end = head.find("end_header\n");
  if (head.rfind("ply", 0) != 0 || end == std::string::npos) throw InputError(path, "not a PLY file");
  std::istringstream in(head.substr(0, end));
  std::string line, format;
  std::size_t count = 0, record = 0, offset = 0;
  int column = -1, columns = 0;
  char type = 0;
  bool in_vertex = false, found = false;
  const auto size_of = [](const std::string& t) -> std::size_t {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
    if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
    if (t == "double" || t == "float64") return 8;
    return 0;
  };
  while (std::getline(in, line)) {
    std::istringstream l(line);
    std::string w, t, p;
    l >> w;
    if (w == "format") l >> format;
    if (w == "element") {
      if (in_vertex) break;
      l >> t >> count;
      in_vertex = t == "vertex";
      if (!in_vertex) throw InputError(path, "the vertex element must come first");
    } else if (w == "property" && in_vertex) {
      l >> t >> p;
      if (t == "list") throw InputError(path, "vertex lists are not supported here");
      if (p == name) {
        found = true;
        column = columns;
        offset = record;
        type = t == "int" || t == "int32" ? 'i' : t == "uint" || t == "uint32" ? 'u' : t == "uchar" || t == "uint8" ? 'b' : 'f';
        if (type == 'f') throw InputError(path, "property " + name + " is not an integer");
      }
      record += size_of(t);
      ++columns;
    }
  }
  if (!found) throw InputError(path, "no per-point '" + name + "' property (plot.ply of treerecon synth --plot has it)");
  std::vector<std::int32_t> out(count);
  const std::uint8_t* data = bytes.data() + end + std::strlen("end_header\n");
  const std::size_t avail = bytes.size() - (end + std::strlen("end_header\n"));
  if (format == "binary_little_endian") {
    if (avail < count * record) throw InputError(path, "truncated: " + std::to_string(count) + " vertices promised");
    for (std::size_t i = 0; i < count; ++i) {
      const std::uint8_t* r = data + i * record + offset;
      if (type == 'b') {
        out[i] = r[0];
      } else {
        std::int32_t v;
        std::memcpy(&v, r, 4);
        out[i] = v;
      }
    }
  } else if (format == "ascii") {
    std::istringstream body(std::string(reinterpret_cast<const char*>(data), avail));
    for (std::size_t i = 0; i < count; ++i) {
      double v = 0;
      for (int c = 0; c < columns; ++c) {
        double x;
        if (!(body >> x)) throw InputError(path, "vertex " + std::to_string(i) + ": too few values");
        if (c == column) v = x;
      }
      out[i] = static_cast<std::int32_t>(v);
    }
  } else {
    throw InputError(path, "format " + format + " is not supported for the truth labels");
  }
  return out;
}

// Top-down picture: trees in distinct colours, ground grey, unassigned points black; the
// highest point per pixel wins. About 2 cm (TLS) to 25 cm per pixel, at most 1600 pixels wide.
void write_preview(const std::string& path, const PointCloud& cloud, const SegmentResult& r) {
  constexpr int kMaxSide = 1600;
  const Aabb3f b = cloud.bounds();
  const double w = std::max(1e-3f, b.max().x() - b.min().x()), h = std::max(1e-3f, b.max().y() - b.min().y());
  const double scale = kMaxSide / std::max(w, h);
  const int W = std::max(1, static_cast<int>(std::ceil(w * scale))), H = std::max(1, static_cast<int>(std::ceil(h * scale)));
  std::vector<std::uint8_t> px(static_cast<std::size_t>(W) * static_cast<std::size_t>(H) * 3, 255);
  std::vector<float> top(static_cast<std::size_t>(W) * static_cast<std::size_t>(H), -1e30f);
  const auto colour = [](std::int32_t id, std::uint8_t rgb[3]) {
    if (id < 0) {
      rgb[0] = rgb[1] = rgb[2] = 170;
      return;
    }
    if (id == 0) {
      rgb[0] = rgb[1] = rgb[2] = 0;
      return;
    }
    // Golden-ratio hues: neighbours by id differ.
    const double hue = std::fmod(id * 0.618033988749895, 1.0) * 6.0;
    const int sector = static_cast<int>(hue);
    const double f = hue - sector;
    const double v = 230, s = 0.85, p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
    const double c[6][3] = {{v, t, p}, {q, v, p}, {p, v, t}, {p, q, v}, {t, p, v}, {v, p, q}};
    for (int k = 0; k < 3; ++k) rgb[k] = static_cast<std::uint8_t>(c[sector % 6][k]);
  };
  // Each point is a square of about its spacing, so sparse (airborne) clouds read as areas.
  std::size_t above = 0;
  for (auto l : r.labels) above += l >= 0;
  const double spacing = std::sqrt(w * h / static_cast<double>(std::max<std::size_t>(1, above)));
  const int splat = std::clamp(static_cast<int>(0.5 * spacing * scale), 0, 8);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud.positions()[i];
    const int cx = std::clamp(static_cast<int>((p.x() - b.min().x()) * scale), 0, W - 1);
    const int cy = std::clamp(static_cast<int>((b.max().y() - p.y()) * scale), 0, H - 1);
    // Ground never hides a tree point; higher points hide lower ones.
    const float z = r.labels[i] < 0 ? -1e29f : p.z();
    for (int y = std::max(0, cy - splat); y <= std::min(H - 1, cy + splat); ++y) {
      for (int x = std::max(0, cx - splat); x <= std::min(W - 1, cx + splat); ++x) {
        const std::size_t k = static_cast<std::size_t>(y) * static_cast<std::size_t>(W) + static_cast<std::size_t>(x);
        if (z < top[k]) continue;
        top[k] = z;
        colour(r.labels[i], &px[3 * k]);
      }
    }
  }
  const std::vector<std::uint8_t> bytes = png::encode(px.data(), W, H, 3);
  write_file_atomically(path, [&](std::ostream& out) { out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size())); });
}

std::string fmt(double v, int digits = 3) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

const bool registered = register_command(
    "segment", "Cut a plot scan (TLS or airborne) into one cloud per tree, with plot.csv (docs/segment.md)",
    [](CLI::App& sub) -> CommandBody {
      auto a = std::make_shared<SegmentArgs>();
      sub.add_option("PLOT", a->input, "Plot point cloud (.ply .xyz .las .laz), Z up")->required();
      sub.add_option("-o,--output", a->output, "Output folder (replaced whole: tree_NNNN clouds and plot.csv)")->required();
      sub.add_option("--mode", a->mode, "auto (stems if seen, else canopy tops), tls (stems) or als (canopy tops)")
          ->check(CLI::IsMember({"auto", "tls", "als"}))
          ->default_val("auto");
      sub.add_option("--seed", a->seed, "Seed of the DBH circle fits")->default_val(1);
      sub.add_option("--up", a->up, "Up axis of the input: x, y or z (default z; plots are not auto-detected)")
          ->check(CLI::IsMember({"x", "y", "z"}))
          ->default_val("z");
      sub.add_option("--truth", a->truth, "A PLY with the true per-point 'tree' id (synth --plot): score the result");
      sub.add_option("--preview", a->preview, "Top-down PNG of the trees in colours (ground grey, unassigned black)");
      return [a](Context& ctx) {
        SegmentOptions options;
        options.mode = parse_segment_mode(a->mode);
        options.seed = a->seed;
        const std::string ext = file_extension(a->input);
        const std::string out_ext = ext == "las" || ext == "laz" ? "las" : ext == "ply" ? "ply" : "xyz";
        PointCloud cloud;
        {
          auto s = ctx.report.stage("read");
          ReadStats stats;
          cloud = read_point_cloud(a->input, ReadOptions{.drop_non_finite = true}, &stats);
          ctx.report.set("input/points", cloud.size());
          ctx.report.set("input/dropped_non_finite", stats.dropped_non_finite);
        }
        const UpFrame frame = turn_to_z_up(cloud, a->up, a->input, ctx);
        const SegmentResult r = segment_plot(cloud, options, a->input, ctx.progress);
        for (const auto& [name, sec] : r.stage_seconds) ctx.report.add_seconds(name, sec);

        std::optional<SegmentScore> score;
        if (!a->truth.empty()) {
          const std::vector<std::int32_t> truth = read_ply_property(a->truth, "tree");
          if (truth.size() != cloud.size()) {
            throw InputError(a->truth, std::to_string(truth.size()) + " labels for " + std::to_string(cloud.size()) + " points");
          }
          score = score_segmentation(truth, r.labels);
        }

        // Whole or nothing: everything goes to a sibling temporary folder, renamed at the end.
        auto ws = ctx.report.stage("write");
        const fs::path out(a->output);
        const fs::path tmp = out.parent_path() / (out.filename().string() + ".tmp-" + std::to_string(::getpid()));
        std::error_code ec;
        fs::remove_all(tmp, ec);
        fs::create_directories(tmp, ec);
        if (ec) throw IoError(tmp.string(), "cannot create the folder: " + ec.message());
        std::vector<std::vector<std::uint32_t>> members(r.trees.size());
        for (std::size_t i = 0; i < r.labels.size(); ++i) {
          if (r.labels[i] > 0) members[static_cast<std::size_t>(r.labels[i] - 1)].push_back(static_cast<std::uint32_t>(i));
        }
        std::ostringstream csv;
        csv << "tree_id,file,x,y,z,height,dbh,crown_projection_area,points,found_by\n";
        ctx.progress.begin("segment: writing " + std::to_string(r.trees.size()) + " trees", r.trees.size());
        for (std::size_t t = 0; t < r.trees.size(); ++t) {
          const SegmentedTree& tr = r.trees[t];
          PointCloud tc;
          tc.set_origin(cloud.origin());
          tc.reserve(members[t].size());
          for (std::uint32_t i : members[t]) {
            tc.positions().push_back(cloud.positions()[i]);
            if (cloud.has_normals()) tc.normals().push_back(cloud.normals()[i]);
            if (cloud.has_colors()) tc.colors().push_back(cloud.colors()[i]);
            if (cloud.has_intensity()) tc.intensity().push_back(cloud.intensity()[i]);
          }
          const Eigen::Vector3d base_rel(tr.position.x(), tr.position.y(), tr.ground_z);
          StemAxis axis;
          axis.points = {cloud.origin() + base_rel, cloud.origin() + base_rel + Eigen::Vector3d(0, 0, std::max(1.0, tr.height))};
          const std::optional<CrownMetrics> crown = crown_metrics(tc, axis);
          char name[32];
          std::snprintf(name, sizeof name, "tree_%04d.%s", tr.id, out_ext.c_str());
          frame.from_z_up(tc);
          const std::string path = (tmp / name).string();
          if (out_ext == "las") write_las_point_cloud(path, tc);
          else write_point_cloud(path, tc);
          const Eigen::Vector3d base = frame.from_z_up(cloud.origin() + base_rel);
          csv << tr.id << ',' << name << ',' << fmt(base.x()) << ',' << fmt(base.y()) << ',' << fmt(base.z()) << ','
              << fmt(tr.height) << ',' << fmt(tr.dbh) << ',' << (crown ? fmt(crown->projection_area_convex) : "") << ','
              << tr.points << ',' << (tr.stem ? "stem" : "canopy_top") << '\n';
          ctx.progress.update(t + 1);
        }
        ctx.progress.end();
        write_file_atomically((tmp / "plot.csv").string(), [&](std::ostream& o) { o << csv.str(); });
        if (fs::exists(out, ec)) {
          if (!fs::is_directory(out, ec)) throw InputError(a->output, "exists and is not a folder");
          fs::remove_all(out, ec);
          if (ec) throw IoError(a->output, "cannot replace the folder: " + ec.message());
        }
        fs::rename(tmp, out, ec);
        if (ec) throw IoError(a->output, "cannot move the finished folder into place: " + ec.message());
        if (!a->preview.empty()) write_preview(a->preview, cloud, r);

        ctx.report.set("mode", segment_mode_name(r.mode));
        ctx.report.set("trees", r.trees.size());
        ctx.report.set("ground_points", r.ground_points);
        ctx.report.set("unassigned_points", r.unassigned_points);
        ctx.report.set("ground_cell_m", r.ground_cell);
        ctx.report.set("stems_found", r.stems_found);
        ctx.report.set("tops_found", r.tops_found);
        if (score) {
          ctx.report.set("score/true_trees", score->true_trees);
          ctx.report.set("score/predicted_trees", score->predicted_trees);
          ctx.report.set("score/found", score->found);
          ctx.report.set("score/found_share", score->found_share);
          ctx.report.set("score/min_point_share", score->min_point_share);
          ctx.report.set("score/mean_point_share", score->mean_point_share);
        }
        if (!ctx.global.quiet) {
          std::printf("segment: %zu trees (%s), %zu ground points, %zu unassigned -> %s\n", r.trees.size(),
                      segment_mode_name(r.mode), r.ground_points, r.unassigned_points, a->output.c_str());
          if (score) {
            std::printf("score: %zu of %zu trees found (%.1f %%), points assigned: min %.1f %%, mean %.1f %%\n", score->found,
                        score->true_trees, 100 * score->found_share, 100 * score->min_point_share, 100 * score->mean_point_share);
          }
        }
      };
    });

}  // namespace
}  // namespace treerecon::cli

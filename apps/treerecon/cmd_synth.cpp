// treerecon synth -o DIR: synthetic ground truth (grown trees, simulated scans, mask, photo).
#include <tbb/parallel_for.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "command.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/growth/parameters.h"
#include "treerecon/synth/dataset.h"
#include "treerecon/synth/plot.h"

namespace treerecon::cli {
namespace {

struct SynthArgs {
  std::string output;
  std::string species = "oak";
  std::uint64_t seed = 1;
  int count = 1;
  int views = 4;
  std::string noise = "tls";
  bool leaves = false;
  std::string photo_size = "512x512";
  std::string rays = "320x320";
  double height = 0;
  int cycles = 12;
  bool no_ground = false;
  int plot = 0;  // > 0: one plot of this many trees (synth/plot.h)
  double plot_size = 0;
  std::string scanner = "tls";
  int stations = 0;
  double angular_step = 0.4;
  double density = 20.0;
};

// --plot N: one plot scan with per-point tree ids (docs/segment.md).
void run_plot(const SynthArgs& a, const std::vector<std::string>& species, Context& ctx) {
  synth::PlotSpec spec;
  spec.trees = a.plot;
  spec.size = a.plot_size;
  spec.seed = a.seed;
  spec.species = species;
  if (a.height > 0) spec.height_min = spec.height_max = a.height;
  spec.max_cycles = a.cycles;
  spec.leaves = a.leaves;
  spec.scanner = a.scanner == "als" ? synth::PlotScanner::Als : synth::PlotScanner::Tls;
  spec.stations = a.stations;
  spec.angular_step_deg = a.angular_step;
  spec.als_density = a.density;
  synth::SynthPlot plot;
  {
    auto s = ctx.report.stage("plot");
    plot = synth::make_plot(spec, ctx.progress);
  }
  {
    auto s = ctx.report.stage("write");
    synth::write_plot(a.output, plot);
  }
  std::size_t ground = 0;
  for (auto id : plot.tree) ground += id == 0;
  ctx.report.set("trees", plot.trees.size());
  ctx.report.set("scan_rays", plot.rays);
  ctx.report.set("scan_points", plot.cloud.size());
  ctx.report.set("ground_points", ground);
  if (!ctx.global.quiet) {
    std::printf("synth: plot of %zu trees on %.1f x %.1f m (%s), %zu points (%zu ground) -> %s\n", plot.trees.size(), plot.size,
                plot.size, a.scanner.c_str(), plot.cloud.size(), ground, a.output.c_str());
  }
}

std::pair<int, int> parse_size(const std::string& option, const std::string& text, int max_side) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  std::istringstream in(text);
  if (!(in >> w >> x >> h) || (x != 'x' && x != 'X') || (in >> extra) || w < 1 || h < 1 || w > max_side || h > max_side) {
    throw InputError(option, "'" + text + "' is not WxH with sides 1.." + std::to_string(max_side));
  }
  return {w, h};
}

std::vector<std::string> split_species(const std::string& text) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(text);
  while (std::getline(in, cur, ',')) {
    if (cur.empty()) throw InputError("--species", "'" + text + "': empty name in the list");
    out.push_back(cur);
  }
  if (out.empty()) throw InputError("--species", "no species given");
  return out;
}

const bool registered = register_command(
    "synth", "Synthetic ground truth: grown trees with simulated scans, silhouette mask and photo (docs/synth.md)",
    [](CLI::App& sub) -> CommandBody {
      auto a = std::make_shared<SynthArgs>();
      sub.add_option("-o,--output", a->output, "Dataset folder (created; one tree_NNNN/ folder per tree)")->required();
      sub.add_option("--species", a->species, "Species preset, PARAMS.json, or a comma list cycled over the trees")
          ->default_val("oak");
      sub.add_option("--seed", a->seed, "Seed of the first tree; tree i uses seed + i")->default_val(1);
      sub.add_option("--count", a->count, "Number of trees")->check(CLI::Range(1, 100000))->default_val(1);
      sub.add_option("--views", a->views, "Scan viewpoints per tree (a ring around it)")->check(CLI::Range(1, 64))->default_val(4);
      sub.add_option("--noise", a->noise, "kinect, tls or SIGMA_M (fixed range noise in metres)")->default_val("tls");
      sub.add_flag("--leaves", a->leaves, "Summer foliage: in the mesh, occluding the scans, in mask and photo");
      sub.add_option("--photo-size", a->photo_size, "Mask and photo size WxH")->default_val("512x512");
      sub.add_option("--rays", a->rays, "Rays per scan view WxH")->default_val("320x320");
      sub.add_option("--height", a->height, "Tree height in metres (default: drawn in 4..7 m per tree; 8..14 m with --plot)")
          ->check(CLI::Range(0.5, 60.0));
      sub.add_option("--cycles", a->cycles, "Growth cycles at most (fewer: younger, smaller trees)")
          ->check(CLI::Range(1, 60))
          ->default_val(12);
      sub.add_flag("--no-ground", a->no_ground, "No ground square under the tree (scans see only the tree)");
      sub.add_option("--plot", a->plot, "One plot of N trees scanned together: plot.ply with a per-point tree id, truth.csv")
          ->check(CLI::Range(1, 10000));
      sub.add_option("--plot-size", a->plot_size, "Plot side in metres (default: the crowns cover about a third of it)")->check(CLI::Range(1.0, 10000.0));
      sub.add_option("--scanner", a->scanner, "Plot scanner: tls (stations inside the plot) or als (airborne lines)")
          ->check(CLI::IsMember({"tls", "als"}))
          ->default_val("tls");
      sub.add_option("--stations", a->stations, "TLS stations per side of the plot's grid (default: one per 12 m)")
          ->check(CLI::Range(1, 20));
      sub.add_option("--angular-step", a->angular_step, "TLS angular step in degrees")->check(CLI::Range(0.02, 5.0))->default_val(0.4);
      sub.add_option("--density", a->density, "ALS pulses per square metre")->check(CLI::Range(0.5, 1000.0))->default_val(20.0);
      return [a](Context& ctx) {
        namespace fs = std::filesystem;
        synth::SensorSetup sensors;
        sensors.noise = synth::parse_noise(a->noise);
        sensors.views = a->views;
        std::tie(sensors.photo_width, sensors.photo_height) = parse_size("--photo-size", a->photo_size, 8192);
        std::tie(sensors.columns, sensors.rows) = parse_size("--rays", a->rays, 4096);
        sensors.ground = !a->no_ground;
        const std::vector<std::string> species = split_species(a->species);
        for (const auto& s : species) (void)load_species(s);  // fail before any work on a bad name
        std::error_code ec;
        if (a->plot > 0) {
          if (fs::exists(a->output, ec) && !fs::is_directory(a->output, ec)) throw InputError(a->output, "exists and is not a folder");
          run_plot(*a, species, ctx);
          return;
        }
        if (fs::exists(a->output, ec) && !fs::is_directory(a->output, ec)) {
          throw InputError(a->output, "exists and is not a folder");
        }
        fs::create_directories(a->output, ec);
        if (ec) throw IoError(a->output, "cannot create the folder: " + ec.message());

        const auto n = static_cast<std::size_t>(a->count);
        std::vector<nlohmann::json> entries(n);
        std::atomic<std::size_t> done{0};
        {
          auto s = ctx.report.stage("trees");
          ctx.progress.begin("synth: " + std::to_string(n) + " trees", n);
          // Trees in parallel: each has its own seed and folder, so the bytes do not depend on
          // the order they finish in.
          tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
            synth::TreeSpec spec;
            spec.species = species[i % species.size()];
            spec.seed = a->seed + i;
            spec.height = a->height;
            spec.max_cycles = a->cycles;
            spec.leaves = a->leaves;
            const synth::SynthTree tree = synth::make_tree(spec);
            char name[32];
            std::snprintf(name, sizeof name, "tree_%04zu", i);
            nlohmann::json e = synth::write_tree_folder((fs::path(a->output) / name).string(), tree, sensors, spec.seed);
            e["folder"] = name;
            entries[i] = std::move(e);
            ctx.progress.update(++done);
          });
          ctx.progress.end();
        }
        nlohmann::json ds;
        ds["generator"] = std::string("treerecon ") + TREERECON_VERSION + " synth";
        ds["options"] = {{"species", a->species}, {"seed", a->seed},   {"count", a->count},
                         {"views", a->views},     {"noise", sensors.noise.name()}, {"leaves", a->leaves},
                         {"photo_size", a->photo_size}, {"rays", a->rays}, {"height", a->height},
                         {"cycles", a->cycles},   {"ground", sensors.ground}};
        ds["frame"] = "metres, Z up, each tree's root at its origin";
        nlohmann::json trees = nlohmann::json::array();
        std::size_t points = 0;
        for (std::size_t i = 0; i < n; ++i) {
          nlohmann::json t;
          for (const char* k : {"folder", "species", "seed", "height_m", "volume_m3", "dbh_m", "merged_points"}) t[k] = entries[i][k];
          points += entries[i]["merged_points"].get<std::size_t>();
          trees.push_back(t);
        }
        ds["trees"] = trees;
        const std::string ds_path = (fs::path(a->output) / "dataset.json").string();
        write_file_atomically(ds_path, [&](std::ostream& out) { out << ds.dump(2) << '\n'; });
        const std::size_t rays = n * static_cast<std::size_t>(sensors.views) * static_cast<std::size_t>(sensors.columns) *
                                 static_cast<std::size_t>(sensors.rows);
        ctx.report.set("trees", n);
        ctx.report.set("scan_rays", rays);
        ctx.report.set("scan_points", points);
        if (!ctx.global.quiet) {
          std::printf("synth: %zu trees, %d views each (%s noise), %zu scan points -> %s\n", n, sensors.views,
                      sensors.noise.name().c_str(), points, a->output.c_str());
        }
      };
    });

}  // namespace
}  // namespace treerecon::cli

// treerecon: the command-line front end. Each subcommand lives in cmd_<verb>.cpp.
#include <algorithm>
#include <cstdio>
#include <exception>
#include <map>
#include <memory>
#include <vector>

#include "command.h"
#include "treerecon/core/error.h"

namespace treerecon::cli {

namespace {
struct Entry {
  std::string name;
  std::string description;
  CommandSetup setup;
};
std::vector<Entry>& registry() {
  static std::vector<Entry> entries;
  return entries;
}
}  // namespace

bool register_command(const std::string& name, const std::string& description, CommandSetup setup) {
  registry().push_back({name, description, std::move(setup)});
  return true;
}

}  // namespace treerecon::cli

int main(int argc, char** argv) {
  using namespace treerecon;
  using namespace treerecon::cli;
  CLI::App app{"treerecon: 3D tree models from photos and point clouds"};
  app.set_version_flag("--version", std::string("treerecon ") + TREERECON_VERSION);
  app.require_subcommand(1);
  GlobalOptions global;
  app.add_flag("-q,--quiet", global.quiet, "No progress output on stderr")->configurable(false);
  app.add_option("--report", global.report_path, "Write per-stage seconds and metrics as JSON");

  auto& entries = registry();
  std::sort(entries.begin(), entries.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  std::map<CLI::App*, CommandBody> bodies;
  for (auto& e : entries) {
    CLI::App* sub = app.add_subcommand(e.name, e.description);
    sub->fallthrough();  // global options also after the subcommand
    bodies[sub] = e.setup(*sub);
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 1;
  }

  // The file named in an error: the exception carries it.
  try {
    for (auto& [sub, body] : bodies) {
      if (!sub->parsed()) continue;
      Progress progress(global.quiet);
      Report report;
      report.set_command(sub->get_name());
      Context ctx{global, progress, report};
      body(ctx);
      if (!global.report_path.empty()) report.write(global.report_path);
    }
  } catch (const InputError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  } catch (const IoError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  } catch (const Error& e) {
    std::fprintf(stderr, "error: %s (internal error; please report it)\n", e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "error: out of memory\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s (internal error; please report it)\n", e.what());
    return 2;
  }
  return 0;
}

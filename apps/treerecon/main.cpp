// treerecon: the command-line front end. Each subcommand lives in cmd_<verb>.cpp.
// Built twice (apps/treerecon/CMakeLists.txt, docs/cli.md): treerecon-full with every command, and
// the light treerecon (TREERECON_CLI_LIGHT) with the scan commands, which execs treerecon-full for
// the others so that a scan never loads OpenCV, Embree or OpenSSL.
#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <map>
#include <memory>
#include <set>
#include <vector>

#include <malloc.h>
#include <unistd.h>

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

#ifdef TREERECON_CLI_LIGHT
namespace {
struct FullCommand {
  const char* name;
  const char* description;
};
constexpr FullCommand kFullCommands[] = {
#include "full_commands.inc"
};

// Replaces this process by treerecon-full beside /proc/self/exe, with the same argv (argv[0] too,
// so usage lines read as before). Returns only on failure: exit code 2.
int exec_full(char** argv) {
  std::error_code ec;
  auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) {
    std::fprintf(stderr, "error: /proc/self/exe: %s (internal error; please report it)\n", ec.message().c_str());
    return 2;
  }
  const std::string full = (self.parent_path() / TREERECON_CLI_FULL_NAME).string();
  ::execv(full.c_str(), argv);
  const int err = errno;
  if (err == ENOENT) {
    std::fprintf(stderr, "error: %s: missing; this command runs %s, installed beside treerecon\n", full.c_str(),
                 TREERECON_CLI_FULL_NAME);
  } else {
    std::fprintf(stderr, "error: %s: cannot run: %s\n", full.c_str(), std::strerror(err));
  }
  return 2;
}
}  // namespace
#endif

}  // namespace treerecon::cli

int main(int argc, char** argv) {
  using namespace treerecon;
  using namespace treerecon::cli;
  // A command is one short batch run: keep freed memory for reuse instead of returning every
  // large block to the kernel (glibc mmaps blocks >= 128 KiB and unmaps them on free), because
  // each fresh page costs a fault. `image` on a 1024^2 photo: 0.57 -> 0.44 s system time,
  // 1.9 -> 1.7 s CPU. Peak memory is unchanged (the blocks are reused, not added).
  constexpr int kKeepFreedBytes = 1 << 30;
  mallopt(M_MMAP_THRESHOLD, kKeepFreedBytes);
  mallopt(M_TRIM_THRESHOLD, kKeepFreedBytes);
  CLI::App app{"treerecon: 3D tree models from photos and point clouds"};
  app.set_version_flag("--version", std::string("treerecon ") + TREERECON_VERSION);
  app.require_subcommand(1);
  GlobalOptions global;
  app.add_flag("-q,--quiet", global.quiet, "No progress output on stderr")->configurable(false);
  app.add_option("--report", global.report_path, "Write per-stage seconds and metrics as JSON");

  auto& entries = registry();
#ifdef TREERECON_CLI_LIGHT
  // The other commands, without a setup: listed with their description; their arguments
  // (--help too) are left to treerecon-full, which parses the same argv again.
  for (const auto& c : kFullCommands) entries.push_back({c.name, c.description, nullptr});
  std::set<CLI::App*> full_only;
#endif
  std::sort(entries.begin(), entries.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  std::map<CLI::App*, CommandBody> bodies;
  for (auto& e : entries) {
    CLI::App* sub = app.add_subcommand(e.name, e.description);
#ifdef TREERECON_CLI_LIGHT
    if (!e.setup) {
      sub->set_help_flag();
      sub->prefix_command();
      full_only.insert(sub);
      continue;
    }
#endif
    sub->fallthrough();  // global options also after the subcommand
    bodies[sub] = e.setup(*sub);
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
#ifdef TREERECON_CLI_LIGHT
    // `treerecon --help image` and the like: treerecon-full answers for its command.
    for (CLI::App* sub : full_only) {
      if (sub->parsed()) return exec_full(argv);
    }
#endif
    const int code = app.exit(e);
    return code == 0 ? 0 : 1;
  }
#ifdef TREERECON_CLI_LIGHT
  for (CLI::App* sub : full_only) {
    if (sub->parsed()) return exec_full(argv);
  }
#endif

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

#pragma once
// Subcommands register themselves (one cmd_<verb>.cpp each), so main.cpp stays thin.
#include <functional>
#include <string>

#include <CLI/CLI.hpp>

#include "treerecon/core/progress.h"
#include "treerecon/core/report.h"

namespace treerecon::cli {

struct GlobalOptions {
  bool quiet = false;
  std::string report_path;
};

// Runs a command with its progress and report; writes the report if --report was given.
struct Context {
  const GlobalOptions& global;
  Progress& progress;
  Report& report;
};

using CommandBody = std::function<void(Context&)>;
// `setup` adds its options to `sub` and returns the body to run when `sub` is chosen.
using CommandSetup = std::function<CommandBody(CLI::App& sub)>;

bool register_command(const std::string& name, const std::string& description, CommandSetup setup);

}  // namespace treerecon::cli

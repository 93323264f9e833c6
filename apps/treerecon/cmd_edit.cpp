// treerecon edit: applies an EDITS.json script to a skeleton (docs/skeleton.md, "Editing").
#include <cstdio>

#include "command.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/skeleton/edit.h"
#include "treerecon/skeleton/skeletonize.h"

namespace treerecon::cli {

namespace {
struct EditArgs {
  std::string input, output, edits;
};
}  // namespace

static const bool registered = register_command(
    "edit", "Apply skeleton edits (drag, bend, connect, extend, split, trim, delete) from a JSON script (docs/skeleton.md)",
    [](CLI::App& sub) {
      auto a = std::make_shared<EditArgs>();
      sub.add_option("SKELETON", a->input, "Skeleton (.json or .ply)")->required();
      sub.add_option("-o,--output", a->output, "Edited skeleton (.json or .ply)")->required();
      sub.add_option("--edits", a->edits, "Edit script EDITS.json")->required();
      return [a](Context& ctx) {
        const std::string ext = file_extension(a->output);
        if (ext != "json" && ext != "ply") throw InputError(a->output, "output must be .json or .ply");
        Skeleton in;
        {
          auto s = ctx.report.stage("read");
          in = read_skeleton(a->input);
        }
        Skeleton out;
        {
          auto s = ctx.report.stage("edit");
          out = apply_edit_file(in, a->edits);
        }
        {
          auto s = ctx.report.stage("write");
          write_skeleton(a->output, out);
        }
        report_skeleton(out, ctx.report);
        if (!ctx.global.quiet) {
          std::printf("edit: %zu nodes in, %zu out -> %s\n", in.size(), out.size(), a->output.c_str());
        }
      };
    });

}  // namespace treerecon::cli

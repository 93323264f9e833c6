#pragma once
// --box X0,Y0,X1,Y1 and --pick X,Y for the photo commands (image, volume).
#include <string>

#include "command.h"
#include "treerecon/image/mask.h"

namespace treerecon::cli {

struct MaskArgs {
  std::string box, pick;
};

void add_mask_options(CLI::App& sub, MaskArgs& args);
// Parses the options into `options` (throws InputError naming --box or --pick).
void apply_mask_options(const MaskArgs& args, MaskOptions& options);

}  // namespace treerecon::cli

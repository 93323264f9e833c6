#pragma once
// --up x|y|z|auto for the scan commands that read a tree cloud (clean, skeleton, cloud, fit):
// the pipeline works Z-up; a cloud with another up axis is turned into Z-up after reading and
// every output is turned back into the input's frame before writing (cloud/up_axis.h).
#include <string>

#include "command.h"
#include "treerecon/cloud/up_axis.h"

namespace treerecon::cli {

void add_up_option(CLI::App& sub, std::string& up);
// Checks the option's value before any work (throws InputError naming --up).
void check_up_option(const std::string& up);
// The frame of `cloud` read from `path`: --up as given, or detected for "auto" (warning when
// it is not Z). Turns `cloud` into Z-up and records input/up_axis in the report.
UpFrame turn_to_z_up(PointCloud& cloud, const std::string& up, const std::string& path, Context& ctx);

}  // namespace treerecon::cli

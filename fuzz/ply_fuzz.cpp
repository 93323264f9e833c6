// libFuzzer target: the PLY parser through all three readers (point cloud, mesh, skeleton).
// treerecon::Error is the expected outcome for bad input; anything else (crash, sanitizer
// report, another exception type) is a bug.
#include <cstddef>
#include <cstdint>

#include "io/readers.h"
#include "treerecon/core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)treerecon::io::parse_ply_point_cloud(data, size, "fuzz.ply");
  } catch (const treerecon::InputError&) {
  }
  try {
    (void)treerecon::io::parse_ply_meshes(data, size, "fuzz.ply");
  } catch (const treerecon::InputError&) {
  }
  try {
    (void)treerecon::io::parse_ply_skeleton(data, size, "fuzz.ply");
  } catch (const treerecon::InputError&) {
  }
  return 0;
}

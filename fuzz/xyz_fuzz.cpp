// libFuzzer target: the XYZ/CSV text reader, strict and with drop_non_finite.
#include <cstddef>
#include <cstdint>

#include "io/readers.h"
#include "treerecon/core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)treerecon::io::parse_xyz_point_cloud(data, size, "fuzz.xyz");
  } catch (const treerecon::InputError&) {
  }
  try {
    treerecon::ReadStats stats;
    (void)treerecon::io::parse_xyz_point_cloud(data, size, "fuzz.xyz", {.drop_non_finite = true}, &stats);
  } catch (const treerecon::InputError&) {
  }
  return 0;
}

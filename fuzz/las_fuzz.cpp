// libFuzzer target: the LAS reader.
#include <cstddef>
#include <cstdint>

#include "io/readers.h"
#include "treerecon/core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)treerecon::io::parse_las_point_cloud(data, size, "fuzz.las");
  } catch (const treerecon::InputError&) {
  }
  return 0;
}

// libFuzzer target: the LAZ decoder (header, LASzip VLR, chunk table, every item decoder),
// both into raw records and streamed into a PointCloud.
// Seeds: tests/data/laz (fuzz/run_all.sh). Every input must give records or one InputError.
#include <cstddef>
#include <cstdint>

#include "io/laz_decoder.h"
#include "io/readers.h"
#include "treerecon/core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)treerecon::io::read_las_records(data, size, "fuzz.laz");
  } catch (const treerecon::InputError&) {
  }
  try {  // the streaming path: chunks straight into the PointCloud
    (void)treerecon::io::parse_las_point_cloud(data, size, "fuzz.laz");
  } catch (const treerecon::InputError&) {
  }
  return 0;
}

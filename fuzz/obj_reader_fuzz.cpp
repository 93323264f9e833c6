// libFuzzer target: the OBJ reader (and MTL: a file named by mtllib beside it is not created, so only the OBJ parser runs). Any input must give a result or an InputError/IoError,
// never a crash, a hang or another exception.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

#include "treerecon/core/error.h"
#include "treerecon/io/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = "/tmp/treerecon-fuzz-" + std::to_string(::getpid()) + ".obj";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    (void)treerecon::read_meshes(path);
  } catch (const treerecon::InputError&) {
  } catch (const treerecon::IoError&) {
  }
  return 0;
}

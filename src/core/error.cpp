#include "treerecon/core/error.h"

namespace treerecon {

Error::Error(std::string file, std::string detail)
    : std::runtime_error(file.empty() ? detail : file + ": " + detail),
      file_(std::move(file)),
      detail_(std::move(detail)) {}

}  // namespace treerecon

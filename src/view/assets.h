#pragma once
// The page's files (HTML, JS, CSS, three.js), embedded into the binary at build time by
// cmake/TreereconViewer.cmake, so `treerecon view` needs no network and no loose files.
#include <cstddef>
#include <string>

namespace treerecon::view_assets {

struct Asset {
  const char* path;  // "/index.html", "/three/three.module.min.js", ...
  const char* data;
  std::size_t size;
  const char* mime;
};

// nullptr when no asset has this path.
const Asset* find(const std::string& path);
// All assets (for tests and the README of the build).
std::size_t count();
const Asset& at(std::size_t i);

}  // namespace treerecon::view_assets

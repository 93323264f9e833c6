# A project that uses an installed treerecon (docs/embedding.md):
#   cmake --install build/release --prefix $HOME/.local
#   cmake -S examples/embed -B /tmp/embed -DCMAKE_PREFIX_PATH=$HOME/.local && cmake --build /tmp/embed
#   /tmp/embed/embed examples/scan_small.xyz
cmake_minimum_required(VERSION 3.25)
project(treerecon_embed_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(treerecon 0.1 REQUIRED)
add_executable(embed embed.cpp)
target_link_libraries(embed PRIVATE treerecon::treerecon)

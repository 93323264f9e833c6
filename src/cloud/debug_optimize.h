#pragma once
// Included first by the cloud module's hot kernels. nanoflann and Eigen are header-only
// templates: at -O0 they run 20-50x slower, so Debug test runs on real clouds would take
// minutes. In unoptimised GCC builds this turns on -O2 for the rest of the including file
// (the tests, the CLI and other modules stay as built). No effect on optimised builds.
#if defined(__GNUC__) && !defined(__clang__) && !defined(__OPTIMIZE__)
#pragma GCC optimize("O2")
#endif

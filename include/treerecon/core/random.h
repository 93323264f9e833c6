#pragma once
// A seeded generator whose sequence is the same on every platform and standard library
// (std:: distributions are not), so the same seed gives the same bytes everywhere.
// xoshiro256** (Blackman and Vigna 2018), seeded through splitmix64.
#include <cstdint>

namespace treerecon {

class Rng {
 public:
  explicit Rng(std::uint64_t seed = 1);
  std::uint64_t next();
  // Uniform in [0, 1).
  double uniform();
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [0, n); n > 0.
  std::uint64_t below(std::uint64_t n);
  // Normal by Box-Muller (Box and Muller 1958).
  double normal(double mean = 0.0, double sd = 1.0);
  // A generator for a sub-task, independent of this one's later draws.
  Rng split();

 private:
  std::uint64_t s_[4];
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace treerecon

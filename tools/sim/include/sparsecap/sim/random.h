// Seeded randomness for the simulator that gives the same numbers with every standard library
// and on every target: std::mt19937_64 (its output is fixed by the C++ standard) with the
// distributions written out here, because std::uniform_real_distribution and
// std::normal_distribution are implementation-defined. Results can still differ in the last
// bits where std::log, std::sqrt, std::sin and std::cos round differently.
#pragma once

#include <cstdint>
#include <random>

#include "sparsecap/core/math.h"

namespace sparsecap::sim {

/// A seed for an independent stream (splitmix64 of seed + stream * golden ratio), so that
/// turning one random feature on or off does not change the numbers of the others.
std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream);

class Random {
 public:
  explicit Random(std::uint64_t seed) : engine_(seed) {}

  /// Uniform in [0, 1): the top 53 bits of one engine output times 2^-53.
  double uniform();
  /// Uniform in [lo, hi): lo + (hi - lo) * uniform().
  double uniform(double lo, double hi);
  /// Standard normal by the Box-Muller transform of two uniforms u1, u2:
  /// sqrt(-2 ln(1 - u1)) * cos(2 pi u2), and the sine partner on the next call.
  double normal();
  /// Uniform on the unit sphere: z = 2 u1 - 1, phi = 2 pi u2, (sqrt(1 - z^2) cos phi,
  /// sqrt(1 - z^2) sin phi, z).
  Vec3 unit_vector();
  /// Exponentially distributed with the given mean: -mean * ln(1 - uniform()).
  double exponential(double mean);

 private:
  std::mt19937_64 engine_;
  bool have_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace sparsecap::sim

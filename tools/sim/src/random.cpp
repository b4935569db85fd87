#include "sparsecap/sim/random.h"

#include <algorithm>
#include <cmath>

namespace sparsecap::sim {
namespace {
constexpr double kTwoPi = 6.283185307179586476925;
}

std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + (stream + 1) * 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

double Random::uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }

double Random::uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

double Random::normal() {
  if (have_spare_) {
    have_spare_ = false;
    return spare_;
  }
  const double u1 = uniform(), u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(1.0 - u1));  // 1 - u1 lies in (0, 1]
  const double phi = kTwoPi * u2;
  spare_ = r * std::sin(phi);
  have_spare_ = true;
  return r * std::cos(phi);
}

Vec3 Random::unit_vector() {
  const double z = 2.0 * uniform() - 1.0;
  const double phi = kTwoPi * uniform();
  const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
  return Vec3(static_cast<float>(r * std::cos(phi)), static_cast<float>(r * std::sin(phi)), static_cast<float>(z));
}

double Random::exponential(double mean) { return -mean * std::log(1.0 - uniform()); }

}  // namespace sparsecap::sim

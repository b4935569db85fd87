// What the libFuzzer targets share: the check that turns a broken promise into a crash libFuzzer
// reports, and the input as text.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

namespace sparsecap::fuzz {

// Aborts (a finding) unless `condition` holds.
inline void require(bool condition) {
  if (!condition) std::abort();
}

// The fuzzer's bytes as a string view (no copy; valid while the input is).
inline std::string_view input_text(const std::uint8_t* data, std::size_t size) {
  return std::string_view(reinterpret_cast<const char*>(data), size);
}

}  // namespace sparsecap::fuzz

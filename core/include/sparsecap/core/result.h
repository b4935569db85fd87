// One result enum for core and hal (Monado style): 0 is success, > 0 a non-error special case,
// < 0 an error. Functions that can fail return it and are [[nodiscard]]; core never throws.
#pragma once

#include <cstdint>

namespace sparsecap {

enum class [[nodiscard]] Result : std::int32_t {
  ok = 0,
  // ---- special, not errors (> 0)
  timeout = 1,      ///< nothing arrived in the allotted time
  no_data = 2,      ///< the call succeeded but produced nothing
  // ---- generic errors (< 0)
  invalid_argument = -1,   ///< an input violates the documented contract
  capacity_exceeded = -2,  ///< a compile-time bound (kMaxJoints, ...) would be exceeded
  not_found = -3,          ///< a named item does not exist
  io_error = -4,           ///< the operating system refused a file or device operation
  bad_hierarchy = -5,      ///< a parent index does not precede its child
};

/// True for ok and the non-error special cases.
constexpr bool succeeded(Result r) { return static_cast<std::int32_t>(r) >= 0; }
/// True for errors.
constexpr bool failed(Result r) { return static_cast<std::int32_t>(r) < 0; }

/// A short static English description of the result; never null.
const char* describe(Result r);

}  // namespace sparsecap

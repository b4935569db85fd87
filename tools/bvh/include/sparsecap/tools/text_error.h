// The error every host-side text reader (BVH, clips.tsv) and writer reports: a line number and
// a message saying what was expected and what was found.
#pragma once

#include <string>
#include <string_view>

namespace sparsecap::tools {

/// A failure in a text file. line is 1-based; 0 when the failure belongs to no line (the file
/// could not be opened or written, an option was out of range).
struct TextError {
  int line = 0;
  std::string message;

  /// "SOURCE:LINE: message", or "SOURCE: message" when line is 0; never fails.
  std::string format(std::string_view source) const;
};

}  // namespace sparsecap::tools

// The error every text reader (BVH, clips.tsv, tracker recordings) and writer reports: a line
// number and a message saying what was expected and what was found.
#pragma once

#include <string>
#include <string_view>

namespace sparsecap::platform {

/// A failure in a text file. line is 1-based; 0 when the failure belongs to no line (the file
/// could not be opened or written, an option was out of range).
struct TextError {
  int line = 0;
  std::string message;

  /// "SOURCE:LINE: message", or "SOURCE: message" when line is 0; never fails.
  std::string format(std::string_view source) const;
};

/// The token in single quotes for a message, non-printable bytes shown as '?', cut at 40
/// characters with "..."; never fails.
std::string quote_token(std::string_view token);

}  // namespace sparsecap::platform

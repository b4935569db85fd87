// Number parsing, token quoting and whole-file reading shared by the BVH and manifest readers
// (private to sparsecap_bvh).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "sparsecap/platform/text_error.h"

namespace sparsecap::tools::detail {

/// Whitespace inside a line: space, tab, CR (so CRLF and LF read alike), VT, FF.
constexpr bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }
/// Whitespace including the line feed.
constexpr bool is_space(char c) { return is_blank(c) || c == '\n'; }

/// Outcome of parsing one number token.
enum class NumberStatus : std::uint8_t {
  ok,
  not_a_number,  ///< the token is not entirely a decimal number
  not_finite,    ///< "inf", "nan" and the like
  out_of_range,  ///< too large in magnitude for the type
};

/// Parses a whole token as a decimal float (an optional leading '+' allowed). A magnitude too
/// small for float reads as a signed zero; the result is written only on ok.
NumberStatus parse_float(std::string_view token, float& out);
/// The same for double.
NumberStatus parse_double(std::string_view token, double& out);
/// Parses a whole token as a decimal integer (optional leading '+' or '-'); false on anything
/// else, including overflow.
bool parse_int64(std::string_view token, std::int64_t& out);

/// The token in single quotes for a message (platform::quote_token): non-printable bytes shown
/// as '?', cut at 40 characters with "...".
inline std::string quote(std::string_view token) { return platform::quote_token(token); }

/// ASCII case-insensitive equality.
bool iequals(std::string_view a, std::string_view b);

/// Reads a whole file into out through platform::read_text_file (a regular file of at most
/// platform::kMaxTextFileBytes; FIFOs, devices and folders refused unread); on failure returns
/// the reason (the caller names the file).
std::optional<std::string> read_whole_file(const std::filesystem::path& path, std::string& out);

}  // namespace sparsecap::tools::detail

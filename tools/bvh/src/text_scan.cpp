#include "text_scan.h"

#include "sparsecap/platform/text_file.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <system_error>

namespace sparsecap::tools::detail {
namespace {

template <class Real>
NumberStatus parse_real(std::string_view token, Real& out) {
  if (token.size() > 1 && token[0] == '+' && token[1] != '-' && token[1] != '+') token.remove_prefix(1);
  const char* const first = token.data();
  const char* const last = first + token.size();
  Real value{};
  const auto [end, ec] = std::from_chars(first, last, value, std::chars_format::general);
  if (end != last || token.empty()) return NumberStatus::not_a_number;
  if (ec == std::errc::result_out_of_range) {
    // from_chars reports underflow and overflow alike. The value underflowed when it is below 1
    // in double, or (out of range in double too) when its decimal exponent is negative.
    double wide = 0.0;
    const auto wide_ec = std::from_chars(first, last, wide, std::chars_format::general).ec;
    const bool negative_exponent =
        token.find("e-") != std::string_view::npos || token.find("E-") != std::string_view::npos;
    const bool underflow = wide_ec == std::errc{} ? std::abs(wide) < 1.0 : negative_exponent;
    if (!underflow) return NumberStatus::out_of_range;
    out = token[0] == '-' ? -Real{0} : Real{0};
    return NumberStatus::ok;
  }
  if (ec != std::errc{}) return NumberStatus::not_a_number;
  if (!std::isfinite(value)) return NumberStatus::not_finite;
  out = value;
  return NumberStatus::ok;
}

}  // namespace

NumberStatus parse_float(std::string_view token, float& out) { return parse_real(token, out); }
NumberStatus parse_double(std::string_view token, double& out) { return parse_real(token, out); }

bool parse_int64(std::string_view token, std::int64_t& out) {
  if (token.size() > 1 && token[0] == '+' && token[1] != '-' && token[1] != '+') token.remove_prefix(1);
  std::int64_t value = 0;
  const char* const last = token.data() + token.size();
  const auto [end, ec] = std::from_chars(token.data(), last, value);
  if (token.empty() || ec != std::errc{} || end != last) return false;
  out = value;
  return true;
}

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto lower = [](char c) { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c; };
    if (lower(a[i]) != lower(b[i])) return false;
  }
  return true;
}

std::optional<std::string> read_whole_file(const std::filesystem::path& path, std::string& out) {
  // The shared input check: a regular file of at most platform::kMaxTextFileBytes.
  if (const std::optional<platform::TextError> e = platform::read_text_file(path, out)) return e->message;
  return std::nullopt;
}

}  // namespace sparsecap::tools::detail

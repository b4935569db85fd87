#include "sparsecap/platform/text_error.h"

namespace sparsecap::platform {

std::string TextError::format(std::string_view source) const {
  std::string s(source);
  if (line > 0) s += ":" + std::to_string(line);
  s += ": ";
  s += message;
  return s;
}

std::string quote_token(std::string_view token) {
  constexpr std::size_t kLongest = 40;
  std::string s = "'";
  for (std::size_t i = 0; i < token.size() && i < kLongest; ++i) {
    const auto c = static_cast<unsigned char>(token[i]);
    s += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (token.size() > kLongest) s += "...";
  s += "'";
  return s;
}

}  // namespace sparsecap::platform

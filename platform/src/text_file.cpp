#include "sparsecap/platform/text_file.h"

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>

namespace sparsecap::platform {

void append_shortest_fixed(float value, std::string& out) {
  char buffer[64];  // the longest fixed float (about 48 characters) fits
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, value, std::chars_format::fixed);
  if (ec == std::errc{}) {
    out.append(buffer, end);
  } else {
    out.append(buffer, std::to_chars(buffer, buffer + sizeof buffer, value).ptr);
  }
}

void append_shortest(double value, std::string& out) {
  char buffer[64];
  out.append(buffer, std::to_chars(buffer, buffer + sizeof buffer, value).ptr);
}

std::optional<TextError> write_text_file(const std::filesystem::path& path, std::string_view text) {
  std::FILE* file = std::fopen(path.c_str(), "wb");
  if (file == nullptr) return TextError{0, "cannot create " + path.string() + ": " + std::strerror(errno)};
  const bool written = std::fwrite(text.data(), 1, text.size(), file) == text.size();
  const int saved_errno = errno;
  const bool closed = std::fclose(file) == 0;
  if (!written || !closed) {
    return TextError{0, "cannot write " + path.string() + ": " + std::strerror(written ? errno : saved_errno)};
  }
  return std::nullopt;
}

}  // namespace sparsecap::platform

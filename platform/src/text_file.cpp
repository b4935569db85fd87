#include "sparsecap/platform/text_file.h"

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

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

bool write_all(int fd, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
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

namespace {

const char* refusal_of(mode_t mode) {
  if (S_ISREG(mode)) return nullptr;
  if (S_ISDIR(mode)) return "is a directory";
  if (S_ISFIFO(mode)) return "is a FIFO";
  if (S_ISCHR(mode)) return "is a character device";
  if (S_ISBLK(mode)) return "is a block device";
  if (S_ISSOCK(mode)) return "is a socket";
  return "is not a regular file";
}

}  // namespace

InputFile open_input_file(const char* path, std::uint64_t max_bytes) {
  InputFile f;
  // O_NONBLOCK: opening a FIFO without a writer returns at once (and is refused below).
  const int fd = ::open(path, O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (fd < 0) {
    f.error_number = errno;
    return f;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    f.error_number = errno;
    ::close(fd);
    return f;
  }
  f.refusal = refusal_of(st.st_mode);
  if (f.refusal == nullptr && static_cast<std::uint64_t>(st.st_size) > max_bytes)
    f.refusal = "is larger than the limit";
  f.size = static_cast<std::uint64_t>(st.st_size);
  if (f.refusal != nullptr) {
    ::close(fd);
    return f;
  }
  // Blocking reads from here on (a regular file never blocks; the flag only mattered for open).
  (void)::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  f.fd = fd;
  return f;
}

std::optional<TextError> read_text_file(const std::filesystem::path& path, std::string& out, std::uint64_t max_bytes) {
  out.clear();
  const InputFile f = open_input_file(path.c_str(), max_bytes);
  if (f.fd < 0) {
    if (f.refusal == nullptr) return TextError{0, std::string("cannot open: ") + std::strerror(f.error_number)};
    if (std::strcmp(f.refusal, "is larger than the limit") == 0) {
      return TextError{0,
                       "is " + std::to_string(f.size) + " bytes, more than the limit of " + std::to_string(max_bytes)};
    }
    return TextError{0, std::string(f.refusal) + ": not read"};
  }
  out.resize(static_cast<std::size_t>(f.size));
  std::size_t have = 0;
  int error = 0;
  // Up to the size at open (a file growing meanwhile is read as it was), at most max_bytes.
  while (have < out.size()) {
    const ssize_t n = ::read(f.fd, out.data() + have, out.size() - have);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) error = errno;
    if (n <= 0) break;
    have += static_cast<std::size_t>(n);
  }
  ::close(f.fd);
  out.resize(have);
  if (error != 0) return TextError{0, std::string("cannot read: ") + std::strerror(error)};
  return std::nullopt;
}

}  // namespace sparsecap::platform

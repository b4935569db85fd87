#include "sparsecap/platform/mapped_file.h"

#include "sparsecap/platform/text_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>

namespace sparsecap::platform {
namespace {

// strerror_r comes in two flavours (XSI returns int, GNU returns char*); both fill or return
// a message without allocating.
[[maybe_unused]] const char* message_of(int result, const char* buffer) {
  return result == 0 ? buffer : "unknown error";
}
[[maybe_unused]] const char* message_of(const char* result, const char*) { return result; }

int advice_flag(MapOptions::Advice advice) {
  switch (advice) {
    case MapOptions::Advice::kRandom: return MADV_RANDOM;
    case MapOptions::Advice::kSequential: return MADV_SEQUENTIAL;
    case MapOptions::Advice::kWillNeed: return MADV_WILLNEED;
    case MapOptions::Advice::kNormal: break;
  }
  return MADV_NORMAL;
}

}  // namespace

MappedFile::~MappedFile() { close(); }

MappedFile::MappedFile(MappedFile&& other) noexcept { *this = std::move(other); }

MappedFile& MappedFile::operator=(MappedFile&& other) noexcept {
  if (this != &other) {
    close();
    data_ = std::exchange(other.data_, nullptr);
    size_ = std::exchange(other.size_, 0);
    open_ = std::exchange(other.open_, false);
    errno_ = other.errno_;
    message_ = other.message_;
  }
  return *this;
}

void MappedFile::set_error(int error_number) {
  errno_ = error_number;
  if (error_number == 0) {
    message_[0] = '\0';
    return;
  }
  char buffer[sizeof message_];
  buffer[0] = '\0';
  const char* text = message_of(strerror_r(error_number, buffer, sizeof buffer), buffer);
  std::strncpy(message_.data(), text, message_.size() - 1);
  message_[message_.size() - 1] = '\0';
}

Result MappedFile::open(const char* path, const MapOptions& options) {
  close();
  set_error(0);
  if (path == nullptr) return Result::invalid_argument;
  // The shared input check (text_file.h): a regular file, never a FIFO, a device or a folder.
  const InputFile input = open_input_file(path, std::numeric_limits<std::uint64_t>::max());
  if (input.fd < 0) {
    set_error(input.error_number != 0 ? input.error_number : EINVAL);
    if (input.refusal != nullptr) {
      std::strncpy(message_.data(), input.refusal, message_.size() - 1);
      message_[message_.size() - 1] = '\0';
    }
    return Result::io_error;
  }
  const int fd = input.fd;
  if (input.size > std::numeric_limits<std::size_t>::max()) {
    set_error(EFBIG);
    ::close(fd);
    return Result::capacity_exceeded;
  }
  const auto size = static_cast<std::size_t>(input.size);
  if (size == 0) {
    ::close(fd);
    open_ = true;
    return Result::ok;
  }
  int flags = MAP_PRIVATE;
#if defined(MAP_POPULATE)
  if (options.populate) flags |= MAP_POPULATE;
#endif
  void* p = ::mmap(nullptr, size, PROT_READ, flags, fd, 0);
  const int map_errno = errno;
  ::close(fd);  // the mapping keeps the file referenced
  if (p == MAP_FAILED) {
    set_error(map_errno);
    return Result::io_error;
  }
  if (options.advice != MapOptions::Advice::kNormal) {
    (void)::madvise(p, size, advice_flag(options.advice));  // a hint: failure changes nothing
  }
  data_ = static_cast<const std::byte*>(p);
  size_ = size;
  open_ = true;
  return Result::ok;
}

void MappedFile::close() {
  if (data_ != nullptr) ::munmap(const_cast<std::byte*>(data_), size_);
  data_ = nullptr;
  size_ = 0;
  open_ = false;
}

}  // namespace sparsecap::platform

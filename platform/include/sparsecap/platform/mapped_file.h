// A read-only memory mapping of a whole file (POSIX mmap), RAII, move-only.
#pragma once

#include <array>
#include <cstddef>
#include <span>

#include "sparsecap/core/result.h"

namespace sparsecap::platform {

/// How the kernel should treat a mapping.
struct MapOptions {
  /// Fault every page in at open (MAP_POPULATE): the open costs more, the first queries less.
  bool populate = false;
  /// Access pattern hint (madvise).
  enum class Advice : unsigned char { kNormal, kRandom, kSequential, kWillNeed } advice = Advice::kNormal;
};

class MappedFile {
 public:
  MappedFile() = default;
  ~MappedFile();
  MappedFile(MappedFile&& other) noexcept;
  MappedFile& operator=(MappedFile&& other) noexcept;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  /// Maps the file at path read-only (MAP_PRIVATE), closing any previous mapping first. An
  /// empty file gives an empty (but open) mapping. io_error when the file cannot be opened,
  /// measured or mapped (errno in error_number(), its text in error_message()) or is not a
  /// regular file (open_input_file: error_message() says "is a directory", "is a FIFO", ...),
  /// capacity_exceeded when it is larger than the address space, invalid_argument for a null
  /// path.
  Result open(const char* path, const MapOptions& options = {});
  /// Unmaps; bytes() becomes empty. Safe to call when nothing is mapped.
  void close();

  bool is_open() const { return open_; }
  /// The mapped bytes; page-aligned, valid until close() or destruction.
  std::span<const std::byte> bytes() const { return {data_, size_}; }
  /// errno of the last failed open(), 0 after a successful one.
  int error_number() const { return errno_; }
  /// strerror text of error_number() (a buffer inside this object; no allocation).
  const char* error_message() const { return message_.data(); }

 private:
  void set_error(int error_number);

  const std::byte* data_ = nullptr;
  std::size_t size_ = 0;
  bool open_ = false;
  int errno_ = 0;
  std::array<char, 128> message_{};
};

}  // namespace sparsecap::platform

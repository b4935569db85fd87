// What the text readers and writers (BVH takes and clips, tracker recordings, clips.tsv, show
// configs) share: exact decimal numbers, writing a whole file, and the one place every reader
// (and the blob mapping) opens its input: a regular file of bounded size, never a FIFO, a device
// or a directory (docs/conventions.md, "Input files"). Allocates (the strings), never throws.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "sparsecap/platform/text_error.h"

namespace sparsecap::platform {

/// Appends the shortest fixed-notation decimal that reads back as exactly value (the shortest
/// decimal in any notation should fixed not fit, which no finite float does). Never fails.
void append_shortest_fixed(float value, std::string& out);
/// Appends the shortest decimal that reads back as exactly value. Never fails.
void append_shortest(double value, std::string& out);

/// Creates (replaces) the file at path holding text. Fails with a line-0 TextError "cannot
/// create PATH: reason" or "cannot write PATH: reason" (the file may then hold part of text).
std::optional<TextError> write_text_file(const std::filesystem::path& path, std::string_view text);

/// Writes all size bytes of data to the file descriptor fd, retrying short writes and EINTR.
/// false (errno set) when a write fails or writes nothing; the file may then hold part of data.
bool write_all(int fd, const char* data, std::size_t size);

/// Largest text file a reader accepts by default (BVH, recordings, clips.tsv): 256 MiB.
inline constexpr std::uint64_t kMaxTextFileBytes = 256ull << 20;
/// Largest show config (TOML) `sparsecap run --config` accepts: 1 MiB.
inline constexpr std::uint64_t kMaxConfigFileBytes = 1ull << 20;

/// What open_input_file found.
struct InputFile {
  /// Open read-only descriptor (the caller closes it), -1 on failure.
  int fd = -1;
  /// Size in bytes at open.
  std::uint64_t size = 0;
  /// errno of a failed open or stat (0 when the file was refused for its type or size).
  int error_number = 0;
  /// Why it was refused ("is a directory", "is a FIFO", "is a character device", "is a block
  /// device", "is a socket", "is not a regular file", "is larger than the limit"); null when
  /// opened or when error_number says why. Static text.
  const char* refusal = nullptr;
};

/// Opens path read-only without blocking (a FIFO is refused, never waited on), checks it is a
/// regular file of at most max_bytes, and returns it positioned at 0. Never allocates; the one
/// check every reader of this project makes before reading.
InputFile open_input_file(const char* path, std::uint64_t max_bytes);

/// Reads the whole regular file at path into out (replacing it). Fails with a line-0 TextError
/// "cannot open: reason", "is a directory" (FIFO, device, ...: not read), "is N bytes, more than
/// the limit of M" or "cannot read: reason"; the caller adds the file name (TextError::format).
std::optional<TextError> read_text_file(const std::filesystem::path& path, std::string& out,
                                        std::uint64_t max_bytes = kMaxTextFileBytes);

}  // namespace sparsecap::platform

// The motion database of the board: a blob file mapped read-only, then verified, then used in
// place through a BlobView (core/blob.h). Opening allocates nothing on the heap.
#pragma once

#include "sparsecap/core/blob.h"
#include "sparsecap/core/result.h"
#include "sparsecap/platform/mapped_file.h"

namespace sparsecap::platform {

struct DatabaseOpenOptions {
  /// kFull verifies every byte; kStructure skips the per-element scans and checksums of the
  /// bulk arrays (see BlobVerifyLevel) for a faster open of an already-trusted file.
  BlobVerifyLevel verify_level = BlobVerifyLevel::kFull;
  MapOptions map{};
};

class Database {
 public:
  /// Maps and verifies the blob at path, replacing what was open. On failure nothing stays
  /// open and the result is io_error / capacity_exceeded / invalid_argument (see
  /// MappedFile::open; then out_error->found is errno and out_error->what its text, valid while
  /// this Database lives) or the verifier's blob_* error, detailed in *out_error.
  Result open(const char* path, const DatabaseOpenOptions& options = {}, BlobErrorDetail* out_error = nullptr);
  void close();

  bool is_open() const { return view_.valid(); }
  /// The verified blob; empty (valid() false) when nothing is open.
  const BlobView& view() const { return view_; }
  /// Text of the operating system's error after an io_error.
  const char* io_error_message() const { return file_.error_message(); }

 private:
  MappedFile file_;
  BlobView view_;
};

}  // namespace sparsecap::platform

#include "sparsecap/platform/database.h"

namespace sparsecap::platform {

Result Database::open(const char* path, const DatabaseOpenOptions& options, BlobErrorDetail* out_error) {
  close();
  if (out_error != nullptr) *out_error = {};
  const Result mapped = file_.open(path, options.map);
  if (failed(mapped)) {
    if (out_error != nullptr)
      *out_error = {mapped, 0, 0, 0, static_cast<std::uint64_t>(file_.error_number()), file_.error_message()};
    return mapped;
  }
  const Result verified = verify_blob(file_.bytes(), options.verify_level, &view_, out_error);
  if (failed(verified)) close();
  return verified;
}

void Database::close() {
  view_ = BlobView{};
  file_.close();
}

}  // namespace sparsecap::platform

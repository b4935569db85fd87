#include "sparsecap/core/result.h"

namespace sparsecap {

const char* describe(Result r) {
  switch (r) {
    case Result::ok: return "ok";
    case Result::timeout: return "timed out";
    case Result::no_data: return "no data";
    case Result::invalid_argument: return "invalid argument";
    case Result::capacity_exceeded: return "capacity exceeded";
    case Result::not_found: return "not found";
    case Result::io_error: return "input/output error";
    case Result::bad_hierarchy: return "parent joint does not precede its child";
    // ---- motion database blob
    case Result::blob_truncated: return "blob truncated";
    case Result::blob_bad_magic: return "not a sparsecap motion database (bad magic)";
    case Result::blob_wrong_endianness: return "blob byte order differs from this machine's";
    case Result::blob_bad_version: return "unsupported blob format version";
    case Result::blob_bad_header: return "bad blob header";
    case Result::blob_misaligned: return "blob or blob section misaligned";
    case Result::blob_bad_section_table: return "bad blob section table";
    case Result::blob_section_out_of_range: return "blob section out of range";
    case Result::blob_checksum_mismatch: return "blob checksum mismatch";
    case Result::blob_missing_section: return "required blob section missing";
    case Result::blob_unsupported_section: return "blob requires a section this reader does not know";
    case Result::blob_bad_count: return "inconsistent blob counts";
    case Result::blob_bad_value: return "bad value in blob";
    case Result::blob_bad_skeleton: return "bad skeleton in blob";
    case Result::blob_bad_tree: return "bad kd-tree in blob";
    case Result::blob_bad_permutation: return "bad point permutation in blob";
    case Result::blob_bad_clip_table:
      return "bad clip table in blob";
      // ---- end of blob block
  }
  return "unknown result";
}

}  // namespace sparsecap

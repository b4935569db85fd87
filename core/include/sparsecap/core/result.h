// One result enum for core and hal (Monado style): 0 is success, > 0 a non-error special case,
// < 0 an error. Functions that can fail return it and are [[nodiscard]]; core never throws.
#pragma once

#include <cstdint>

namespace sparsecap {

enum class [[nodiscard]] Result : std::int32_t{
    ok = 0,
    // ---- special, not errors (> 0)
    timeout = 1,  ///< nothing arrived in the allotted time
    no_data = 2,  ///< the call succeeded but produced nothing
    // ---- generic errors (< 0)
    invalid_argument = -1,   ///< an input violates the documented contract
    capacity_exceeded = -2,  ///< a compile-time bound (kMaxJoints, ...) would be exceeded
    not_found = -3,          ///< a named item does not exist
    io_error = -4,           ///< the operating system refused a file or device operation
    bad_hierarchy = -5,      ///< a parent index does not precede its child
    // ---- motion database blob (blob.h, docs/blob-format.md): -100 .. -149
    blob_truncated = -100,             ///< the buffer is shorter than the blob says it is
    blob_bad_magic = -101,             ///< not a sparsecap motion database
    blob_wrong_endianness = -102,      ///< byte order marker differs from this machine's
    blob_bad_version = -103,           ///< format major version (or a section's layout version) unknown
    blob_bad_header = -104,            ///< type sizes, file size, flags or reserved header fields wrong
    blob_misaligned = -105,            ///< the buffer or a section is not 64-byte aligned
    blob_bad_section_table = -106,     ///< duplicate, unordered or malformed section entries
    blob_section_out_of_range = -107,  ///< a section or the table lies (partly) outside the file
    blob_checksum_mismatch = -108,     ///< header, table or section bytes differ from their checksum
    blob_missing_section = -109,       ///< a required section is absent
    blob_unsupported_section = -110,   ///< a section this reader does not know is marked required
    blob_bad_count = -111,             ///< counts disagree across sections or exceed a bound
    blob_bad_value = -112,             ///< NaN, infinity, non-unit quaternion, bad name or padding
    blob_bad_skeleton = -113,          ///< joint parents, names or offsets invalid
    blob_bad_tree = -114,              ///< kd-tree child out of range, cycle, depth, or bad coverage
    blob_bad_permutation = -115,       ///< permutation and its inverse are not a bijection
    blob_bad_clip_table = -116,        ///< clips do not tile the poses, or a bad rate
                                       // ---- end of blob block
};

/// True for ok and the non-error special cases.
constexpr bool succeeded(Result r) { return static_cast<std::int32_t>(r) >= 0; }
/// True for errors.
constexpr bool failed(Result r) { return static_cast<std::int32_t>(r) < 0; }

/// A short static English description of the result; never null.
const char* describe(Result r);

}  // namespace sparsecap

// Repair of a BVH take cut by a crash or a power cut (docs/run.md, "Recording guarantee"): its
// `Frames:` count lags the complete frame lines, and a power cut can leave an incomplete last
// line. Readers that trust the count (most BVH tools) then read too few frames or fail.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>

#include "sparsecap/tools/text_error.h"

namespace sparsecap::tools {

/// What repair_bvh_take found and did.
struct BvhRepairReport {
  std::int64_t header_frame_count = 0;   ///< the count the file declared
  std::int64_t frame_lines = 0;          ///< complete frame lines, the count written
  std::uint64_t dropped_tail_bytes = 0;  ///< bytes of an incomplete last line removed
  bool changed = false;                  ///< false: the file was already consistent
  bool in_place = false;                 ///< the count field was rewritten in place (it was wide enough)
};

/// Makes the file's `Frames:` count equal its complete frame lines and drops an incomplete last
/// line, crash-safely: when the new count fits the field's width (a recorder's fixed-width
/// field always does) the tail is truncated, synced, then the field rewritten in place and
/// synced, so the file reads at every step; otherwise a repaired copy is written beside it,
/// synced and renamed over it. Fails (file unchanged) when the file cannot be read, is not a
/// BVH file the reader accepts trusting its lines, or cannot be written.
std::optional<TextError> repair_bvh_take(const std::filesystem::path& path, BvhRepairReport* out_report);

}  // namespace sparsecap::tools

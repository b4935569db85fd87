#include "sparsecap/tools/blob_retargeting.h"

#include <algorithm>
#include <cstdio>

namespace sparsecap::tools {

std::string describe_retargeting(const BlobView& view, std::size_t max_rows) {
  const std::span<const blob::RetargetRecord> records = view.retargeting();
  if (records.empty()) return "retargeting: none (every source clip had the database skeleton, or baked before 1.3)\n";
  std::size_t retargeted = 0, mapped = 0;
  float low = 1.0f, high = 1.0f, spread = 0.0f, spread_scaled = 0.0f;
  for (const blob::RetargetRecord& r : records) {
    if ((r.flags & blob::kRetargetFlagRetargeted) == 0) continue;
    ++retargeted;
    if ((r.flags & blob::kRetargetFlagThroughMap) != 0) ++mapped;
    low = std::min(low, r.scale);
    high = std::max(high, r.scale);
    spread = std::max(spread, r.bone_spread);
    spread_scaled = std::max(spread_scaled, r.bone_spread_scaled);
  }
  char line[256];
  std::snprintf(line, sizeof line,
                "retargeting: %zu of %zu source clips onto the database skeleton (%zu through the joint map), scales "
                "%.4f..%.4f, bone-length spread up to %.1f %% (%.1f %% after scaling)\n",
                retargeted, records.size(), mapped, static_cast<double>(low), static_cast<double>(high),
                100.0 * static_cast<double>(spread), 100.0 * static_cast<double>(spread_scaled));
  std::string out = line;
  const std::size_t shown = max_rows == 0 ? records.size() : std::min(records.size(), max_rows);
  std::snprintf(line, sizeof line, "  %-44s  %8s  %9s  %9s  %s\n", "source clip", "scale", "spread %", "scaled %",
                "how");
  out += line;
  for (std::size_t i = 0; i < shown; ++i) {
    const blob::RetargetRecord& r = records[i];
    const bool moved = (r.flags & blob::kRetargetFlagRetargeted) != 0;
    std::string how = !moved                                           ? "as baked (the database skeleton)"
                      : (r.flags & blob::kRetargetFlagThroughMap) != 0 ? "through the joint map"
                                                                       : "same hierarchy";
    if (r.folded_root_joints > 0)
      how += ", " + std::to_string(r.folded_root_joints) + " joint(s) above the root folded";
    std::snprintf(line, sizeof line, "  %-44s  %8.4f  %9.1f  %9.1f  %s\n", r.name.data(), static_cast<double>(r.scale),
                  100.0 * static_cast<double>(r.bone_spread), 100.0 * static_cast<double>(r.bone_spread_scaled),
                  how.c_str());
    out += line;
  }
  if (shown < records.size()) out += "  ... (" + std::to_string(records.size() - shown) + " more)\n";
  return out;
}

}  // namespace sparsecap::tools

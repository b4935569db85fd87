#include "sparsecap/platform/calibration_report.h"

#include <cstdio>

namespace sparsecap::platform {

std::string describe_arms_down_hold(const CalibrationQuality& quality) {
  if (quality.arm_pivots > 0) {
    char line[128];
    std::snprintf(line, sizeof line, "arms-down hold: %d shoulder pivot%s, swing %.1f deg, off-axis %.2f cm",
                  quality.arm_pivots, quality.arm_pivots == 1 ? "" : "s",
                  double{radians_to_degrees(quality.min_arm_swing_rad)}, 100.0 * double{quality.pivot_axis_residual_m});
    return line;
  }
  if (quality.arms_down_note[0] != '\0') return std::string("arms-down hold not used: ") + quality.arms_down_note;
  return "arms-down hold not used: none was seen before the T-pose (stand still with the arms hanging for a second "
         "first: the shoulders and the body scale are then measured)";
}

std::string describe_own_tpose(const CalibrationQuality& quality) {
  char line[160];
  std::snprintf(
      line, sizeof line,
      "own T-pose: left arm %.1f deg low, elbow %.1f deg bent; right arm %.1f deg low, elbow %.1f deg bent",
      double{radians_to_degrees(quality.arm_lowered_rad[0])}, double{radians_to_degrees(quality.elbow_bent_rad[0])},
      double{radians_to_degrees(quality.arm_lowered_rad[1])}, double{radians_to_degrees(quality.elbow_bent_rad[1])});
  return line;
}

}  // namespace sparsecap::platform

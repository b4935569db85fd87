// One line for the operator on what the calibration made of the arms-down hold (calibration.h),
// shared by `sparsecap run`, `sparsecap replay` and `sparsecap-tool eval`. Allocates.
#pragma once

#include <string>

#include "sparsecap/core/calibration.h"

namespace sparsecap::platform {

/// "arms-down hold: 2 shoulder pivots, swing 75.0 deg, off-axis 0.12 cm", or
/// "arms-down hold not used: <why>", or "" when the calibration saw no arms-down hold.
std::string describe_arms_down_hold(const CalibrationQuality& quality);

/// "own T-pose: left arm 6.1 deg low, elbow 3.0 deg bent; right arm ..." (CalibrationQuality::
/// arm_lowered_rad, elbow_bent_rad): how far the fit found the held pose from the database's.
std::string describe_own_tpose(const CalibrationQuality& quality);

}  // namespace sparsecap::platform

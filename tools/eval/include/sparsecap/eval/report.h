// Output of the accuracy benchmark: the table people read, the JSON rows scripts read, and an
// SVG plot of per-frame error.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "sparsecap/eval/evaluate.h"

namespace sparsecap::eval {

/// Prints the table of rows (methods side by side, per set and per clip) to out.
void print_table(const std::vector<EvalRow>& rows, std::FILE* out);

/// Prints, for every aggregate ("all") row, the mean rotation error (deg) and position error (cm)
/// of each body joint, named from skeleton and joints (the MetricJoints the rows were scored on).
void print_per_joint_table(const std::vector<EvalRow>& rows, const Skeleton& skeleton,
                           const std::vector<JointIndex>& body_joints, std::FILE* out);

/// The rows as a JSON list of objects with keys method, sensors, test, clip, mpjpe_cm,
/// mpjpe_rr_cm, rot_deg, mpjre_deg, ee_cm, jitter, jitter_gt, lag_frames, skate_cms,
/// time_p50_us, time_p99_us.
std::string rows_to_json(const std::vector<EvalRow>& rows);

/// An SVG line plot of the per-frame MPJPE of every per-clip row of one sensor count, one line
/// per method and clip.
std::string per_frame_error_svg(const std::vector<EvalRow>& rows, int sensors);

}  // namespace sparsecap::eval

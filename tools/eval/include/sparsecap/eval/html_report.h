// `sparsecap-tool eval --report DIR`: one self-contained HTML page of an evaluation (no file
// beside it, no network): the tables, per-frame error plots (seconds, centimetres) and the
// skeleton view playing the ground truth and each method side by side on one time line, drawn
// by the operator's console's renderer (platform/console/web/skeleton_view.js, embedded).
#pragma once

#include <string>
#include <vector>

#include "sparsecap/eval/evaluate.h"

namespace sparsecap::eval {

/// The page for rows (made with EvalRunOptions::keep_positions) of skeleton. The playback and
/// the plots show the first clip of the per-clip rows, at most kReportSeconds of it.
std::string html_report(const std::vector<EvalRow>& rows, const Skeleton& skeleton);

inline constexpr double kReportSeconds = 60.0;

}  // namespace sparsecap::eval

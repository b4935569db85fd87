#include "sparsecap/eval/report.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "sparsecap/tools/json_rows.h"

namespace sparsecap::eval {

void print_table(const std::vector<EvalRow>& rows, std::FILE* out) {
  std::fprintf(out, "%-12s %3s %-5s %-34s %7s %7s %6s %6s %6s %8s %8s %5s %5s %7s %8s %8s\n", "method", "sen", "test",
               "clip", "MPJPE", "MPJPErr", "rot", "MPJRE", "EE", "jitter", "jit_gt", "lag", "eelag", "skate", "p50_us",
               "p99_us");
  std::fprintf(out, "%-12s %3s %-5s %-34s %7s %7s %6s %6s %6s %8s %8s %5s %5s %7s %8s %8s\n", "", "", "", "", "cm",
               "cm", "deg", "deg", "cm", "m/s3", "m/s3", "frame", "frame", "cm/s", "", "");
  auto print_row = [&](const EvalRow& r) {
    const Metrics& m = r.metrics;
    std::fprintf(
        out, "%-12s %3d %-5s %-34.34s %7.2f %7.2f %6.1f %6.1f %6.2f %8.0f %8.0f %5.2f %5.2f %7.1f %8.1f %8.1f\n",
        r.method.c_str(), r.sensors, r.test.c_str(), r.clip.c_str(), m.mpjpe_cm, m.mpjpe_rr_cm, m.rot_deg, m.mpjre_deg,
        m.ee_cm, m.jitter, m.jitter_gt, m.lag_frames, m.ee_lag_frames, m.skate_cms, r.time_p50_us, r.time_p99_us);
  };
  // Aggregates first, then per clip.
  for (const EvalRow& r : rows) {
    if (r.clip == "all") print_row(r);
  }
  std::fprintf(out, "\nper clip:\n");
  for (const EvalRow& r : rows) {
    if (r.clip != "all") print_row(r);
  }
  // Ground-truth frames left out of the pose metrics, once per clip.
  std::vector<std::string> noted;
  for (const EvalRow& r : rows) {
    if (r.clip == "all" || r.metrics.corrupt_frames == 0 ||
        std::find(noted.begin(), noted.end(), r.clip) != noted.end()) {
      continue;
    }
    noted.push_back(r.clip);
    std::fprintf(out,
                 "note: %s: %zu of %zu scored frames left out of MPJPE/rot/MPJRE/EE (ground-truth head turned beyond "
                 "120 degrees)\n",
                 r.clip.c_str(), r.metrics.corrupt_frames, r.metrics.frames);
  }
}

namespace {

/// Six significant digits, as the table's readers have always had them.
double json_number(double v) { return tools::json_rounded(v, 6); }

}  // namespace

void print_per_joint_table(const std::vector<EvalRow>& rows, const Skeleton& skeleton,
                           const std::vector<JointIndex>& body_joints, std::FILE* out) {
  std::fprintf(out, "\nper joint (rotation deg / position cm), aggregate rows:\n%-12s %3s %-5s", "method", "sen",
               "test");
  for (JointIndex j : body_joints) std::fprintf(out, " %11.11s", skeleton.name(j).data());
  std::fprintf(out, "\n");
  for (const EvalRow& r : rows) {
    if (r.clip != "all") continue;
    std::fprintf(out, "%-12s %3d %-5s", r.method.c_str(), r.sensors, r.test.c_str());
    for (std::size_t b = 0; b < body_joints.size() && b < r.metrics.joint_rot_deg.size(); ++b) {
      std::fprintf(out, " %5.1f/%5.1f", r.metrics.joint_rot_deg[b], r.metrics.joint_position_cm[b]);
    }
    std::fprintf(out, "\n");
  }
}

std::string rows_to_json(const std::vector<EvalRow>& rows) {
  std::vector<tools::JsonRow> out;
  out.reserve(rows.size());
  for (const EvalRow& r : rows) {
    const Metrics& m = r.metrics;
    tools::JsonRow row;
    row["method"] = r.method;
    row["sensors"] = r.sensors;
    row["test"] = r.test;
    row["clip"] = r.clip;
    row["mpjpe_cm"] = json_number(m.mpjpe_cm);
    row["mpjpe_rr_cm"] = json_number(m.mpjpe_rr_cm);
    row["rot_deg"] = json_number(m.rot_deg);
    row["mpjre_deg"] = json_number(m.mpjre_deg);
    row["ee_cm"] = json_number(m.ee_cm);
    row["jitter"] = json_number(m.jitter);
    row["jitter_gt"] = json_number(m.jitter_gt);
    row["lag_frames"] = json_number(m.lag_frames);
    row["ee_lag_frames"] = json_number(m.ee_lag_frames);
    row["corrupt_frames"] = m.corrupt_frames;
    row["skate_cms"] = json_number(m.skate_cms);
    row["time_p50_us"] = json_number(r.time_p50_us);
    row["time_p99_us"] = json_number(r.time_p99_us);
    out.push_back(std::move(row));
  }
  return tools::json_rows_text(out);
}

std::string per_frame_error_svg(const std::vector<EvalRow>& rows, int sensors) {
  static constexpr const char* kColours[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                                             "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};
  const double width = 1200, height = 400, margin = 50;
  std::size_t frames = 1;
  float top = 1.0f;
  std::vector<const EvalRow*> plotted;
  for (const EvalRow& r : rows) {
    if (r.clip == "all" || r.sensors != sensors || r.frame_error_cm.empty()) continue;
    plotted.push_back(&r);
    frames = std::max(frames, r.frame_error_cm.size());
    for (float e : r.frame_error_cm) top = std::max(top, std::isfinite(e) ? e : 0.0f);
  }
  top = std::min(top, 40.0f);
  std::ostringstream s;
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height << "\">\n"
    << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    << "<text x=\"" << margin << "\" y=\"20\" font-family=\"sans-serif\" font-size=\"14\">per-frame MPJPE (cm), "
    << sensors << " sensors; frames of each clip after the T-pose hold</text>\n"
    << "<line x1=\"" << margin << "\" y1=\"" << height - margin << "\" x2=\"" << width - 10 << "\" y2=\""
    << height - margin << "\" stroke=\"black\"/>\n"
    << "<line x1=\"" << margin << "\" y1=\"" << margin << "\" x2=\"" << margin << "\" y2=\"" << height - margin
    << "\" stroke=\"black\"/>\n"
    << "<text x=\"5\" y=\"" << margin + 5 << "\" font-family=\"sans-serif\" font-size=\"11\">" << top << "</text>\n"
    << "<text x=\"5\" y=\"" << height - margin << "\" font-family=\"sans-serif\" font-size=\"11\">0</text>\n";
  int legend = 0;
  for (std::size_t i = 0; i < plotted.size(); ++i) {
    const EvalRow& r = *plotted[i];
    const char* colour = kColours[i % std::size(kColours)];
    s << "<polyline fill=\"none\" stroke-width=\"1\" stroke=\"" << colour << "\" points=\"";
    for (std::size_t f = 0; f < r.frame_error_cm.size(); ++f) {
      const double x = margin + (width - margin - 10) * static_cast<double>(f) / static_cast<double>(frames);
      const double e = std::min(static_cast<double>(r.frame_error_cm[f]), static_cast<double>(top));
      const double y = height - margin - (height - 2 * margin) * e / top;
      s << x << "," << y << " ";
    }
    s << "\"/>\n<text x=\"" << width - 300 << "\" y=\"" << 40 + 14 * legend++ << "\" font-family=\"sans-serif\" "
      << "font-size=\"11\" fill=\"" << colour << "\">" << r.method << " " << r.clip << "</text>\n";
  }
  s << "</svg>\n";
  return s.str();
}

}  // namespace sparsecap::eval

#include "sparsecap/console/snapshot_json.h"

#include <cmath>
#include <cstdio>

namespace sparsecap::console {
namespace {

struct Json {
  std::string out;
  bool first = true;
  void key(const char* k) {
    if (!first) out += ',';
    first = false;
    out += '"';
    out += k;
    out += "\":";
  }
  void number(const char* k, double v, const char* format = "%.4g") {
    key(k);
    char text[48];
    std::snprintf(text, sizeof(text), format, std::isfinite(v) ? v : 0.0);
    out += text;
  }
  void count(const char* k, unsigned long long v) {
    key(k);
    out += std::to_string(v);
  }
  void boolean(const char* k, bool v) {
    key(k);
    out += v ? "true" : "false";
  }
  void text(const char* k, const char* v) {
    key(k);
    out += '"';
    out += json_escape(v);
    out += '"';
  }
  void open(const char* k, char bracket) {
    if (k != nullptr)
      key(k);
    else if (!first)
      out += ',';
    out += bracket;
    first = true;
  }
  void close(char bracket) {
    out += bracket;
    first = false;
  }
};

}  // namespace

std::string json_escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += ch;
    } else if (c < 0x20) {
      char e[8];
      std::snprintf(e, sizeof(e), "\\u%04x", c);
      out += e;
    } else {
      out += ch;
    }
  }
  return out;
}

std::string snapshot_json(const ConsoleSnapshot& s, bool token_required) {
  Json j;
  j.out.reserve(8192);
  j.open(nullptr, '{');
  j.count("sequence", s.sequence);
  j.number("time_s", s.time_s, "%.3f");
  j.boolean("token_required", token_required);
  j.text("source_state", s.source_state.data());
  j.number("rate_hz", s.rate_hz, "%.1f");
  j.number("latency_ms", s.latency_ms, "%.2f");
  j.open("link", '{');
  j.count("bringups", s.bringups);
  j.count("reconnects", s.reconnects);
  j.count("watchdog_resets", s.watchdog_resets);
  j.count("link_losses", s.link_losses);
  j.count("bytes", s.bytes_received);
  j.count("parse_errors", s.parse_errors);
  j.count("resyncs", s.resyncs);
  j.count("frames", s.received);
  j.count("reconstructed", s.reconstructed);
  j.count("incomplete", s.incomplete);
  j.count("implausible", s.implausible);
  j.close('}');
  j.open("calibration", '{');
  j.text("state", s.calibration_state.data());
  j.text("text", s.calibration_text.data());
  j.text("refusal", s.refusal.data());
  j.number("hold_progress", s.hold_progress, "%.3f");
  j.number("countdown_s", s.countdown_left_s, "%.2f");
  j.count("number", static_cast<unsigned long long>(s.calibration_number));
  j.count("requests", s.calibration_requests);
  j.count("failures", s.calibration_failures);
  if (s.calibration_number > 0) {
    j.open("quality", '{');
    j.number("scale", s.scale, "%.4f");
    j.number("rms_offset_cm", s.rms_offset_cm, "%.2f");
    j.number("max_offset_cm", s.max_offset_cm, "%.2f");
    j.number("rms_offset_deg", s.rms_offset_deg, "%.2f");
    j.number("offset_cost", s.offset_cost, "%.3f");
    j.number("position_spread_mm", s.position_spread_mm, "%.2f");
    j.number("scale_spread", s.scale_spread, "%.4f");
    j.number("pivot_residual_mm", s.pivot_residual_mm, "%.2f");
    j.count("arm_pivots", static_cast<unsigned long long>(s.arm_pivots));
    j.text("arms_down_note", s.arms_down_note.data());
    j.close('}');
  }
  j.close('}');
  j.open("sensors", '[');
  for (int i = 0; i < s.sensor_count; ++i) {
    const SensorSnapshot& t = s.sensors[static_cast<std::size_t>(i)];
    j.open(nullptr, '{');
    j.text("name", t.name.data());
    j.boolean("tracked", t.tracked);
    j.number("rate_hz", t.rate_hz, "%.1f");
    j.number("age_s", t.age_s, "%.3f");
    j.number("noise_mm", t.noise_mm, "%.3f");
    j.number("noise_at_calibration_mm", t.noise_at_calibration_mm, "%.3f");
    j.count("dropouts", t.dropouts);
    j.key("position");
    char p[96];
    std::snprintf(p, sizeof(p), "[%.4f,%.4f,%.4f]", t.position[0], t.position[1], t.position[2]);
    j.out += p;
    j.close('}');
  }
  j.close(']');
  j.open("pose", '{');
  j.boolean("valid", s.pose_valid);
  j.key("joints");
  j.out += '[';
  for (int i = 0; i < s.joint_count; ++i) {
    const auto& q = s.joints[static_cast<std::size_t>(i)];
    char p[96];
    std::snprintf(p, sizeof(p), "%s[%.4f,%.4f,%.4f]", i > 0 ? "," : "", q[0], q[1], q[2]);
    j.out += p;
  }
  j.out += "],\"parents\":[";
  for (int i = 0; i < s.joint_count; ++i) {
    j.out += (i > 0 ? "," : "") + std::to_string(s.parents[static_cast<std::size_t>(i)]);
  }
  j.out += ']';
  j.close('}');
  j.open("take", '{');
  j.boolean("enabled", s.record_enabled);
  j.boolean("recording", s.recording);
  j.boolean("failing", s.record_failing);
  j.count("errno", static_cast<unsigned long long>(s.record_errno));
  j.text("name", s.take_name.data());
  j.count("frames", s.take_frames);
  j.number("duration_s", s.take_duration_s, "%.2f");
  j.count("takes", s.takes);
  j.count("recorded", s.recorded);
  j.count("record_errors", s.record_errors);
  j.close('}');
  j.open("vmc", '[');
  if (s.vmc_target[0] != '\0') {
    j.open(nullptr, '{');
    j.text("target", s.vmc_target.data());
    j.count("sent", s.streamed);
    j.count("poses", s.streamed_poses);
    j.count("errors", s.stream_errors);
    j.close('}');
  }
  j.close(']');
  j.close('}');
  j.out += '\n';
  return j.out;
}

}  // namespace sparsecap::console

#include "sparsecap/replay/recording.h"

#include "sparsecap/platform/text_file.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <sstream>
#include <system_error>

namespace sparsecap::replay {
namespace {

constexpr int kFieldCount = 10;

/// A token as messages show it.
std::string shown(std::string_view token) { return platform::quote_token(token); }

bool valid_name(std::string_view name) {
  if (name.empty() || name.size() > static_cast<std::size_t>(kMaxSensorNameLength)) return false;
  for (const char c : name) {
    const auto u = static_cast<unsigned char>(c);
    if (u <= 0x20 || u >= 0x7f || c == ',' || c == '"' || c == '\'') return false;
  }
  return true;
}

template <class Real>
bool parse_number(std::string_view field, Real& out) {
  Real value{};
  const char* last = field.data() + field.size();
  const auto [end, ec] = std::from_chars(field.data(), last, value, std::chars_format::general);
  if (field.empty() || ec != std::errc{} || end != last || !std::isfinite(value)) return false;
  out = value;
  return true;
}

bool unit_quaternion(const Quat& q) {
  const float norm = std::sqrt(q.w() * q.w() + q.x() * q.x() + q.y() * q.y() + q.z() * q.z());
  return std::isfinite(norm) && std::abs(norm - 1.0f) <= kRecordingQuaternionTolerance;
}

bool finite(const Vec3& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

platform::TextError error_at(int line, std::string message) { return {line, std::move(message)}; }

}  // namespace

int Recording::find_sensor(std::string_view name) const {
  for (std::size_t i = 0; i < sensors.size(); ++i) {
    if (sensors[i] == name) return static_cast<int>(i);
  }
  return -1;
}

RecordingReadResult read_recording(std::string_view text) {
  RecordingReadResult result;
  Recording& rec = result.recording;
  const auto fail = [&](int line, std::string message) {
    result.recording = Recording{};
    result.error = error_at(line, std::move(message));
    return std::move(result);
  };

  std::size_t pos = 0;
  int line = 0;
  std::vector<bool> seen_in_step;  // by recording sensor index
  bool have_row = false;
  double last_t = 0.0;
  while (pos < text.size() || line == 0) {
    ++line;
    const std::size_t eol = text.find('\n', pos);
    std::string_view row = text.substr(pos, eol == std::string_view::npos ? std::string_view::npos : eol - pos);
    pos = eol == std::string_view::npos ? text.size() : eol + 1;
    if (!row.empty() && row.back() == '\r') row.remove_suffix(1);

    if (line == 1) {
      if (row != kRecordingHeader) {
        return fail(1, "bad header: expected '" + std::string(kRecordingHeader) + "', found " + shown(row));
      }
      continue;
    }

    std::array<std::string_view, kFieldCount> fields{};
    int count = 0;
    std::size_t start = 0;
    for (;;) {
      const std::size_t comma = row.find(',', start);
      const std::string_view field =
          row.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
      if (count < kFieldCount) fields[static_cast<std::size_t>(count)] = field;
      ++count;
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (count != kFieldCount) {
      return fail(
          line, "expected " + std::to_string(kFieldCount) + " comma-separated fields, found " + std::to_string(count));
    }

    double t = 0.0;
    if (!parse_number(fields[0], t)) return fail(line, "t is not a finite number: " + shown(fields[0]));
    const std::string_view name = fields[1];
    if (!valid_name(name)) {
      return fail(line, "bad sensor name " + shown(name) + " (1 to " + std::to_string(kMaxSensorNameLength) +
                            " printable characters, no spaces, commas or quotes)");
    }
    static constexpr const char* kNames[kFieldCount] = {"t",  "sensor", "px", "py", "pz",
                                                        "qw", "qx",     "qy", "qz", "tracked"};
    std::array<float, 7> v{};
    for (int i = 0; i < 7; ++i) {
      const auto f = static_cast<std::size_t>(i + 2);
      if (!parse_number(fields[f], v[static_cast<std::size_t>(i)])) {
        return fail(line, std::string(kNames[f]) + " is not a finite number: " + shown(fields[f]));
      }
    }
    const std::string_view flag = fields[9];
    if (flag != "0" && flag != "1") return fail(line, "tracked must be 0 or 1, found " + shown(flag));

    RecordingSample sample;
    sample.position = Vec3(v[0], v[1], v[2]);
    sample.orientation = Quat(v[3], v[4], v[5], v[6]);
    sample.tracked = flag == "1";
    if (!unit_quaternion(sample.orientation)) {
      return fail(line, "quaternion (qw, qx, qy, qz) is not of unit length (tolerance " +
                            std::to_string(kRecordingQuaternionTolerance) + ")");
    }

    if (have_row && t < last_t) {
      std::ostringstream m;
      m.precision(17);
      m << "time goes backwards: t = " << t << " after t = " << last_t;
      return fail(line, m.str());
    }
    if (!have_row || t != last_t) {
      rec.steps.push_back(RecordingStep{t, {}});
      seen_in_step.assign(rec.sensors.size(), false);
    }
    have_row = true;
    last_t = t;

    int index = rec.find_sensor(name);
    if (index < 0) {
      index = static_cast<int>(rec.sensors.size());
      rec.sensors.emplace_back(name);
      seen_in_step.push_back(false);
    }
    if (seen_in_step[static_cast<std::size_t>(index)]) {
      std::ostringstream m;
      m.precision(17);
      m << "sensor " << shown(name) << " appears twice in the step at t = " << t;
      return fail(line, m.str());
    }
    seen_in_step[static_cast<std::size_t>(index)] = true;
    sample.sensor = index;
    rec.steps.back().samples.push_back(sample);
  }
  return result;
}

RecordingReadResult read_recording_file(const std::filesystem::path& path) {
  std::string text;
  if (std::optional<platform::TextError> e = platform::read_text_file(path, text)) {
    RecordingReadResult r;
    r.error = std::move(e);
    return r;
  }
  return read_recording(text);
}

std::optional<platform::TextError> check_recording(const Recording& recording) {
  for (std::size_t i = 0; i < recording.sensors.size(); ++i) {
    if (!valid_name(recording.sensors[i])) return error_at(0, "bad sensor name " + shown(recording.sensors[i]));
    for (std::size_t j = 0; j < i; ++j) {
      if (recording.sensors[i] == recording.sensors[j])
        return error_at(0, "duplicate sensor name " + shown(recording.sensors[i]));
    }
  }
  std::vector<bool> seen;
  for (std::size_t s = 0; s < recording.steps.size(); ++s) {
    const RecordingStep& step = recording.steps[s];
    const std::string where = "step " + std::to_string(s);
    if (!std::isfinite(step.time_s)) return error_at(0, where + ": time is not finite");
    if (s > 0 && !(step.time_s > recording.steps[s - 1].time_s)) {
      return error_at(0, where + ": time does not increase (steps must have distinct, increasing times)");
    }
    seen.assign(recording.sensors.size(), false);
    for (const RecordingSample& sample : step.samples) {
      if (sample.sensor < 0 || static_cast<std::size_t>(sample.sensor) >= recording.sensors.size()) {
        return error_at(0, where + ": sensor index " + std::to_string(sample.sensor) + " out of range");
      }
      const std::string& name = recording.sensors[static_cast<std::size_t>(sample.sensor)];
      if (seen[static_cast<std::size_t>(sample.sensor)])
        return error_at(0, where + ": sensor " + shown(name) + " twice");
      seen[static_cast<std::size_t>(sample.sensor)] = true;
      if (!finite(sample.position)) return error_at(0, where + ", sensor " + shown(name) + ": position not finite");
      if (!unit_quaternion(sample.orientation)) {
        return error_at(0, where + ", sensor " + shown(name) + ": quaternion not of unit length");
      }
    }
  }
  return std::nullopt;
}

std::vector<int> map_sensors(const Recording& recording, const SensorSet& sensor_set) {
  std::vector<int> map(static_cast<std::size_t>(sensor_set.count), -1);
  for (int i = 0; i < sensor_set.count; ++i) {
    map[static_cast<std::size_t>(i)] =
        recording.find_sensor(sensor_set.sensors[static_cast<std::size_t>(i)].name_view());
  }
  return map;
}

std::vector<TrackerFrame> to_tracker_frames(const Recording& recording, const SensorSet& sensor_set,
                                            std::uint64_t* out_rejected) {
  SampleGate gate;
  const std::vector<int> map = map_sensors(recording, sensor_set);
  std::vector<int> set_index(recording.sensors.size(), -1);
  for (std::size_t i = 0; i < map.size(); ++i) {
    if (map[i] >= 0) set_index[static_cast<std::size_t>(map[i])] = static_cast<int>(i);
  }
  std::vector<TrackerFrame> frames;
  frames.reserve(recording.steps.size());
  TrackerFrame current;
  current.sensor_count = sensor_set.count;
  for (const RecordingStep& step : recording.steps) {
    current.time_s = step.time_s;
    for (int i = 0; i < sensor_set.count; ++i) current.samples[static_cast<std::size_t>(i)].tracked = false;
    for (const RecordingSample& s : step.samples) {
      const int i = set_index[static_cast<std::size_t>(s.sensor)];
      if (i < 0) continue;
      TrackerSample& t = current.samples[static_cast<std::size_t>(i)];
      t.position = s.position;
      t.orientation = s.orientation;
      t.tracked = s.tracked;
    }
    (void)gate.apply(&current);  // a rejected sample holds the last accepted reading
    frames.push_back(current);
  }
  if (out_rejected != nullptr) *out_rejected = gate.rejected();
  return frames;
}

StepTiming step_timing(const Recording& recording) {
  StepTiming timing;
  const std::vector<RecordingStep>& steps = recording.steps;
  if (steps.size() < 2) return timing;
  std::vector<double> dt(steps.size() - 1);
  for (std::size_t i = 1; i < steps.size(); ++i) {
    dt[i - 1] = steps[i].time_s - steps[i - 1].time_s;
    if (dt[i - 1] > timing.longest_step_s) {
      timing.longest_step_s = dt[i - 1];
      timing.longest_step_end_s = steps[i].time_s;
    }
  }
  std::vector<double> sorted = dt;
  const auto middle = sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2);
  std::nth_element(sorted.begin(), middle, sorted.end());
  timing.median_step_s = *middle;
  if (sorted.size() % 2 == 0) {
    timing.median_step_s = 0.5 * (timing.median_step_s + *std::max_element(sorted.begin(), middle));
  }
  for (const double d : dt) timing.gaps += d > StepTiming::kGapFactor * timing.median_step_s ? 1 : 0;
  return timing;
}

}  // namespace sparsecap::replay

// Sensor recordings: what trackers reported, one row per sensor sample, as CSV
// (docs/recording-format.md): the format, its reader and its checks (`sparsecap replay` reads
// them on the board; tools/sim adds the writer). Allocates, reports errors as TextError with a
// line number, never throws.
//
//   t,sensor,px,py,pz,qw,qx,qy,qz,tracked
//   0,pelvis,0.1,-0.3,-0.95,0.5,-0.5,0.5,-0.5,1
//
// t in seconds; position in metres and orientation (maps the sensor's frame into the reference
// frame) in the tracker's reference frame, IS-900 convention (right-handed, X forward, Y right,
// Z down); tracked 1 or 0. Rows sharing one t form one time step, with at most one sample per
// sensor; a sensor absent from a step was not tracked in it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sparsecap/core/math.h"
#include "sparsecap/core/sample_gate.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/tracker_sample.h"
#include "sparsecap/platform/text_error.h"

namespace sparsecap::replay {

/// The header line, exactly.
inline constexpr std::string_view kRecordingHeader = "t,sensor,px,py,pz,qw,qx,qy,qz,tracked";
/// How far |q| may lie from 1 in a file.
inline constexpr float kRecordingQuaternionTolerance = 1e-3f;

/// One sample of one sensor.
struct RecordingSample {
  /// Index into Recording::sensors.
  int sensor = 0;
  /// Metres, tracker reference frame.
  Vec3 position = Vec3::Zero();
  /// Maps sensor-frame vectors into the reference frame; as written (not renormalised).
  Quat orientation = Quat::Identity();
  bool tracked = true;
};

/// The samples of one time step, in file order.
struct RecordingStep {
  double time_s = 0.0;
  std::vector<RecordingSample> samples;
};

struct Recording {
  /// Sensor names in order of first appearance: non-empty, at most kMaxSensorNameLength bytes
  /// of printable ASCII without commas, spaces or quotes, unique.
  std::vector<std::string> sensors;
  /// Strictly increasing times.
  std::vector<RecordingStep> steps;

  /// Index of the sensor with this name, or -1.
  int find_sensor(std::string_view name) const;
};

/// What read_recording returns: the recording, or the first error with its line.
struct [[nodiscard]] RecordingReadResult {
  /// Meaningful only when ok().
  Recording recording;
  std::optional<platform::TextError> error;
  bool ok() const { return !error.has_value(); }
};

/// Parses recording text (LF or CRLF; a final line without LF is accepted; blank lines are
/// errors). Fails with the 1-based line number on: a header other than kRecordingHeader, a
/// row without exactly 10 fields, a bad sensor name, a number that does not parse as a whole
/// field or is not finite, a quaternion whose norm differs from 1 by more than
/// kRecordingQuaternionTolerance, t smaller than the previous row's, a sensor twice in one
/// step, or a tracked flag other than 0 or 1.
RecordingReadResult read_recording(std::string_view text);
/// Reads the file and parses it; fails also (line 0) when it cannot be read, is not a regular
/// file (a FIFO, a device, a folder: refused unread) or is larger than
/// platform::kMaxTextFileBytes (platform::read_text_file).
RecordingReadResult read_recording_file(const std::filesystem::path& path);

/// Checks what the writer (tools/sim) needs: valid unique names, strictly increasing finite
/// times, sample sensors in range and at most once per step, finite values, quaternions within
/// tolerance. nullopt when fine (line 0 errors, the message names the step and sensor).
std::optional<platform::TextError> check_recording(const Recording& recording);

/// For each sensor of the set (set order), the index of the recording sensor with the same
/// name, or -1 when the recording does not have it.
std::vector<int> map_sensors(const Recording& recording, const SensorSet& sensor_set);

/// The recording as core tracker frames for a sensor set: one TrackerFrame per step, in set
/// order. A sensor absent from a step (or missing from the recording) is untracked there and
/// holds its last reading (identity at the origin before the first). Every step goes through
/// the shared plausibility check (core SampleGate, as live): an impossible sample (beyond the
/// tracker's range, a jump no body makes) is untracked too and holds the last accepted
/// reading; out_rejected, when given, receives how many were.
std::vector<TrackerFrame> to_tracker_frames(const Recording& recording, const SensorSet& sensor_set,
                                            std::uint64_t* out_rejected = nullptr);

/// The time steps of a recording.
struct StepTiming {
  /// Median time between consecutive steps (0 with fewer than two steps): the recording's
  /// frame time, which a pause in the recording does not change.
  double median_step_s = 0.0;
  /// Steps longer than kGapFactor median steps (dropouts, a paused recorder), and the longest
  /// step with the time it ended at.
  int gaps = 0;
  double longest_step_s = 0.0;
  double longest_step_end_s = 0.0;
  static constexpr double kGapFactor = 2.0;
};
/// Measures the steps of recording; never fails.
StepTiming step_timing(const Recording& recording);

}  // namespace sparsecap::replay

// Hands-free calibration: watches the tracker readings, step by step, for a performer holding
// the database's T-pose still, then calibrates from the averaged readings of that window
// (calibration.h). No keyboard needed: the UI shows state() and hold_progress().
//
// A step counts towards a hold when every sensor is tracked and, over the steps since the
// hold began, every sensor was still by the rule of StillnessLimits (calibration.h:
// options.thresholds.stillness; judged on a smoothed signal against the noise the smoothing
// removed, so that sway, tremor and tracker noise do not break a hold), and the mean readings
// look like a T-pose (tracker frame, Z down, so height = -z):
//   - hands level:        |h(lhand) - h(rhand)| <= max_hand_level_difference * span
//   - arms spread:        span / (h(hands) - h(feet)) within span_ratio_tolerance (relative)
//                         of the database T-pose's value (with no ankle sensors: span /
//                         (h(hands) - h(pelvis)))
//   - hands at shoulders: (h(hands) - h(feet)) / (h(pelvis) - h(feet)) within
//                         hand_height_tolerance of the database T-pose's value
//   - pelvis between the hands: horizontal distance from the hands' midpoint
//                         <= max_pelvis_off_centre * span
//   - standing: each ankle sensor below the pelvis by at least half the database's pelvis height
// where span is the horizontal distance between the hand sensors. The tolerances admit a
// performer's own T-pose (arms up to 15 degrees low, elbows bent, hands turned); the
// calibration estimates that pose (calibration.h). Hands and ankles are found by sensor name
// ("lhand", "rhand", "lankle", "rankle", the preset names); checks whose sensors the set lacks
// are skipped (a set without both hands is judged on stillness alone).
// Once the hold lasts hold_s the window is averaged and calibrated; a calibration whose quality
// fails starts a new hold.
//
// The arms-down hold (optional, calibration.h): a still window of at least hold_s in which
// both hands hang low and close to the body, with ankle sensors
//   (h(hands) - h(feet)) / (h(pelvis) - h(feet)) <= max_arms_down_hand_height and
//   span / (h(pelvis) - h(feet)) <= max_arms_down_span,
// without them h(hands) <= h(pelvis) and span <= the database T-pose's pelvis-to-hand height,
// is remembered (the newest such window, up to the ring buffer's length). When the T-pose hold
// completes, a remembered window that ended at most max_arms_down_age_s before it began is
// passed to the calibration, which measures the shoulders from it.
//
// The detector keeps the last kTPoseMaxFrames steps in a fixed ring buffer (2 s at 240 Hz); a
// hold that fills the whole buffer before hold_s counts as complete. It is about 100 KB: create
// it once at start-up (static storage or one allocation), never per frame. feed() neither
// allocates nor throws.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <span>

#include "sparsecap/core/calibration.h"
#include "sparsecap/core/limits.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/core/tracker_sample.h"

namespace sparsecap {

/// Steps the detector remembers: 2 s at 240 Hz.
inline constexpr int kTPoseMaxFrames = 480;

/// What a UI shows.
enum class TPoseState : std::uint8_t {
  kWaiting,     ///< no T-pose being held (see last_rejection())
  kHolding,     ///< a still T-pose is being held; hold_progress() tells how far
  kCalibrated,  ///< calibrated; calibration() and quality() are valid until reset()
};

/// Why the last step did not count towards a hold.
enum class TPoseRejection : std::uint8_t {
  kNone,
  kNotTracked,  ///< a sensor was not tracked
  kMoving,      ///< a sensor moved or turned beyond the stillness limits
  kHandsNotLevel,
  kArmsNotSpread,
  kHandsNotAtShoulders,
  kPelvisOffCentre,
  kNotStanding,
  kCalibrationFailed,  ///< the hold completed but quality().passed was false
  kArmsDown,           ///< a still arms-down hold, remembered for the calibration
  kNoHoldAtRequest,    ///< an on-demand calibration found no still T-pose in its time
};

/// One check's verdict on a candidate window, for messages that tell the truth: which check
/// failed, on which sensor, the value measured and the limit it broke.
struct TPoseCheck {
  TPoseRejection rejection = TPoseRejection::kNone;
  /// Set index of the sensor the check measured; -1 for a check of the whole body.
  int sensor = -1;
  float value = 0.0f;
  float limit = 0.0f;
  /// Unit of value and limit: "cm", "deg", "s" or "" (a ratio); never null.
  const char* unit = "";
  /// A static text that says more (the calibration's failed check), "" when none; never null.
  const char* detail = "";
  /// How far the window got through the checks (higher is closer to a hold); orders windows
  /// for TPoseDetector::best_check().
  int stage = 0;
};

/// Writes e.g. "the hands are not level: lhand 12.0 cm above rhand (limit 8.0 cm)" (sensor names
/// from set) into out, NUL-terminated and truncated to fit; returns the characters written
/// (0 for an empty out). For a check without a sensor or value, the describe() text alone.
int format_check(const TPoseCheck& check, const SensorSet& set, std::span<char> out);

/// A short static English description; never null.
const char* describe(TPoseRejection rejection);

struct TPoseDetectorOptions {
  /// How long the performer must hold still, seconds.
  double hold_s = 0.75;
  /// A hands-free hold is calibrated as soon as it lasts this long, or when it breaks after at
  /// least hold_s (from the window before the break): the longer window averages more of the
  /// sway. hold_progress() counts toward it.
  double preferred_hold_s = 1.5;
  /// An on-demand calibration (request_calibration) waits this long past its time for a hold.
  double on_demand_wait_s = 3.0;
  /// The longest window a hold averages: a longer hold keeps its newest max_window_s.
  double max_window_s = 2.0;
  float max_hand_level_difference = 0.15f;
  float span_ratio_tolerance = 0.4f;
  float hand_height_tolerance = 0.3f;
  float max_pelvis_off_centre = 0.4f;
  /// Remember an arms-down hold and pass it to the calibration (see above).
  bool use_arms_down_hold = true;
  float max_arms_down_hand_height = 1.15f;
  float max_arms_down_span = 1.0f;
  double max_arms_down_age_s = 10.0;
  /// Passed to the CalibrationJob run when a hold completes.
  CalibrationOptions calibration{};
  CalibrationThresholds thresholds{};
  /// true: the performer holds the T-pose on a surveyed mark (CalibrationJob::fixed_frame).
  bool use_mark = false;
  CalibrationFrame mark{};
};

class TPoseDetector {
 public:
  /// Prepares the detector for a database: its skeleton, calibration T-pose and sensor set,
  /// which must outlive the detector (it keeps pointers). Clears all state. invalid_argument
  /// when the skeleton and pose disagree, the set is empty or names a missing joint, or an
  /// option is not positive and finite.
  Result init(const Skeleton* skeleton, const Pose* calibration_pose, const SensorSet* sensor_set,
              const TPoseDetectorOptions& options = {});
  /// Further candidate T-poses (BlobView::load_calibration_pose with index >= 1), which must
  /// outlive the detector: a completed hold is calibrated against calibration_pose and each of
  /// these, and the calibration with the smallest fitted mounting offsets (CalibrationQuality::
  /// offset_cost) that passes its checks wins. Call after init(); an empty span clears them.
  /// invalid_argument before init() or for a pose of another joint count.
  Result set_alternative_poses(std::span<const Pose> poses);
  /// Which pose the calibration used: 0 = calibration_pose, i >= 1 = alternative i - 1.
  int calibration_pose_index() const { return pose_index_; }

  /// Feeds one time step: a reading of every sensor of the set, set order. Returns ok, or
  /// invalid_argument (the step is ignored) before init(), for a wrong sample count, or a time
  /// earlier than the previous step's or not finite. Once calibrated, steps are ignored until
  /// reset().
  Result feed(double time_s, std::span<const TrackerSample> samples);

  /// Forgets every step and the calibration; state() becomes kWaiting.
  void reset();

  /// Calibrate on demand (a countdown, `replay --calibrate-at`): forgets every step and the
  /// calibration, then ignores holds that end before at_time_s. The first still T-pose window
  /// of at least hold_s that ends at or after at_time_s and no later than at_time_s +
  /// on_demand_wait_s is calibrated, with every check of a hands-free hold. When
  /// arms_down_at_s is finite, only an arms-down window that contains that time is passed to
  /// the calibration. Past the wait without a calibration, the request ends with
  /// last_rejection() == kNoHoldAtRequest (best_check() says why) and the detector watches for
  /// hands-free holds again. invalid_argument before init() or for a non-finite at_time_s.
  Result request_calibration(double at_time_s, double arms_down_at_s = std::numeric_limits<double>::quiet_NaN());
  /// True from request_calibration() until the request calibrated or timed out.
  bool calibration_requested() const { return requested_; }
  double requested_time_s() const { return request_time_s_; }

  TPoseState state() const { return state_; }
  TPoseRejection last_rejection() const { return rejection_; }
  /// The last step's failing check in full (rejection kNone while holding or calibrated).
  const TPoseCheck& last_check() const { return last_check_; }
  /// The failing check of the best candidate window since init(), reset() or
  /// request_calibration(): the window that got furthest through the checks (ties: the one
  /// closest to its limit). What a "no hold found" message reports.
  const TPoseCheck& best_check() const { return best_check_; }
  /// Held time / preferred_hold_s, in [0, 1]; 1 once calibrated.
  float hold_progress() const { return progress_; }
  /// The averaged window of the last completed hold (valid once a hold completed).
  const TPoseSamples& tpose_samples() const { return samples_; }
  /// The calibration and its quality from the last completed hold (valid once a hold completed;
  /// the calibration is in use only in kCalibrated).
  const Calibration& calibration() const { return calibration_; }
  const CalibrationQuality& quality() const { return quality_; }
  /// True when an arms-down hold is remembered; arms_down_samples() is then its window.
  /// quality().arm_pivots tells whether the calibration used it.
  bool has_arms_down() const { return has_arms_down_; }
  const TPoseSamples& arms_down_samples() const { return arms_down_; }

 private:
  /// Mean-based checks of the hold window; rejection kNone when it looks like a T-pose.
  TPoseCheck check_geometry(const TPoseSamples& window) const;
  /// StillnessLimits on every sensor: the sensor furthest beyond its limit, or kNone.
  TPoseCheck check_stillness(const TPoseSamples& window) const;
  /// The step at time_s did not count: waiting with why (noted), the hold kept to its newest
  /// keep frames; an on-demand request past its wait ends with kNoHoldAtRequest. Returns ok.
  Result reject(const TPoseCheck& why, int keep, double time_s);
  /// Sets last_check_ and keeps best_check_.
  void note_check(const TPoseCheck& check);
  /// True when the hold window shows both hands hanging low and close to the body.
  bool is_arms_down(const TPoseSamples& window) const;
  /// The frames of the current hold as one or two contiguous spans of the ring buffer.
  void hold_spans(std::span<const TrackerFrame>* first, std::span<const TrackerFrame>* second) const;
  /// The count frames that end skip_newest frames before the newest, as one or two spans.
  void window_spans(int skip_newest, int count, std::span<const TrackerFrame>* first,
                    std::span<const TrackerFrame>* second) const;
  /// Calibrates from a complete hold window (every candidate T-pose); kCalibrated, or waiting
  /// with kCalibrationFailed.
  Result calibrate_from(const TPoseSamples& window, double time_s);

  const Skeleton* skeleton_ = nullptr;
  const Pose* calibration_pose_ = nullptr;
  std::span<const Pose> alternatives_{};
  int pose_index_ = 0;
  const SensorSet* sensor_set_ = nullptr;
  TPoseDetectorOptions options_{};
  // Sensor roles by name; -1 when absent.
  int lhand_ = -1, rhand_ = -1, lankle_ = -1, rankle_ = -1;
  // Database T-pose reference ratios (see the checks above).
  float span_ratio_ = 0.0f;
  float hand_height_ratio_ = 0.0f;
  float pelvis_height_ = 0.0f;
  float pelvis_to_hands_ = 0.0f;  // database T-pose: h(hands) - h(pelvis)

  std::array<TrackerFrame, kTPoseMaxFrames> ring_{};
  int head_ = 0;   // index of the next slot to write
  int count_ = 0;  // frames held, <= kTPoseMaxFrames
  int hold_ = 0;   // frames of the current hold (the newest hold_ frames), 0 when none
  bool have_time_ = false;
  double last_time_s_ = 0.0;

  TPoseState state_ = TPoseState::kWaiting;
  TPoseRejection rejection_ = TPoseRejection::kNone;
  float progress_ = 0.0f;
  TPoseCheck last_check_{};
  TPoseCheck best_check_{};
  bool requested_ = false;
  double request_time_s_ = 0.0;
  double request_arms_down_s_ = 0.0;
  TPoseSamples samples_{};
  TPoseSamples arms_down_{};
  bool has_arms_down_ = false;
  Calibration calibration_{};
  CalibrationQuality quality_{};
};

}  // namespace sparsecap

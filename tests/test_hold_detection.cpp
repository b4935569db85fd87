// Holds that real people hold, and no hold in motion (issue: calibration on real performers).
//
//   - The realistic performer (tools/sim: noise per axis, postural sway, hand tremor, the
//     performer's own T-pose) at the limits the product promises is calibrated by the detector
//     in every seed, hands-free and on demand, and the calibration lands close to the truth.
//   - Over the motion frames of every shared cmu-daz clip, with that noise, the detector never
//     completes a hold (zero false holds).
//   - Every conformance recording of ../shared/recordings (an independent simulator) calibrates
//     with the product's defaults.
// Needs ../shared (skipped with a message without it).
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <string>
#include <vector>

#include "calibration_test_support.h"
#include "shared_database_support.h"
#include "sparsecap/bake/bake.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/eval/recordings.h"
#include "sparsecap/replay/recording.h"
#include "sparsecap/replay/session.h"
#include "sparsecap/sim/sensor_simulator.h"
#include "sparsecap/tools/clip_manifest.h"
#include "test_support.h"

using namespace sparsecap;

namespace {

using Database = test::SharedDatabase;

// 14_04 (whose T-pose is subject 135's to 1 mm) and 88_01 (another family T-pose): enough for
// the detector and the calibration, which need the skeleton and the candidate T-poses.
const Database& database() {
  static const Database db = test::bake_shared_database({"cmu-daz/014/14_04.bvh", "cmu-daz/088/88_01.bvh"});
  return db;
}

const sim::SimulationSource& performer() { return test::shared_performer(); }

/// The realistic performer at the limits: 3 mm per axis and 1 degree of noise, 1.5 cm of sway
/// at the pelvis (3 cm at the hands), 2 mm of tremor, and the arms of the performer's own
/// T-pose up to own_deg off the database's.
sim::SimulationOptions realistic(std::uint64_t seed, float own_deg) {
  sim::SimulationOptions o;
  o.seed = seed;
  o.position_noise_m = 0.003f;
  o.noise_per_axis = true;
  o.rotation_noise_rad = degrees_to_radians(1.0f);
  o.sway_m = 0.015f;
  o.tremor_m = 0.002f;
  o.own_tpose_rad = degrees_to_radians(own_deg);
  return o;
}

std::vector<TrackerFrame> frames_of(const sim::Simulation& s, const SensorSet& set) {
  return sim::to_tracker_frames(s.recording, set);
}

/// One simulated take of source with options, fed to a freshly initialised detector until it
/// calibrates or the take ends.
struct DetectedTake {
  sim::Simulation simulation;
  std::vector<TrackerFrame> frames;
  int calibrated_at = -1;  ///< the frame the detector calibrated at (test::feed_until_calibrated)
  std::string why;         ///< the detector's best check, formatted (the rejection text)
};

DetectedTake detect(TPoseDetector& detector, const Database& db, const sim::SimulationSource& source,
                    const sim::SimulationOptions& options) {
  DetectedTake take{
      sim::simulate(source.skeleton, &*source.tpose, source.motion, source.rate_hz, db.set, options), {}, -1, {}};
  take.frames = frames_of(take.simulation, db.set);
  REQUIRE(detector.init(&db.skeleton, &db.tpose, &db.set) == Result::ok);
  take.calibrated_at = test::feed_until_calibrated(detector, take.frames);
  std::array<char, 240> why{};
  (void)format_check(detector.best_check(), db.set, why);
  take.why = why.data();
  return take;
}

}  // namespace

TEST_CASE("the realistic performer calibrates: noise per axis, sway, tremor, own T-pose up to 15 degrees") {
  if (!test::have_shared_mocap()) {
    MESSAGE("skipped: ../shared/mocap not found");
    return;
  }
  const Database& db = database();
  static TPoseDetector detector;  // ~100 KB: not on the stack
  double worst_joint_cm = 0.0, sum_joint_cm = 0.0;
  int trials = 0;
  for (const float own : {0.0f, 10.0f, 15.0f}) {
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      for (const bool arms_down : {false, true}) {
        sim::SimulationOptions o = realistic(seed * 17 + static_cast<std::uint64_t>(own), own);
        o.arms_down_hold_s = arms_down ? 2.0 : 0.0;
        const DetectedTake take = detect(detector, db, performer(), o);
        const sim::Simulation& s = take.simulation;
        const std::vector<TrackerFrame>& frames = take.frames;
        const int at = take.calibrated_at;
        const std::string context = "own T-pose " + std::to_string(own) + " deg, seed " + std::to_string(o.seed) +
                                    (arms_down ? ", arms down first" : "") + ": " + take.why;
        INFO(context);
        REQUIRE(detector.state() == TPoseState::kCalibrated);
        // Within the T-pose hold, not in the motion.
        CHECK(at >= s.truth.tpose_hold_start_step());
        CHECK(at < s.truth.tpose_hold_start_step() + s.truth.hold_steps + s.truth.transition_steps);
        const test::JointError e =
            test::joint_error(detector.calibration(), s, frames, static_cast<std::size_t>(s.truth.motion_start_step()));
        worst_joint_cm = std::max(worst_joint_cm, double{e.max_cm});
        sum_joint_cm += e.mean_cm;
        ++trials;
      }
    }
  }
  MESSAGE("realistic performer: " << trials << " of " << trials << " calibrated; sensor joint error mean "
                                  << sum_joint_cm / trials << " cm, worst " << worst_joint_cm << " cm");
  // The hands' own-pose estimate leaves a few centimetres (a static hold cannot tell the arm's
  // pose from the mounting offset); a pose left unestimated costs 10 cm and more.
  CHECK(sum_joint_cm / trials < 5.0);
}

TEST_CASE("a performer whose own T-pose is 15 degrees off calibrates on every test clip") {
  if (!test::have_shared_mocap()) {
    MESSAGE("skipped: ../shared/mocap not found");
    return;
  }
  // The dev split's clips at the issue's limit (arms 7.5-15 degrees low, elbows bent as much),
  // without an arms-down hold: the narrow own-pose prior alone pushed the rest of such a pose
  // into the offsets and the scale, and failed the pair-scale check on some of them.
  const Database& db = database();
  static TPoseDetector detector;
  int trials = 0, wide = 0;
  double sum_joint_cm = 0.0;
  for (const char* clip : {"cmu-daz/135/martial_06.bvh", "cmu-daz/salsa-060-061/salsa_07.bvh",
                           "cmu-daz/salsa-060-061/salsa_22.bvh", "cmu-daz/088/88_11.bvh"}) {
    const tools::ClipManifestResult m = tools::read_clip_manifest(test::mocap_dir() / "clips.tsv");
    REQUIRE(m.ok());
    const tools::ClipManifestEntry* entry = m.manifest.find(clip);
    REQUIRE(entry != nullptr);
    const sim::SimulationSource source =
        sim::load_simulation_source(test::mocap_dir() / clip, entry->metres_per_unit(), entry->true_fps, true);
    REQUIRE(source.tpose.has_value());
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      const sim::SimulationOptions o = realistic(seed * 31, 15.0f);
      const DetectedTake take = detect(detector, db, source, o);
      const sim::Simulation& s = take.simulation;
      const std::string context = std::string(clip) + ", seed " + std::to_string(o.seed) + ": " + take.why;
      INFO(context);
      CHECK(detector.state() == TPoseState::kCalibrated);
      if (detector.state() != TPoseState::kCalibrated) continue;
      ++trials;
      const CalibrationQuality& q = detector.quality();
      const double lowered = radians_to_degrees(std::max(q.arm_lowered_rad[0], q.arm_lowered_rad[1]));
      if (lowered > 6.0) ++wide;
      sum_joint_cm += test::joint_error(detector.calibration(), s, take.frames,
                                        static_cast<std::size_t>(s.truth.motion_start_step()))
                          .mean_cm;
    }
  }
  MESSAGE(trials << " of 12 calibrated; " << wide
                 << " with an arm estimated more than 6 degrees low; sensor joint error "
                 << sum_joint_cm / std::max(trials, 1) << " cm");
  // The wide hypothesis of the mixture prior (CalibrationOptions::own_tpose_wide_rms_rad) sees
  // the lowered arms in most trials; a single 5-degree prior saw them in 3 of 12.
  CHECK(wide >= 9);
  CHECK(sum_joint_cm / std::max(trials, 1) < 3.3);  // 3.54 cm with the single prior
}

TEST_CASE("on demand: the still window at the requested time, and a truthful reason when there is none") {
  if (!test::have_shared_mocap()) {
    MESSAGE("skipped: ../shared/mocap not found");
    return;
  }
  const Database& db = database();
  static TPoseDetector detector;
  sim::SimulationOptions o = realistic(5, 10.0f);
  o.tpose_hold_s = 3.0;
  const sim::Simulation s =
      sim::simulate(performer().skeleton, &*performer().tpose, performer().motion, performer().rate_hz, db.set, o);
  const std::vector<TrackerFrame> frames = frames_of(s, db.set);
  const double hold_end_s =
      static_cast<double>(s.truth.tpose_hold_start_step() + s.truth.hold_steps) / performer().rate_hz;

  // Asked for 2 s into the 3 s hold: calibrated at 2 s, not at the hands-free 0.75 s.
  REQUIRE(detector.init(&db.skeleton, &db.tpose, &db.set) == Result::ok);
  REQUIRE(detector.request_calibration(2.0) == Result::ok);
  CHECK(detector.calibration_requested());
  const int at = test::feed_until_calibrated(detector, frames);
  REQUIRE(detector.state() == TPoseState::kCalibrated);
  CHECK_FALSE(detector.calibration_requested());
  CHECK(frames[static_cast<std::size_t>(at)].time_s == doctest::Approx(2.0).epsilon(0.01));

  // Asked for a time in the motion: no hold within the wait; the request ends and says why.
  REQUIRE(detector.init(&db.skeleton, &db.tpose, &db.set) == Result::ok);
  const double in_motion = hold_end_s + 3.0;
  REQUIRE(detector.request_calibration(in_motion) == Result::ok);
  int first_hands_free = -1;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    (void)detector.feed(frames[k].time_s, {frames[k].samples.data(), static_cast<std::size_t>(frames[k].sensor_count)});
    if (!detector.calibration_requested()) {
      first_hands_free = static_cast<int>(k);
      break;
    }
    REQUIRE(detector.state() != TPoseState::kCalibrated);  // the T-pose hold before the time is not taken
  }
  REQUIRE(first_hands_free >= 0);
  CHECK(detector.last_rejection() == TPoseRejection::kNoHoldAtRequest);
  CHECK(frames[static_cast<std::size_t>(first_hands_free)].time_s >
        in_motion + TPoseDetectorOptions{}.on_demand_wait_s - 0.05);
  std::array<char, 200> why{};
  CHECK(format_check(detector.best_check(), db.set, why) > 0);
  MESSAGE("no hold in motion: " << std::string(why.data()));
  CHECK(detector.best_check().rejection != TPoseRejection::kNone);
}

TEST_CASE("no false hold in the motion of any shared cmu-daz clip") {
  if (!test::have_shared_mocap()) {
    MESSAGE("skipped: ../shared/mocap not found");
    return;
  }
  const Database& db = database();
  const tools::ClipManifestResult m = tools::read_clip_manifest(test::mocap_dir() / "clips.tsv");
  REQUIRE(m.ok());
  static TPoseDetector detector;
  int clips = 0;
  std::size_t steps = 0;
  int false_holds = 0;
  std::string where;
  for (const tools::ClipManifestEntry& e : m.manifest.clips) {
    if (e.family() != "cmu-daz") continue;
    const sim::SimulationSource source =
        sim::load_simulation_source(e.file, e.metres_per_unit(), e.true_fps, e.frame0_is_tpose);
    if (!source.skeleton.same_structure(db.skeleton, 1.0f)) continue;  // same joints and parents
    // The motion alone (no hold), at 60 Hz, with the realistic noise.
    sim::SimulationOptions o = realistic(static_cast<std::uint64_t>(clips) + 100, 0.0f);
    o.tpose_hold_s = 0.0;
    o.sway_m = o.tremor_m = 0.0f;
    std::vector<Pose> motion;
    const double step = source.rate_hz / 60.0;
    for (double f = 0.0; f < static_cast<double>(source.motion.size()); f += step) {
      motion.push_back(source.motion[static_cast<std::size_t>(f)]);
    }
    const sim::Simulation s = sim::simulate(source.skeleton, nullptr, motion, 60.0, db.set, o);
    const std::vector<TrackerFrame> frames = frames_of(s, db.set);
    REQUIRE(detector.init(&db.skeleton, &db.tpose, &db.set) == Result::ok);
    for (const TrackerFrame& f : frames) {
      (void)detector.feed(f.time_s, {f.samples.data(), static_cast<std::size_t>(f.sensor_count)});
      if (detector.state() == TPoseState::kCalibrated) {
        ++false_holds;
        where += " " + e.path + "@" + std::to_string(f.time_s) + "s";
        REQUIRE(detector.init(&db.skeleton, &db.tpose, &db.set) == Result::ok);
      }
    }
    steps += frames.size();
    ++clips;
  }
  MESSAGE("motion of " << clips << " cmu-daz clips, " << steps << " steps at 60 Hz: " << false_holds << " false holds"
                       << where);
  CHECK(clips >= 50);
  CHECK(false_holds == 0);
}

TEST_CASE("every conformance recording calibrates with the defaults") {
  if (!test::have_shared_mocap()) {
    MESSAGE("skipped: ../shared not found");
    return;
  }
  const std::filesystem::path tsv = test::shared_dir() / "recordings" / "recordings.tsv";
  REQUIRE(std::filesystem::exists(tsv));
  const Database& db = database();
  const std::vector<eval::ConformanceRecording> recordings = eval::read_conformance_recordings(tsv);
  CHECK(recordings.size() >= 8);
  int calibrated = 0;
  for (const eval::ConformanceRecording& r : recordings) {
    const replay::RecordingReadResult read = replay::read_recording_file(r.file);
    REQUIRE(read.ok());
    std::string why;
    const auto session = replay::calibrate_session(db.view, replay::to_tracker_frames(read.recording, db.set), &why);
    const std::string context = r.name + ": " + why;
    INFO(context);
    CHECK(session.has_value());
    if (!session) continue;
    ++calibrated;
    // From the T-pose hold: at the latest when the motion that ends it begins.
    CHECK(session->calibrated_at_s <= r.motion_start_s + 0.25);
    CHECK(session->quality.passed);
  }
  MESSAGE(calibrated << " of " << recordings.size() << " conformance recordings calibrated");
}

TEST_CASE("the conformance scoring's end-effector breakdown is the EE it reports") {
  if (!test::have_shared_mocap()) {
    MESSAGE("skipped: ../shared not found");
    return;
  }
  const std::vector<eval::ConformanceRecording> recordings =
      eval::read_conformance_recordings(test::shared_dir() / "recordings" / "recordings.tsv");
  const auto quiet = std::find_if(recordings.begin(), recordings.end(),
                                  [](const eval::ConformanceRecording& r) { return r.name == "martial_03-quiet"; });
  REQUIRE(quiet != recordings.end());
  eval::EvalRunOptions options;
  options.methods = {ReconstructionMethod::kKernelCca};
  const eval::RecordingResult result = eval::evaluate_recording(database().view, *quiet, options);
  REQUIRE(result.calibrated);
  REQUIRE(result.rows.size() == 1);
  // Hands and ankles: one entry each, whose mean lengths average to the row's EE (the clip has no
  // head-flipped frame, so both see the same steps).
  REQUIRE(result.end_effector_bias.size() == 4);
  double mean_length = 0.0;
  for (const eval::EndEffectorBias& b : result.end_effector_bias) {
    INFO(b.joint);
    CHECK(b.rms_cm >= b.mean_length_cm - 1e-9);
    CHECK(b.mean_length_cm >= static_cast<double>(b.mean_in_joint_cm.norm()) - 1e-4);
    CHECK(b.mean_length_cm > 0.0);
    mean_length += b.mean_length_cm / 4.0;
  }
  CHECK(mean_length == doctest::Approx(result.rows[0].metrics.ee_cm).epsilon(1e-4));
  // With the limbs pinned to the sensors, the error is mostly the mounting offsets' (constant in
  // the joint's frame): the mean in the joint frame carries most of it for the hands.
  for (const eval::EndEffectorBias& b : result.end_effector_bias) {
    if (b.joint.find("Hand") == std::string::npos) continue;
    INFO(b.joint);
    CHECK(static_cast<double>(b.mean_in_joint_cm.norm()) > 0.5 * b.rms_cm);
  }
}

// Calibration and T-pose detection on real clips through the sensor simulator: a performer
// (cmu-daz/135/martial_04.bvh, T-pose at frame 0) wears five trackers with mounting offsets,
// noise, a body scale of 0.9, 1.0 or 1.1 and a random room placement; the detector finds the
// T-pose in the readings and calibrates against the database's T-pose (a blob baked from
// cmu-daz/014/14_04.bvh, whose frame-0 T-pose is the same as subject 135's to 1 mm).
//
// What is compared, and why (docs/conventions.md, "Calibration and the tracker frame"):
//   - joint errors: a calibrated reading (database size, calibrated model frame) against the
//     simulator's true joint mapped through the known T_tracker_model, then the calibration's
//     own T_model_tracker and 1 / s. This error is exactly the error of the recovered mounting
//     offset, rotated with the sensor, plus noise.
//   - offsets and scale against the injected ones.
// One T-pose leaves yaw, 3-D translation and scale unobservable against the offsets (see
// calibration.h). So offsets and scale are checked twice: given the true shared frame (the
// part the T-pose determines: within 1 cm and 1 degree), and fully fitted (the part it cannot:
// bounded by the prior-weighted fit, measured over many seeds and printed).
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "calibration_test_support.h"
#include "shared_database_support.h"
#include "sparsecap/bake/bake.h"
#include "sparsecap/bake/motion_ops.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/calibration.h"
#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/eval/evaluate.h"
#include "sparsecap/eval/simulated_take.h"
#include "sparsecap/sim/recording.h"
#include "sparsecap/sim/sensor_simulator.h"
#include "sparsecap/tools/clip_manifest.h"
#include "test_support.h"

using namespace sparsecap;

namespace {

using Database = test::SharedDatabase;

const Database& database() {
  static const Database db = test::bake_shared_database({"cmu-daz/014/14_04.bvh"});
  return db;
}

const sim::SimulationSource& performer() { return test::shared_performer(); }

sim::Simulation simulate(const sim::SimulationOptions& options, const sim::SimulationSource& source = performer(),
                         const Database& db = database()) {
  REQUIRE(source.skeleton.same_structure(db.skeleton, 1e-4f));
  return sim::simulate(source.skeleton, source.tpose ? &*source.tpose : nullptr, source.motion, source.rate_hz, db.set,
                       options);
}

/// The recording through the CSV writer and reader, as the system would replay it.
std::vector<TrackerFrame> through_csv(const sim::Simulation& s, const SensorSet& set) {
  std::string text;
  REQUIRE_FALSE(sim::write_recording(s.recording, text).has_value());
  const sim::RecordingReadResult read = sim::read_recording(text);
  REQUIRE(read.ok());
  return sim::to_tracker_frames(read.recording, set);
}

/// The shared frame that maps the performer's true T-pose onto the database T-pose (as the
/// calibration places it, on the floor): psi undoes the room yaw, s is the body scale, and b
/// puts the true pelvis joint on the database's. Also returns how well the other joints then
/// agree (the two T-poses are not bit-identical).
CalibrationFrame true_frame(const sim::Simulation& s, const Database& db, float* out_worst_mismatch_m) {
  std::vector<Transform> world(static_cast<std::size_t>(db.skeleton.joint_count()));
  REQUIRE(ForwardKinematicsJob{&db.skeleton, &db.tpose, world}.run() == Result::ok);
  float lowest = 1e9f;
  for (JointIndex j = 0; j < db.skeleton.joint_count(); ++j) {
    lowest = std::min(lowest, world[static_cast<std::size_t>(j)].translation.y());
    if (db.skeleton.has_end_site(j)) {
      lowest = std::min(lowest, end_site_position(db.skeleton, j, world[static_cast<std::size_t>(j)]).y());
    }
  }
  CalibrationFrame f;
  f.facing_yaw_rad = -s.truth.room.yaw_rad;
  f.scale = s.truth.body_scale;
  const Quat model_from_tracker =
      Quat(Eigen::AngleAxisf(f.facing_yaw_rad, Vec3::UnitY())) * is900_from_model_axes().conjugate();
  const auto database_joint = [&](int i) -> Vec3 {
    return world[static_cast<std::size_t>(db.set.sensors[static_cast<std::size_t>(i)].joint)].translation +
           Vec3(0.0f, -lowest, 0.0f);
  };
  const auto true_joint = [&](int i) -> Vec3 {
    return model_from_tracker *
           (s.truth.tracker_from_model * s.truth.sensor_joints[0][static_cast<std::size_t>(i)].translation);
  };
  f.translation = f.scale * database_joint(0) - true_joint(0);
  float worst = 0.0f;
  for (int i = 1; i < db.set.count; ++i) {
    worst = std::max(worst, (true_joint(i) + f.translation - f.scale * database_joint(i)).norm());
  }
  *out_worst_mismatch_m = worst;
  return f;
}

struct Trial {
  bool calibrated = false;
  int calibrated_at = -1;
  Calibration calibration{};
  CalibrationQuality quality{};
  test::OffsetError offsets{};
  float scale_error_percent = 0.0f;
  test::JointError joints{};          // later frames, fully fitted calibration
  test::OffsetError gauge_offsets{};  // offsets given the true shared frame
  test::JointError gauge_joints{};
};

/// One run: simulate, replay through the CSV, detect, calibrate, compare. max_mismatch_m bounds
/// how far the performer's T-pose may lie from the database's (see true_frame).
/// This simulator's performer holds the database's T-pose exactly (sim::SimulationOptions::
/// own_tpose_rad = 0), and these trials tell the calibration so: no own-pose estimate
/// (CalibrationOptions::own_tpose_rms_rad = 0), which is what makes the exactness below
/// reachable. test_hold_detection runs the default, a real performer's own T-pose.
TPoseDetectorOptions exact_tpose_options() {
  TPoseDetectorOptions o;
  o.calibration.own_tpose_rms_rad = 0.0f;
  return o;
}

Trial run_trial(const sim::SimulationOptions& options, const Database& db = database(), float max_mismatch_m = 0.003f,
                const TPoseDetectorOptions& detector_options = exact_tpose_options()) {
  const sim::Simulation s = simulate(options, performer(), db);
  const std::vector<TrackerFrame> frames = through_csv(s, db.set);
  static TPoseDetector detector;  // ~100 KB: not on the stack
  REQUIRE(detector.init(&db.skeleton, &db.tpose, &db.set, detector_options) == Result::ok);
  Trial t;
  t.calibrated_at = test::feed_until_calibrated(detector, frames);
  t.calibrated = detector.state() == TPoseState::kCalibrated;
  if (!t.calibrated) return t;
  t.calibration = detector.calibration();
  t.quality = detector.quality();
  t.offsets = test::offset_error(t.calibration, s.truth);
  t.scale_error_percent = 100.0f * std::abs(t.calibration.scale / s.truth.body_scale - 1.0f);
  const auto motion_start = static_cast<std::size_t>(s.truth.motion_start_step());
  t.joints = test::joint_error(t.calibration, s, frames, motion_start);

  float mismatch = 0.0f;
  const CalibrationFrame frame = true_frame(s, db, &mismatch);
  CHECK(mismatch < max_mismatch_m);  // 14_04's and martial_04's T-poses agree to a few millimetres
  Calibration given;
  // The performer holds the database's T-pose exactly here: with the true frame and no own-pose
  // estimate, what is left is the noise (the own-pose estimate trades some of this exactness
  // for performers who do not; test_hold_detection measures that side).
  CalibrationOptions exact;
  exact.own_tpose_rms_rad = 0.0f;
  const CalibrationJob job{&db.skeleton, &db.tpose, &db.set, &detector.tpose_samples(), exact, {},
                           &frame,       &given,    nullptr};
  REQUIRE(job.run() == Result::ok);
  t.gauge_offsets = test::offset_error(given, s.truth);
  t.gauge_joints = test::joint_error(given, s, frames, motion_start);
  return t;
}

}  // namespace

TEST_CASE("the simulator: hold, truth, seeds, dropouts") {
  const Database& db = database();
  sim::SimulationOptions o;
  o.seed = 11;
  o.dropouts_per_minute = 60.0;
  const sim::Simulation a = simulate(o);
  const sim::Simulation b = simulate(o);
  MESSAGE("seed " << o.seed);
  std::string ta, tb;
  REQUIRE_FALSE(sim::write_recording(a.recording, ta).has_value());
  REQUIRE_FALSE(sim::write_recording(b.recording, tb).has_value());
  CHECK(ta == tb);  // a seed repeats a run exactly
  o.seed = 12;
  std::string tc;
  REQUIRE_FALSE(sim::write_recording(simulate(o).recording, tc).has_value());
  CHECK(tc != ta);

  const sim::SimulationTruth& t = a.truth;
  CHECK(t.hold_steps == 180);  // 1.5 s at 120 Hz
  CHECK(t.transition_steps == 60);
  CHECK(a.recording.steps.size() == static_cast<std::size_t>(180 + 60) + performer().motion.size());
  CHECK(a.recording.sensors.size() == 5);
  for (std::size_t i = 0; i < t.joint_from_sensor.size(); ++i) {
    const float cm = 100.0f * t.joint_from_sensor[i].translation.norm();
    const float deg = test::degrees_between(t.joint_from_sensor[i].rotation, Quat::Identity());
    CHECK(cm >= 3.0f - 1e-4f);
    CHECK(cm <= 6.0f + 1e-4f);
    CHECK(deg >= 5.0f - 1e-3f);
    CHECK(deg <= 15.0f + 1e-3f);
  }
  // A reading is the truth through the offset and the room, within the noise.
  const std::vector<TrackerFrame> frames = sim::to_tracker_frames(a.recording, db.set);
  double position_sq = 0.0, angle_sq = 0.0;
  long samples = 0;
  for (std::size_t k = 0; k < frames.size(); k += 7) {
    for (int i = 0; i < 5; ++i) {
      const auto s = static_cast<std::size_t>(i);
      if (!frames[k].samples[s].tracked) continue;
      const Transform expected = t.tracker_from_model * t.sensor_joints[k][s] * t.joint_from_sensor[s];
      position_sq += (frames[k].samples[s].position - expected.translation).squaredNorm();
      const float a_rad = rotation_angle_between(frames[k].samples[s].orientation, expected.rotation);
      angle_sq += double{a_rad} * a_rad;
      ++samples;
    }
  }
  CHECK(std::sqrt(position_sq / samples) == doctest::Approx(0.003).epsilon(0.1));
  CHECK(radians_to_degrees(static_cast<float>(std::sqrt(angle_sq / samples))) == doctest::Approx(0.5).epsilon(0.1));
  // The tracker frame is IS-900: Z down, so the head of a standing performer has negative z.
  CHECK(frames[0].samples[0].position.z() < -0.5f);

  // Dropouts: bursts of one sensor at a time, 0.1 to 2 s, never in the hold, holding the last value.
  int bursts = 0;
  std::vector<int> run(5, 0);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    int hidden = 0;
    for (int i = 0; i < 5; ++i) {
      const auto s = static_cast<std::size_t>(i);
      if (!frames[k].samples[s].tracked) {
        ++hidden;
        CHECK(k >= static_cast<std::size_t>(t.motion_start_step()));
        if (run[s] == 0) {
          ++bursts;
          CHECK(frames[k].samples[s].position == frames[k - 1].samples[s].position);
        }
        ++run[s];
      } else if (run[s] > 0) {
        CHECK(run[s] >= 12);   // 0.1 s at 120 Hz
        CHECK(run[s] <= 241);  // 2 s
        run[s] = 0;
      }
    }
    CHECK(hidden <= 1);
  }
  CHECK(bursts >= 2);
  MESSAGE(bursts << " dropout bursts");
}

TEST_CASE("the simulator: an arms-down hold before the T-pose") {
  // At 60 Hz, as eval plays the clips: 1 s arms down, 0.5 s raise, 1.5 s T-pose, 0.5 s blend.
  const Database& db = database();
  const sim::SimulationSource& source = performer();
  constexpr double kRateHz = 60.0;
  const std::vector<Pose> motion = bake::resample(source.motion, source.rate_hz, kRateHz);
  const auto simulate_at_rate = [&](const sim::SimulationOptions& options) {
    return sim::simulate(source.skeleton, &*source.tpose, motion, kRateHz, db.set, options);
  };
  sim::SimulationOptions o;
  o.seed = 31;
  o.arms_down_hold_s = 1.0;
  o.dropouts_per_minute = 60.0;
  MESSAGE("seed " << o.seed);
  const sim::Simulation s = simulate_at_rate(o);
  const sim::SimulationTruth& t = s.truth;
  CHECK(t.arms_down_steps == 60);
  CHECK(t.arms_down_transition_steps == 30);
  CHECK(t.hold_steps == 90);
  CHECK(t.transition_steps == 30);
  CHECK(t.tpose_hold_start_step() == 90);
  REQUIRE(t.motion_start_step() == 210);
  REQUIRE(s.recording.steps.size() == 210 + motion.size());

  // The arms-down steps against the first T-pose step: the hands at least 0.4 m lower, the
  // pelvis where it was, each arm swung rigidly (hand to shoulder unchanged; only the two
  // shoulders' local rotations differ).
  const Skeleton& skeleton = t.performer_skeleton;
  const int pelvis = db.set.find("pelvis");
  const std::array<int, 2> hands{db.set.find("lhand"), db.set.find("rhand")};
  REQUIRE(pelvis >= 0);
  REQUIRE(hands[0] >= 0);
  REQUIRE(hands[1] >= 0);
  const auto hand_joint = [&](int sensor) { return db.set.sensors[static_cast<std::size_t>(sensor)].joint; };
  const auto shoulder_of = [&](int sensor) { return skeleton.parent(skeleton.parent(hand_joint(sensor))); };
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  const auto hand_to_shoulder_m = [&](std::size_t step, int sensor) {
    REQUIRE(ForwardKinematicsJob{&skeleton, &t.poses[step], world}.run() == Result::ok);
    const Vec3 shoulder = world[static_cast<std::size_t>(shoulder_of(sensor))].translation;
    return (t.sensor_joints[step][static_cast<std::size_t>(sensor)].translation - shoulder).norm();
  };
  const auto held = static_cast<std::size_t>(t.tpose_hold_start_step());
  const auto at = [](int sensor) { return static_cast<std::size_t>(sensor); };
  float smallest_drop_m = 1e9f, worst_length_change_m = 0.0f;
  for (std::size_t k = 0; k < static_cast<std::size_t>(t.arms_down_steps); ++k) {
    CHECK(t.sensor_joints[k][at(pelvis)].translation == t.sensor_joints[held][at(pelvis)].translation);
    CHECK(t.sensor_joints[k][at(pelvis)].rotation.coeffs() == t.sensor_joints[held][at(pelvis)].rotation.coeffs());
    for (const int hand : hands) {
      smallest_drop_m = std::min(smallest_drop_m, t.sensor_joints[held][at(hand)].translation.y() -
                                                      t.sensor_joints[k][at(hand)].translation.y());
      worst_length_change_m =
          std::max(worst_length_change_m, std::abs(hand_to_shoulder_m(k, hand) - hand_to_shoulder_m(held, hand)));
    }
    for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {
      if (j == shoulder_of(hands[0]) || j == shoulder_of(hands[1])) continue;
      const auto i = static_cast<std::size_t>(j);
      CHECK(t.poses[k].local_rotations[i].coeffs() == t.poses[held].local_rotations[i].coeffs());
    }
  }
  MESSAGE("hands lowered by at least " << smallest_drop_m << " m; hand to shoulder changed by at most "
                                       << worst_length_change_m << " m");
  CHECK(smallest_drop_m >= 0.4f);
  CHECK(worst_length_change_m < 1e-4f);

  // Dropouts start with the motion, after all four leading phases.
  const std::vector<TrackerFrame> frames = sim::to_tracker_frames(s.recording, db.set);
  int hidden_samples = 0;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    for (int i = 0; i < db.set.count; ++i) {
      if (frames[k].samples[at(i)].tracked) continue;
      ++hidden_samples;
      CHECK(k >= static_cast<std::size_t>(t.motion_start_step()));
    }
  }
  CHECK(hidden_samples > 0);

  // eval scores from the motion's first step, and still calibrates on the T-pose hold.
  const eval::EvalTake take =
      eval::simulated_take(db.view, source, kRateHz, o, "martial_04", "t", nullptr, eval::CalibrationProtocol::kMark);
  CHECK(take.first_scored == 210);

  // Without the hold the other two options change nothing: the same steps and samples.
  sim::SimulationOptions off = o;
  off.arms_down_hold_s = 0.0;
  off.arms_down_transition_s = 0.8;
  off.arms_down_angle_rad = degrees_to_radians(60.0f);
  sim::SimulationOptions plain;
  plain.seed = o.seed;
  plain.dropouts_per_minute = o.dropouts_per_minute;
  const sim::Simulation a = simulate_at_rate(off);
  const sim::Simulation b = simulate_at_rate(plain);
  CHECK(a.truth.arms_down_steps == 0);
  CHECK(a.truth.arms_down_transition_steps == 0);
  CHECK(a.truth.motion_start_step() == b.truth.hold_steps + b.truth.transition_steps);
  CHECK(a.recording.steps.size() == b.recording.steps.size());
  std::string ta, tb;
  REQUIRE_FALSE(sim::write_recording(a.recording, ta).has_value());
  REQUIRE_FALSE(sim::write_recording(b.recording, tb).has_value());
  CHECK(ta == tb);

  // From the T-pose hold on, the readings are those of the run without the arms-down hold.
  REQUIRE(s.recording.steps.size() == held + b.recording.steps.size());
  std::size_t differing_steps = 0;
  for (std::size_t k = 0; k < b.recording.steps.size(); ++k) {
    const std::vector<sim::RecordingSample>& with = s.recording.steps[held + k].samples;
    const std::vector<sim::RecordingSample>& without = b.recording.steps[k].samples;
    REQUIRE(with.size() == without.size());
    bool same = true;
    for (std::size_t i = 0; i < with.size(); ++i) {
      same = same && with[i].position == without[i].position &&
             with[i].orientation.coeffs() == without[i].orientation.coeffs() && with[i].tracked == without[i].tracked;
    }
    if (!same) ++differing_steps;
  }
  CHECK(differing_steps == 0);

  // Out of range.
  for (const float angle : {0.0f, -0.1f, 3.2f, std::numeric_limits<float>::quiet_NaN()}) {
    sim::SimulationOptions bad = o;
    bad.arms_down_angle_rad = angle;
    CAPTURE(angle);
    CHECK_THROWS_AS(simulate_at_rate(bad), std::invalid_argument);
  }
}

TEST_CASE("calibration recovers offsets and scale: body scale 0.9, 1.0 and 1.1, random rooms") {
  for (const float scale : {0.9f, 1.0f, 1.1f}) {
    for (const std::uint64_t seed : {101ull, 202ull, 303ull}) {
      sim::SimulationOptions o;
      o.seed = seed;
      o.body_scale = scale;
      const Trial t = run_trial(o);
      CAPTURE(seed);
      CAPTURE(scale);
      REQUIRE(t.calibrated);
      // Found at the 1.5 s hold's end: the blend's first steps break the hold, which is then
      // calibrated from its window before the break (TPoseDetectorOptions::preferred_hold_s).
      CHECK(t.calibrated_at >= 90);
      CHECK(t.calibrated_at <= 186);
      CHECK(t.quality.passed);
      char line[256];
      std::snprintf(
          line, sizeof line,
          "seed %llu scale %.1f: fitted offsets %.2f cm %.2f deg, scale %.2f %%, joints max %.2f mean %.2f cm | "
          "given the true frame: offsets %.2f cm %.2f deg, joints max %.2f mean %.2f cm",
          static_cast<unsigned long long>(seed), static_cast<double>(scale), static_cast<double>(t.offsets.cm),
          static_cast<double>(t.offsets.deg), static_cast<double>(t.scale_error_percent),
          static_cast<double>(t.joints.max_cm), static_cast<double>(t.joints.mean_cm),
          static_cast<double>(t.gauge_offsets.cm), static_cast<double>(t.gauge_offsets.deg),
          static_cast<double>(t.gauge_joints.max_cm), static_cast<double>(t.gauge_joints.mean_cm));
      MESSAGE(line);
      // What the T-pose determines: exact to the noise.
      CHECK(t.gauge_offsets.cm < 1.0f);
      CHECK(t.gauge_offsets.deg < 1.0f);
      CHECK(t.gauge_joints.max_cm < 1.5f);
      // The fully fitted calibration: bounded by what a single T-pose can tell (the next test
      // case measures the distribution; these are beyond its worst case).
      CHECK(t.offsets.cm < 7.0f);
      CHECK(t.offsets.deg < 4.0f);
      CHECK(t.scale_error_percent < 6.0f);
      CHECK(t.joints.max_cm < 8.0f);
    }
  }
}

TEST_CASE("without mounting offsets the fitted calibration is exact") {
  for (const float scale : {0.9f, 1.0f, 1.1f}) {
    sim::SimulationOptions o;
    o.seed = 7;
    o.body_scale = scale;
    o.mounting_offsets = false;
    MESSAGE("seed " << o.seed << ", scale " << scale);
    const Trial t = run_trial(o);
    CAPTURE(scale);
    REQUIRE(t.calibrated);
    CHECK(t.offsets.cm < 1.0f);
    CHECK(t.offsets.deg < 1.0f);
    CHECK(t.scale_error_percent < 1.0f);
    CHECK(t.joints.max_cm < 1.5f);
  }
}

TEST_CASE("accuracy over many seeds (printed for the record)") {
  struct Stats {
    std::vector<float> values;
    void add(float v) { values.push_back(v); }
    std::string summary() {
      std::sort(values.begin(), values.end());
      double sum = 0.0;
      for (const float v : values) sum += v;
      char s[128];
      std::snprintf(s, sizeof s, "mean %.2f, 95th percentile %.2f, max %.2f", sum / static_cast<double>(values.size()),
                    static_cast<double>(values[values.size() * 95 / 100]), static_cast<double>(values.back()));
      return s;
    }
  };
  Stats offset_cm, offset_deg, scale_percent, joint_cm, gauge_cm, gauge_deg, gauge_joint_cm;
  int failed = 0;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    for (const float scale : {0.9f, 1.0f, 1.1f}) {
      sim::SimulationOptions o;
      o.seed = seed;
      o.body_scale = scale;
      const Trial t = run_trial(o);
      if (!t.calibrated || !t.quality.passed) {
        ++failed;
        continue;
      }
      offset_cm.add(t.offsets.cm);
      offset_deg.add(t.offsets.deg);
      scale_percent.add(t.scale_error_percent);
      joint_cm.add(t.joints.max_cm);
      gauge_cm.add(t.gauge_offsets.cm);
      gauge_deg.add(t.gauge_offsets.deg);
      gauge_joint_cm.add(t.gauge_joints.max_cm);
    }
  }
  MESSAGE("seeds 1-40 x scales 0.9, 1.0, 1.1 (worst sensor per trial):\n"
          << "  fitted: offset translation error (cm) " << offset_cm.summary() << "\n"
          << "  fitted: offset rotation error (deg)    " << offset_deg.summary() << "\n"
          << "  fitted: scale error (%)                " << scale_percent.summary() << "\n"
          << "  fitted: later-frame joint error (cm)   " << joint_cm.summary() << "\n"
          << "  true frame: offset translation (cm)    " << gauge_cm.summary() << "\n"
          << "  true frame: offset rotation (deg)      " << gauge_deg.summary() << "\n"
          << "  true frame: later-frame joint (cm)     " << gauge_joint_cm.summary());
  CHECK(failed == 0);
  // What the T-pose determines, in every trial: within 1 cm and 1 degree, joints within 1.5 cm.
  CHECK(gauge_cm.values.back() < 1.0f);
  CHECK(gauge_deg.values.back() < 1.0f);
  CHECK(gauge_joint_cm.values.back() < 1.5f);
  // The fully fitted calibration, on average (the unobservable part: about offset / sqrt(5)).
  const auto mean = [](const Stats& st) {
    double sum = 0.0;
    for (const float v : st.values) sum += v;
    return sum / static_cast<double>(st.values.size());
  };
  CHECK(mean(offset_cm) < 4.0);
  CHECK(mean(offset_deg) < 1.5);
  CHECK(mean(scale_percent) < 2.0);
  CHECK(mean(joint_cm) < 4.5);
}

TEST_CASE("a database T-pose that differs from the performer's shows in the offsets, not in the fit") {
  // cmu-daz/088's frame-0 T-pose leans the other way from subject 135's: hands and feet differ
  // by 3.7-5.1 cm (upper body rolled by about 4 degrees in all). The calibration absorbs the
  // difference into the offsets: the quality still passes, the errors grow by about that much.
  static const Database other = test::bake_shared_database({"cmu-daz/088/88_01.bvh"});
  sim::SimulationOptions o;
  o.seed = 101;
  const Trial t = run_trial(o, other, 0.06f);
  REQUIRE(t.calibrated);
  CHECK(t.quality.passed);
  MESSAGE("seed " << o.seed << ", database 88_01: offsets " << t.offsets.cm << " cm " << t.offsets.deg << " deg, scale "
                  << t.scale_error_percent << " %, joints max " << t.joints.max_cm << " cm");
  CHECK(t.offsets.cm < 10.0f);
  CHECK(t.scale_error_percent < 5.0f);
}

TEST_CASE("no T-pose, a still pose that is not a T-pose, and a walking start are not detected") {
  const Database& db = database();
  static TPoseDetector detector;
  REQUIRE(detector.init(&db.skeleton, &db.tpose, &db.set) == Result::ok);

  SUBCASE("the clip without the hold") {
    sim::SimulationOptions o;
    o.seed = 5;
    o.tpose_hold_s = 0.0;
    MESSAGE("seed " << o.seed);
    const std::vector<TrackerFrame> frames = through_csv(simulate(o), db.set);
    CHECK(test::feed_until_calibrated(detector, frames) == -1);
    CHECK(detector.state() != TPoseState::kCalibrated);
  }
  SUBCASE("holding a fighting stance still for 3 s") {
    const sim::SimulationSource& source = performer();
    sim::SimulationOptions o;
    o.seed = 6;
    o.tpose_hold_s = 3.0;
    MESSAGE("seed " << o.seed);
    const Pose& stance = source.motion[200];
    const sim::Simulation s = sim::simulate(source.skeleton, &stance, source.motion, source.rate_hz, db.set, o);
    const std::vector<TrackerFrame> frames = through_csv(s, db.set);
    CHECK(test::feed_until_calibrated(detector, frames) == -1);
    // During the hold the detector saw stillness but rejected the geometry.
    detector.reset();
    int still_but_rejected = 0;
    for (int k = 0; k < s.truth.hold_steps; ++k) {
      const auto& f = frames[static_cast<std::size_t>(k)];
      REQUIRE(detector.feed(f.time_s, std::span<const TrackerSample>(f.samples.data(), 5)) == Result::ok);
      const TPoseRejection r = detector.last_rejection();
      if (r != TPoseRejection::kMoving && r != TPoseRejection::kNone) ++still_but_rejected;
    }
    MESSAGE("stance rejected as: " << std::string(describe(detector.last_rejection())));
    CHECK(still_but_rejected > s.truth.hold_steps / 2);
  }
  SUBCASE("a walking start (cmu-hahne 131_01, start walk stop), with that family's skeleton") {
    const sim::SimulationSource walk =
        sim::load_simulation_source(test::mocap_dir() / "cmu-hahne/131/131_01.bvh", 0.0564f, 120.0, false);
    const SensorSet set = bake::make_sensor_set(walk.skeleton, "cmu-hahne", {}, {});
    const Pose rest = Pose::rest(walk.skeleton);  // the family's rest pose is its T-pose
    static TPoseDetector walk_detector;
    REQUIRE(walk_detector.init(&walk.skeleton, &rest, &set) == Result::ok);
    sim::SimulationOptions o;
    o.seed = 8;
    o.tpose_hold_s = 0.0;
    MESSAGE("seed " << o.seed);
    const sim::Simulation s = sim::simulate(walk.skeleton, nullptr, walk.motion, walk.rate_hz, set, o);
    CHECK(test::feed_until_calibrated(walk_detector, through_csv(s, set)) == -1);
    // With a hold of the rest pose placed at the first frame's root, the same start calibrates.
    o.tpose_hold_s = 1.2;
    const sim::Simulation held = sim::simulate(walk.skeleton, nullptr, walk.motion, walk.rate_hz, set, o);
    walk_detector.reset();
    const int at = test::feed_until_calibrated(walk_detector, through_csv(held, set));
    CHECK(at >= 0);
    CHECK(at < held.truth.hold_steps + held.truth.transition_steps);  // the hold, or at its break
  }
}

TEST_CASE("the mark protocol: a T-pose on a surveyed floor mark calibrates without the gauge freedom") {
  // The studio knows where the mark is in the tracker frame and which way it faces
  // (sim::mark_frame); the performer holds the T-pose standing on it. Then only the body scale
  // (when not measured) and the offsets are fitted.
  const Database& db = database();
  for (const float scale : {0.9f, 1.0f, 1.1f}) {
    for (const std::uint64_t seed : {11ull, 22ull, 33ull}) {
      sim::SimulationOptions o;
      o.seed = seed;
      o.body_scale = scale;
      o.tpose_on_mark = true;
      const sim::Simulation s = simulate(o);
      const std::vector<TrackerFrame> frames = through_csv(s, db.set);
      for (const bool known : {true, false}) {
        static TPoseDetector detector;
        TPoseDetectorOptions options = exact_tpose_options();
        options.use_mark = true;
        options.mark = sim::mark_frame(s.truth.room, known ? scale : 0.0f);
        options.calibration.center_tpose_horizontally = true;
        REQUIRE(detector.init(&db.skeleton, &db.tpose, &db.set, options) == Result::ok);
        (void)test::feed_until_calibrated(detector, frames);
        CAPTURE(seed);
        CAPTURE(scale);
        CAPTURE(known);
        REQUIRE(detector.state() == TPoseState::kCalibrated);
        const Calibration& c = detector.calibration();
        const test::OffsetError offsets = test::offset_error(c, s.truth);
        const float scale_error_percent = 100.0f * std::abs(c.scale / scale - 1.0f);
        CHECK(std::abs(c.facing_yaw_rad - options.mark.facing_yaw_rad) < 1e-6f);
        if (known) {
          // The bar: offsets within 1 cm and 1 degree.
          CHECK(c.scale == scale);
          CHECK(offsets.cm < 1.0f);
          CHECK(offsets.deg < 1.0f);
        } else {
          MESSAGE("mark, fitted scale: seed " << seed << " scale " << scale << ": scale error " << scale_error_percent
                                              << " %, offsets " << offsets.cm << " cm " << offsets.deg << " deg");
          CHECK(scale_error_percent < 4.0f);
          CHECK(offsets.cm < 6.0f);
          CHECK(offsets.deg < 1.0f);
        }
      }
    }
  }
}

TEST_CASE("the arms-down hold measures the shoulders and pins the body scale") {
  // The performer first holds the arms down, then raises them rigidly into the T-pose on the
  // mark. The swing of each hand sensor about its shoulder locates the shoulder free of the
  // mounting offsets, so the fitted scale no longer carries the offsets' error.
  const Database& db = database();
  float worst_with = 0.0f, sum_with = 0.0f, sum_without = 0.0f, worst_offsets_with = 0.0f, worst_degrees_with = 0.0f;
  int trials = 0;
  for (const float scale : {0.9f, 1.0f, 1.1f}) {
    for (const std::uint64_t seed : {11ull, 22ull, 33ull, 44ull}) {
      sim::SimulationOptions o;
      o.seed = seed;
      o.body_scale = scale;
      o.tpose_on_mark = true;
      for (const bool arms_down : {false, true}) {
        o.arms_down_hold_s = arms_down ? 1.0 : 0.0;
        const sim::Simulation s = simulate(o);
        const std::vector<TrackerFrame> frames = through_csv(s, db.set);
        static TPoseDetector detector;
        TPoseDetectorOptions options = exact_tpose_options();
        options.use_mark = true;
        options.mark = sim::mark_frame(s.truth.room, 0.0f);
        options.calibration.center_tpose_horizontally = true;
        REQUIRE(detector.init(&db.skeleton, &db.tpose, &db.set, options) == Result::ok);
        (void)test::feed_until_calibrated(detector, frames);
        CAPTURE(seed);
        CAPTURE(scale);
        CAPTURE(arms_down);
        REQUIRE(detector.state() == TPoseState::kCalibrated);
        const CalibrationQuality& q = detector.quality();
        CHECK(detector.has_arms_down() == arms_down);
        CHECK(q.arm_pivots == (arms_down ? 2 : 0));
        CHECK(q.arms_down_note[0] == '\0');
        const float error = 100.0f * std::abs(detector.calibration().scale / scale - 1.0f);
        const test::OffsetError offsets = test::offset_error(detector.calibration(), s.truth);
        if (arms_down) {
          CHECK(q.min_arm_swing_rad > degrees_to_radians(70.0f));
          CHECK(q.pivot_axis_residual_m < 0.005f);
          worst_with = std::max(worst_with, error);
          worst_offsets_with = std::max(worst_offsets_with, offsets.cm);
          worst_degrees_with = std::max(worst_degrees_with, offsets.deg);
          sum_with += error;
          ++trials;
        } else {
          sum_without += error;
        }
      }
    }
  }
  MESSAGE("scale error over " << trials << " trials: mean " << sum_with / trials << " % with the arms-down hold (worst "
                              << worst_with << " %, offsets within " << worst_offsets_with << " cm and "
                              << worst_degrees_with << " deg), " << sum_without / trials << " % from the T-pose alone");
  CHECK(worst_with < 0.5f);
  // The reconstruction issue's bar, now with the scale fitted: within 1 cm, 1 degree and 1 %.
  CHECK(worst_offsets_with < 1.0f);
  CHECK(worst_degrees_with < 1.0f);
  CHECK(sum_with < 0.5f * sum_without);
}

TEST_CASE("an arms-down hold that is not a rigid swing is left out, and the T-pose alone calibrates") {
  const Database& db = database();
  sim::SimulationOptions o;
  o.seed = 5;
  o.arms_down_hold_s = 1.0;
  const sim::Simulation s = simulate(o);
  static TPoseDetector detector;
  REQUIRE(detector.init(&db.skeleton, &db.tpose, &db.set) == Result::ok);
  (void)test::feed_until_calibrated(detector, through_csv(s, db.set));
  REQUIRE(detector.state() == TPoseState::kCalibrated);
  REQUIRE(detector.has_arms_down());
  CHECK(detector.quality().arm_pivots == 2);  // the fitted frame uses them too

  const auto calibrate = [&](const TPoseSamples& arms_down, CalibrationQuality* q) {
    Calibration c;
    const CalibrationJob job{&db.skeleton, &db.tpose, &db.set,   &detector.tpose_samples(), {}, {}, nullptr,
                             &c,           q,         &arms_down};
    REQUIRE(job.run() == Result::ok);
    return c;
  };
  CalibrationQuality plain_quality;
  Calibration plain;
  const CalibrationJob alone{&db.skeleton, &db.tpose, &db.set,       &detector.tpose_samples(), {}, {},
                             nullptr,      &plain,    &plain_quality};
  REQUIRE(alone.run() == Result::ok);

  // The T-pose itself as the "arms-down" hold: no swing.
  CalibrationQuality q;
  Calibration c = calibrate(detector.tpose_samples(), &q);
  CHECK(q.arm_pivots == 0);
  CHECK(std::string(q.arms_down_note).find("swung too little") != std::string::npos);
  CHECK(c.scale == plain.scale);
  CHECK(q.passed);

  // The pelvis stepped 5 cm between the holds.
  TPoseSamples moved = detector.arms_down_samples();
  moved.mean[0].position.x() += 0.05f;
  c = calibrate(moved, &q);
  CHECK(q.arm_pivots == 0);
  CHECK(std::string(q.arms_down_note).find("moved or turned") != std::string::npos);
  CHECK(c.scale == plain.scale);

  // A hand slid 5 cm along the swing axis (roughly forward): not a turn about the shoulder.
  TPoseSamples slid = detector.arms_down_samples();
  const int hand = db.set.find("lhand");
  const Quat turn = (slid.mean[static_cast<std::size_t>(hand)].orientation *
                     detector.tpose_samples().mean[static_cast<std::size_t>(hand)].orientation.conjugate())
                        .normalized();
  slid.mean[static_cast<std::size_t>(hand)].position += 0.05f * turn.vec().normalized();
  c = calibrate(slid, &q);
  CHECK(q.arm_pivots == 0);
  CHECK(std::string(q.arms_down_note).find("swing axis") != std::string::npos);

  // Bent elbows: both hands turned 20 degrees further about their swing axes than a rigid
  // swing, in place. The pivots move and the scale they give disagrees with the T-pose's.
  TPoseSamples bent = detector.arms_down_samples();
  for (const char* name : {"lhand", "rhand"}) {
    const auto k = static_cast<std::size_t>(db.set.find(name));
    const Quat swing =
        (bent.mean[k].orientation * detector.tpose_samples().mean[k].orientation.conjugate()).normalized();
    bent.mean[k].orientation =
        (Quat(Eigen::AngleAxisf(degrees_to_radians(20.0f), swing.vec().normalized())) * bent.mean[k].orientation)
            .normalized();
  }
  c = calibrate(bent, &q);
  MESSAGE("bent elbows: " << q.arm_pivots << " pivots, scale " << c.scale << " against " << plain.scale << ": "
                          << std::string(q.arms_down_note));
  CHECK(q.arm_pivots == 0);
  CHECK(std::string(q.arms_down_note).find("disagree") != std::string::npos);
  CHECK(c.scale == plain.scale);

  // A hand untracked through the hold.
  TPoseSamples lost = detector.arms_down_samples();
  lost.mean[static_cast<std::size_t>(hand)].tracked = false;
  c = calibrate(lost, &q);
  CHECK(q.arm_pivots == 0);
  CHECK(std::string(q.arms_down_note).find("not tracked") != std::string::npos);

  // The hold too old: the detector does not pass it on.
  TPoseDetectorOptions stale;
  stale.max_arms_down_age_s = 0.1;  // the raise alone takes 0.5 s
  REQUIRE(detector.init(&db.skeleton, &db.tpose, &db.set, stale) == Result::ok);
  (void)test::feed_until_calibrated(detector, through_csv(s, db.set));
  REQUIRE(detector.state() == TPoseState::kCalibrated);
  CHECK(detector.has_arms_down());
  CHECK(detector.quality().arm_pivots == 0);
  CHECK(detector.calibration().scale == plain.scale);
}

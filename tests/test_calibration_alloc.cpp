// Calibration and T-pose detection on a synthetic humanoid (no shared data needed): frames and
// the axis change, averaging, exactness without offsets, the quality checks, the detector's
// states, and zero heap allocations in CalibrationApplyJob::run, Calibration::apply (the
// frame step of run and replay), CalibrationJob::run,
// average_tpose_frames and TPoseDetector::feed: every heap allocation of the process, malloc
// and operator new alike, is counted by the suites' shared counter (counting_allocator.h)
// around those calls, single-threaded and with no doctest assertion inside, and Eigen's
// allocations assert meanwhile (EIGEN_RUNTIME_NO_MALLOC with malloc disallowed); the counter
// is shown to see an operator new and a malloc.
#define EIGEN_RUNTIME_NO_MALLOC
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <memory>
#include <vector>

#include "calibration_test_support.h"
#include "counting_allocator.h"
#include "sparsecap/core/calibration.h"
#include "sparsecap/core/reconstructor.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/sim/random.h"
#include "sparsecap/sim/sensor_simulator.h"

using namespace sparsecap;

namespace {

struct Humanoid {
  Skeleton skeleton;
  SensorSet set;
  Pose tpose;
  std::vector<Pose> motion;  // 2 s at 60 Hz: arms and legs swinging, the body walking forward
};

const Humanoid& humanoid() {
  static const Humanoid h = [] {
    Humanoid out;
    test::make_humanoid(out.skeleton, out.set);
    out.tpose = Pose::rest(out.skeleton);
    for (int f = 0; f < 120; ++f) {
      Pose p = out.tpose;
      const float t = static_cast<float>(f) / 60.0f;
      const float swing = 0.6f * std::sin(2.0f * kPi * t);
      const auto set_rotation = [&](const char* joint, const Quat& q) {
        p.local_rotations[static_cast<std::size_t>(out.skeleton.find(joint))] = q;
      };
      set_rotation("lShldr", Quat(Eigen::AngleAxisf(-1.2f + 0.3f * swing, Vec3::UnitZ())));
      set_rotation("rShldr", Quat(Eigen::AngleAxisf(1.2f + 0.3f * swing, Vec3::UnitZ())));
      set_rotation("lThigh", Quat(Eigen::AngleAxisf(swing, Vec3::UnitX())));
      set_rotation("rThigh", Quat(Eigen::AngleAxisf(-swing, Vec3::UnitX())));
      p.local_translations[0] += Vec3(0.0f, 0.0f, 1.2f * t);
      out.motion.push_back(p);
    }
    return out;
  }();
  return h;
}

sim::Simulation simulate_humanoid(const sim::SimulationOptions& o) {
  const Humanoid& h = humanoid();
  return sim::simulate(h.skeleton, &h.tpose, h.motion, 60.0, h.set, o);
}

/// The mean readings of the first `steps` frames (the hold).
TPoseSamples hold_samples(const std::vector<TrackerFrame>& frames, int steps) {
  TPoseSamples s;
  REQUIRE(average_tpose_frames({frames.data(), static_cast<std::size_t>(steps)}, {}, frames[0].sensor_count, &s) ==
          Result::ok);
  return s;
}

}  // namespace

TEST_CASE("the IS-900 axis change and the room placement") {
  const Mat3 m = is900_from_model_axes().toRotationMatrix();
  const Mat3 expected = (Mat3() << 0, 0, 1, -1, 0, 0, 0, -1, 0).finished();
  CHECK((m - expected).norm() < 1e-6f);
  CHECK(m.determinant() == doctest::Approx(1.0f));
  // Model forward (+Z) is tracker X, model left (+X) is tracker -Y (right is +Y), up is -Z.
  const Transform t = sim::tracker_from_model({});
  CHECK((t.rotation * Vec3::UnitZ() - Vec3::UnitX()).norm() < 1e-6f);
  CHECK((t.rotation * Vec3::UnitX() + Vec3::UnitY()).norm() < 1e-6f);
  CHECK((t.rotation * Vec3::UnitY() + Vec3::UnitZ()).norm() < 1e-6f);
  // A placement yaws about the vertical, then moves, in model axes.
  const sim::RoomPlacement room{0.5f * kPi, Vec3(1.0f, 0.0f, 2.0f)};
  const Vec3 p = sim::tracker_from_model(room) * Vec3(0.0f, 1.0f, 0.0f);
  CHECK(p.z() == doctest::Approx(-1.0f));  // 1 m up is z = -1
}

TEST_CASE("averaging T-pose frames: sign-consistent quaternions, spreads, untracked sensors") {
  std::vector<TrackerFrame> frames(10);
  for (int k = 0; k < 10; ++k) {
    TrackerFrame& f = frames[static_cast<std::size_t>(k)];
    f.time_s = 0.1 * k;
    f.sensor_count = 2;
    const float a = degrees_to_radians(k % 2 == 0 ? 1.0f : -1.0f);
    Quat q(Eigen::AngleAxisf(a, Vec3::UnitY()));
    if (k % 3 == 0) q = Quat(-q.w(), -q.x(), -q.y(), -q.z());  // the other sign: the same rotation
    f.samples[0] = {Vec3(0.001f * static_cast<float>(k), 0.0f, -1.0f), q, true};
    f.samples[1] = {Vec3::Zero(), Quat::Identity(), k != 4};
  }
  TPoseSamples s;
  // Passed as two parts, like a ring buffer's.
  REQUIRE(average_tpose_frames({frames.data(), 6}, {frames.data() + 6, 4}, 2, &s) == Result::ok);
  CHECK(s.step_count == 10);
  CHECK(s.start_time_s == 0.0);
  CHECK(s.end_time_s == doctest::Approx(0.9));
  CHECK(s.mean[0].tracked);
  CHECK(s.mean[0].position.x() == doctest::Approx(0.0045f));
  CHECK(test::degrees_between(s.mean[0].orientation, Quat::Identity()) < 0.01f);
  CHECK(s.position_spread_m[0] == doctest::Approx(0.0045f).epsilon(1e-3));
  CHECK(radians_to_degrees(s.rotation_spread_rad[0]) == doctest::Approx(1.0f).epsilon(1e-2));
  CHECK_FALSE(s.mean[1].tracked);  // untracked once in the window
  CHECK(average_tpose_frames({}, {}, 2, &s) == Result::invalid_argument);
  CHECK(average_tpose_frames({frames.data(), 6}, {}, 3, &s) == Result::invalid_argument);
}

TEST_CASE("apply and its inverses") {
  Calibration c;
  c.sensor_count = 2;
  c.facing_yaw_rad = 0.3f;
  c.model_from_tracker = {Quat(Eigen::AngleAxisf(0.3f, Vec3::UnitY())) * is900_from_model_axes().conjugate(),
                          Vec3(0.4f, 2.0f, -1.0f)};
  c.scale = 1.1f;
  c.sensor_from_joint[1] = {Quat(Eigen::AngleAxisf(0.2f, Vec3(1, 2, 3).normalized())), Vec3(0.02f, -0.03f, 0.04f)};
  const TrackerSample reading{Vec3(0.5f, -0.2f, -1.3f), Quat(Eigen::AngleAxisf(1.0f, Vec3(0, 1, 1).normalized())),
                              true};
  const SensorSample joint = c.apply(1, reading);
  const TrackerSample back = c.tracker_sample_from_joint(1, joint);
  CHECK((back.position - reading.position).norm() < 1e-5f);
  CHECK(test::degrees_between(back.orientation, reading.orientation) < 1e-2f);
  // Performer size: positions times s; the tracker frame: through T_tracker_model.
  const Transform db{joint.orientation, joint.position};
  CHECK((c.performer_from_database(db).translation - 1.1f * joint.position).norm() < 1e-6f);
  const Transform tracker_joint = c.tracker_from_database(db);
  const Transform expected = Transform{reading.orientation, reading.position} * c.sensor_from_joint[1];
  CHECK((tracker_joint.translation - expected.translation).norm() < 1e-5f);
  // The job maps a whole step.
  std::array<TrackerSample, 2> in{reading, reading};
  std::array<SensorSample, 2> out{};
  CalibrationApplyJob job{&c, in, out};
  REQUIRE(job.run() == Result::ok);
  CHECK((out[1].position - joint.position).norm() < 1e-6f);
  CalibrationApplyJob short_output{&c, in, std::span<SensorSample>(out.data(), 1)};
  CHECK(short_output.run() == Result::invalid_argument);
  // The frame step of run and replay: every sample through apply, the time kept, the tracked
  // bits from the readings, the samples past the frame's count reset.
  TrackerFrame frame;
  frame.time_s = 2.5;
  frame.sensor_count = 2;
  frame.samples[0] = reading;
  frame.samples[1] = reading;
  frame.samples[0].tracked = false;
  SensorFrame calibrated;
  calibrated.samples[3].position = Vec3(9.0f, 9.0f, 9.0f);
  REQUIRE(c.apply(frame, &calibrated) == Result::ok);
  CHECK(calibrated.time_s == 2.5);
  CHECK(calibrated.tracked == 2u);
  CHECK((calibrated.samples[1].position - joint.position).norm() < 1e-6f);
  CHECK((calibrated.samples[0].position - c.apply(0, reading).position).norm() < 1e-6f);
  CHECK(calibrated.samples[3].position.norm() == 0.0f);
  CHECK(c.apply(frame, nullptr) == Result::invalid_argument);
  frame.sensor_count = kMaxSensors + 1;
  CHECK(c.apply(frame, &calibrated) == Result::invalid_argument);
  CHECK(calibrated.time_s == 2.5);  // untouched
}

TEST_CASE("without offsets the calibration recovers the room, the facing and the scale exactly") {
  const Humanoid& h = humanoid();
  for (const float scale : {0.9f, 1.0f, 1.1f}) {
    sim::SimulationOptions o;
    o.seed = 3;
    o.body_scale = scale;
    o.mounting_offsets = false;
    o.position_noise_m = 0.0f;
    o.rotation_noise_rad = 0.0f;
    o.random_room = false;
    o.room = {1.1f, Vec3(0.7f, -2.4f, -1.5f)};  // the tracker origin 2.4 m above the floor
    const sim::Simulation s = simulate_humanoid(o);
    const std::vector<TrackerFrame> frames = sim::to_tracker_frames(s.recording, h.set);
    const TPoseSamples samples = hold_samples(frames, s.truth.hold_steps);
    Calibration c;
    CalibrationQuality q;
    const CalibrationJob job{&h.skeleton, &h.tpose, &h.set, &samples, {}, {}, nullptr, &c, &q};
    REQUIRE(job.run() == Result::ok);
    CHECK(q.passed);
    CHECK(c.scale == doctest::Approx(scale).epsilon(1e-4));
    CHECK(c.facing_yaw_rad == doctest::Approx(-1.1f).epsilon(1e-4));
    CHECK(q.max_offset_translation_m < 1e-4f);
    CHECK(radians_to_degrees(q.max_offset_rotation_rad) < 0.01f);
    CHECK(q.scale_spread < 1e-4f);
    // Later frames land on the truth (database size: the truth at performer size / s).
    const test::JointError e = test::joint_error(c, s, frames, static_cast<std::size_t>(s.truth.hold_steps));
    CHECK(e.max_cm < 0.01f);
    CHECK(e.max_deg < 0.01f);
    // The calibrated frame is the model frame: the floor at y = 0 (the humanoid's soles), the
    // pelvis where the database T-pose has it.
    const SensorSample pelvis = c.apply(0, frames[0].samples[0]);
    CHECK((pelvis.position - h.skeleton.rest_offset(0)).norm() < 1e-4f);
  }
}

TEST_CASE("known scale, one sensor, bad input, a pose that is not the T-pose") {
  const Humanoid& h = humanoid();
  sim::SimulationOptions o;
  o.seed = 4;
  o.body_scale = 1.05f;
  const sim::Simulation s = simulate_humanoid(o);
  const std::vector<TrackerFrame> frames = sim::to_tracker_frames(s.recording, h.set);
  const TPoseSamples samples = hold_samples(frames, s.truth.hold_steps);
  MESSAGE("seed " << o.seed);
  Calibration c;
  CalibrationQuality q;
  CalibrationJob job{&h.skeleton, &h.tpose, &h.set, &samples, {}, {}, nullptr, &c, &q};
  job.options.known_scale = 1.05f;
  REQUIRE(job.run() == Result::ok);
  CHECK(c.scale == 1.05f);
  CHECK(q.passed);

  // One sensor (the right hand): no distances, so the fallback scale.
  SensorSet one;
  REQUIRE(one.add("rhand", h.skeleton.find("rHand")) == Result::ok);
  TPoseSamples one_sample;
  one_sample.sensor_count = 1;
  one_sample.mean[0] = samples.mean[2];
  CalibrationJob single{&h.skeleton, &h.tpose, &one, &one_sample, {}, {}, nullptr, &c, &q};
  REQUIRE(single.run() == Result::ok);
  CHECK(c.scale == 1.0f);
  CHECK(q.scale_pairs == 0);
  CHECK(q.max_offset_translation_m < 1e-4f);  // one sensor is always explained exactly

  // Invalid input.
  TPoseSamples untracked = samples;
  untracked.mean[3].tracked = false;
  job.tpose = &untracked;
  CHECK_FALSE(job.validate());
  CHECK(job.run() == Result::invalid_argument);
  job.tpose = &samples;
  job.options.offset_rotation_rms_rad = 0.0f;
  CHECK(job.run() == Result::invalid_argument);

  // Standing with the arms down: the fit explains it only with huge offsets, and says so.
  Pose arms_down = h.tpose;
  arms_down.local_rotations[static_cast<std::size_t>(h.skeleton.find("lShldr"))] =
      Quat(Eigen::AngleAxisf(-1.4f, Vec3::UnitZ()));
  arms_down.local_rotations[static_cast<std::size_t>(h.skeleton.find("rShldr"))] =
      Quat(Eigen::AngleAxisf(1.4f, Vec3::UnitZ()));
  const sim::Simulation down = sim::simulate(h.skeleton, &arms_down, h.motion, 60.0, h.set, o);
  const std::vector<TrackerFrame> down_frames = sim::to_tracker_frames(down.recording, h.set);
  const TPoseSamples down_samples = hold_samples(down_frames, down.truth.hold_steps);
  CalibrationJob wrong{&h.skeleton, &h.tpose, &h.set, &down_samples, {}, {}, nullptr, &c, &q};
  REQUIRE(wrong.run() == Result::ok);
  CHECK_FALSE(q.passed);
  MESSAGE("arms down: " << std::string(q.failure) << "; largest offset " << q.max_offset_translation_m << " m");
  // The failure names what it measured: a value beyond its limit, in a unit (and the sensor
  // when the check is one sensor's).
  CHECK(q.failure_limit > 0.0f);
  CHECK(std::string(q.failure_unit).size() > 0);
  CHECK((q.failure_value > q.failure_limit || q.failure_value < q.failure_limit));
  if (std::string(q.failure).find("mounting offset") != std::string::npos) {
    CHECK(q.failure_sensor == q.max_offset_translation_sensor);
    CHECK(q.failure_value == doctest::Approx(100.0f * q.max_offset_translation_m));
  }
  {
    TPoseCheck check;
    check.rejection = TPoseRejection::kCalibrationFailed;
    check.detail = q.failure;
    check.sensor = q.failure_sensor;
    check.value = q.failure_value;
    check.limit = q.failure_limit;
    check.unit = q.failure_unit;
    std::array<char, 256> text{};
    (void)format_check(check, h.set, text);
    const std::string said = text.data();
    INFO(said);
    CHECK(said.find(q.failure) != std::string::npos);
    CHECK(said.find("(limit ") != std::string::npos);
    CHECK(said.find(q.failure_unit) != std::string::npos);
  }

  // Moving samples fail the stillness check.
  const TPoseSamples moving =
      hold_samples(std::vector<TrackerFrame>(frames.begin() + s.truth.hold_steps, frames.end()), 60);
  CalibrationJob moved{&h.skeleton, &h.tpose, &h.set, &moving, {}, {}, nullptr, &c, &q};
  REQUIRE(moved.run() == Result::ok);
  CHECK_FALSE(q.passed);
  CHECK(q.failure_sensor >= 0);
  CHECK(q.failure_sensor < h.set.count);
  CHECK(q.failure_value > q.failure_limit);
}

TEST_CASE("the detector: waiting, holding, calibrated; reset; bad steps") {
  const Humanoid& h = humanoid();
  static TPoseDetector detector;
  CHECK(detector.feed(0.0, {}) == Result::invalid_argument);  // before init
  REQUIRE(detector.init(&h.skeleton, &h.tpose, &h.set) == Result::ok);
  sim::SimulationOptions o;
  o.seed = 9;
  o.tpose_hold_s = 1.5;
  const sim::Simulation s = simulate_humanoid(o);
  const std::vector<TrackerFrame> frames = sim::to_tracker_frames(s.recording, h.set);
  CHECK(detector.state() == TPoseState::kWaiting);
  std::array<TrackerSample, kMaxSensors> samples = frames[0].samples;
  const std::span<const TrackerSample> five(samples.data(), 5);
  REQUIRE(detector.feed(0.0, five) == Result::ok);
  CHECK(detector.state() == TPoseState::kHolding);
  CHECK(detector.hold_progress() == 0.0f);
  CHECK(detector.feed(-1.0, five) == Result::invalid_argument);  // time going backwards
  CHECK(detector.feed(0.1, std::span<const TrackerSample>(samples.data(), 4)) == Result::invalid_argument);
  samples[2].tracked = false;
  REQUIRE(detector.feed(0.01, five) == Result::ok);
  CHECK(detector.state() == TPoseState::kWaiting);
  CHECK(detector.last_rejection() == TPoseRejection::kNotTracked);

  detector.reset();
  float progress = 0.0f;
  int calibrated_at = -1;
  for (std::size_t k = 0; k < frames.size() && calibrated_at < 0; ++k) {
    REQUIRE(detector.feed(frames[k].time_s, std::span<const TrackerSample>(frames[k].samples.data(), 5)) == Result::ok);
    if (detector.state() == TPoseState::kHolding) {
      CHECK(detector.hold_progress() >= progress);
      progress = detector.hold_progress();
    }
    if (detector.state() == TPoseState::kCalibrated) calibrated_at = static_cast<int>(k);
  }
  // preferred_hold_s, 1.5 s at 60 Hz: the 91st step of the hold.
  CHECK(calibrated_at == 90);
  CHECK(detector.hold_progress() == 1.0f);
  CHECK(detector.quality().passed);
  CHECK(detector.tpose_samples().step_count == 91);
  // Once calibrated, steps are ignored.
  REQUIRE(detector.feed(100.0, std::span<const TrackerSample>(frames.back().samples.data(), 5)) == Result::ok);
  CHECK(detector.state() == TPoseState::kCalibrated);
  detector.reset();
  CHECK(detector.state() == TPoseState::kWaiting);
  CHECK(detector.hold_progress() == 0.0f);

  // A hold of 1 s (past hold_s, short of preferred_hold_s) is calibrated when it breaks, from
  // its window before the break without the newest smoothing_s.
  o.tpose_hold_s = 1.0;
  const sim::Simulation short_hold = simulate_humanoid(o);
  const std::vector<TrackerFrame> short_frames = sim::to_tracker_frames(short_hold.recording, h.set);
  calibrated_at = -1;
  for (std::size_t k = 0; k < short_frames.size() && calibrated_at < 0; ++k) {
    REQUIRE(detector.feed(short_frames[k].time_s, std::span<const TrackerSample>(short_frames[k].samples.data(), 5)) ==
            Result::ok);
    if (detector.state() == TPoseState::kCalibrated) calibrated_at = static_cast<int>(k);
  }
  CHECK(calibrated_at >= 60);  // at the break, in the blend after the 60 hold steps
  CHECK(calibrated_at < 60 + short_hold.truth.transition_steps);
  const TPoseSamples& w = detector.tpose_samples();
  CHECK(w.end_time_s - w.start_time_s >= TPoseDetectorOptions{}.hold_s);
  CHECK(w.end_time_s <= short_frames[static_cast<std::size_t>(calibrated_at)].time_s - 0.2 + 1e-9);
}

TEST_CASE("stillness on the smoothed signal: noise and tremor average out, drift does not") {
  // One sensor at 60 Hz for 1 s: white noise of 3 mm per axis plus a 9 Hz tremor of 2 mm, and
  // separately a drift of 3 cm over the second.
  sim::Random rng(42);
  std::vector<TrackerFrame> noisy(60), drifting(60);
  for (int k = 0; k < 60; ++k) {
    const double t = k / 60.0;
    for (auto* frames : {&noisy, &drifting}) {
      TrackerFrame& f = (*frames)[static_cast<std::size_t>(k)];
      f.time_s = t;
      f.sensor_count = 1;
    }
    const Vec3 tremor = Vec3(0.002f * static_cast<float>(std::sin(2.0 * 3.14159265 * 9.0 * t)), 0.0f, 0.0f);
    const Vec3 noise(static_cast<float>(0.003 * rng.normal()), static_cast<float>(0.003 * rng.normal()),
                     static_cast<float>(0.003 * rng.normal()));
    noisy[static_cast<std::size_t>(k)].samples[0] = {noise + tremor, Quat::Identity(), true};
    drifting[static_cast<std::size_t>(k)].samples[0] = {Vec3(0.03f * static_cast<float>(t), 0.0f, 0.0f),
                                                        Quat::Identity(), true};
  }
  TPoseSamples raw, smooth, drift;
  REQUIRE(average_tpose_frames(noisy, {}, 1, &raw, 0.0) == Result::ok);
  REQUIRE(average_tpose_frames(noisy, {}, 1, &smooth, 0.2) == Result::ok);
  REQUIRE(average_tpose_frames(drifting, {}, 1, &drift, 0.2) == Result::ok);
  // The raw extremes reach beyond 1 cm of spread; the smoothed signal stays within a few mm,
  // and the noise estimate finds the 3 mm per axis (plus the tremor's share).
  CHECK(raw.position_spread_m[0] > 0.008f);
  CHECK(smooth.position_spread_m[0] < 0.004f);
  CHECK(smooth.position_noise_m[0] > 0.0025f);
  CHECK(smooth.position_noise_m[0] < 0.0045f);
  CHECK(smooth.smoothing_samples > 10.0f);
  const StillnessLimits limits;
  CHECK(smooth.position_spread_m[0] <= position_spread_limit(limits, smooth, 0, false));
  // A drift keeps its extent through the smoothing (1.5 cm from the mean at either end).
  CHECK(drift.position_spread_m[0] > 0.012f);
  CHECK(drift.position_noise_m[0] < 0.0005f);
  CHECK(average_tpose_frames(noisy, {}, 1, &smooth, -1.0) == Result::invalid_argument);
}

TEST_CASE("calibration apply, the calibration job and the detector's feed allocate nothing") {
  const Humanoid& h = humanoid();
  sim::SimulationOptions o;
  o.seed = 10;
  o.dropouts_per_minute = 30.0;
  o.arms_down_hold_s = 1.0;  // the arms-down hold and the shoulder pivots too
  const sim::Simulation s = simulate_humanoid(o);
  const std::vector<TrackerFrame> frames = sim::to_tracker_frames(s.recording, h.set);
  const auto detector = std::make_unique<TPoseDetector>();
  REQUIRE(detector->init(&h.skeleton, &h.tpose, &h.set) == Result::ok);
  std::array<SensorSample, kMaxSensors> out{};
  TPoseSamples samples;

  Eigen::internal::set_is_malloc_allowed(false);
  test::start_counting_allocations();
  bool ok = true;
  for (int round = 0; round < 3; ++round) {
    detector->reset();
    for (const TrackerFrame& f : frames) ok = ok && detector->feed(f.time_s, {f.samples.data(), 5}) == Result::ok;
  }
  ok = ok && detector->state() == TPoseState::kCalibrated;
  const Calibration& c = detector->calibration();
  SensorFrame calibrated;
  for (const TrackerFrame& f : frames) {
    const CalibrationApplyJob job{&c, {f.samples.data(), 5}, out};
    ok = ok && job.run() == Result::ok;
    ok = ok && c.apply(f, &calibrated) == Result::ok;
  }
  ok = ok && average_tpose_frames({frames.data(), 60}, {}, 5, &samples) == Result::ok;
  Calibration again;
  CalibrationQuality q;
  const CalibrationJob job{&h.skeleton, &h.tpose, &h.set, &samples, {}, {}, nullptr, &again, &q};
  ok = ok && job.run() == Result::ok;
  CalibrationQuality with_pivots;
  const CalibrationJob pivots{&h.skeleton, &h.tpose, &h.set,       &detector->tpose_samples(),    {}, {},
                              nullptr,     &again,   &with_pivots, &detector->arms_down_samples()};
  ok = ok && pivots.run() == Result::ok;
  const long allocations = test::stop_counting_allocations();
  Eigen::internal::set_is_malloc_allowed(true);

  CHECK(ok);
  CHECK(detector->quality().arm_pivots == 2);
  CHECK(with_pivots.arm_pivots == 2);
  CHECK(allocations == 0);
  // The counter does count: an operator new and a malloc while counting are seen.
  CHECK(test::count_probe_allocations() == 2);
}

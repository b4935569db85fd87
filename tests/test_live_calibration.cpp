// The daemon's calibration on demand (live_calibration.h) on a synthetic humanoid (no shared
// data): the first calibration from the hands-free hold, a request that replaces it while the
// old one stays in use until the new one is made, the status line's calibration text in each
// state (status_line.h), and zero heap allocations through all of it (counting_allocator.h).
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "calibration_test_support.h"
#include "counting_allocator.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/live/live_calibration.h"
#include "sparsecap/live/status_line.h"
#include "sparsecap/sim/sensor_simulator.h"

using namespace sparsecap;

namespace {

struct Scene {
  Skeleton skeleton;
  SensorSet set;
  Pose tpose;
  std::vector<TrackerFrame> frames;  // a 1.5 s T-pose hold, then 2 s of motion, 60 Hz
  double length_s = 0.0;
};

const Scene& scene() {
  static const Scene s = [] {
    Scene out;
    test::make_humanoid(out.skeleton, out.set);
    out.tpose = Pose::rest(out.skeleton);
    std::vector<Pose> motion;
    for (int f = 0; f < 120; ++f) {
      Pose p = out.tpose;
      const float t = static_cast<float>(f) / 60.0f;
      const float swing = 0.6f * std::sin(2.0f * kPi * t);
      p.local_rotations[static_cast<std::size_t>(out.skeleton.find("lShldr"))] =
          Quat(Eigen::AngleAxisf(-1.2f + 0.3f * swing, Vec3::UnitZ()));
      p.local_rotations[static_cast<std::size_t>(out.skeleton.find("lThigh"))] =
          Quat(Eigen::AngleAxisf(swing, Vec3::UnitX()));
      p.local_translations[0] += Vec3(0.0f, 0.0f, 1.2f * t);
      motion.push_back(p);
    }
    sim::SimulationOptions o;
    o.seed = 21;
    o.tpose_hold_s = 1.5;
    const sim::Simulation simulation = sim::simulate(out.skeleton, &out.tpose, motion, 60.0, out.set, o);
    out.frames = sim::to_tracker_frames(simulation.recording, out.set);
    out.length_s = out.frames.back().time_s - out.frames.front().time_s + 1.0 / 60.0;
    return out;
  }();
  return s;
}

/// What one pass of the flow saw, read after the counted section.
struct Flow {
  int first_at = -1, second_at = -1;  ///< frame indices of the calibrated events
  int fed_after_first = 0;            ///< events other than none between them, before the request
  bool requested = false, pending_after_request = false, active_while_pending = false;
  int number_while_pending = 0, final_number = 0;
  double countdown_left = 0.0;
  std::array<char, 192> waiting{}, calibrated{}, counting_down{}, after{};
};

/// Runs the flow: the hands-free hold, motion, a request with a 0.5 s countdown, the next hold.
void run_flow(TPoseDetector* detector, live::LiveCalibration* cal, double t0, Flow* out) {
  const Scene& s = scene();
  cal->init(detector, &s.set, 0.5);
  detector->reset();
  live::StatusLine::format_calibration(t0, *cal, "12:00:00", out->waiting);
  TrackerFrame f;
  for (std::size_t k = 0; k < s.frames.size(); ++k) {
    f = s.frames[k];
    f.time_s += t0;
    const live::LiveCalibration::Event e = cal->on_frame(f);
    if (e == live::LiveCalibration::Event::calibrated && out->first_at < 0)
      out->first_at = static_cast<int>(k);
    else if (e != live::LiveCalibration::Event::none)
      ++out->fed_after_first;
  }
  live::StatusLine::format_calibration(t0 + s.length_s, *cal, "12:00:00", out->calibrated);
  const double request_s = t0 + s.length_s;
  out->requested = cal->request(request_s);
  out->pending_after_request = cal->pending();
  out->countdown_left = cal->countdown_left_s(request_s + 0.2);
  live::StatusLine::format_calibration(request_s + 0.2, *cal, "12:00:00", out->counting_down);
  // The performer holds the T-pose again: the same frames, later.
  const double t1 = request_s + 1.0 / 60.0;
  for (std::size_t k = 0; k < s.frames.size(); ++k) {
    f = s.frames[k];
    f.time_s += t1;
    if (cal->pending()) {
      out->active_while_pending = cal->active();
      out->number_while_pending = cal->number();
    }
    if (cal->on_frame(f) == live::LiveCalibration::Event::calibrated && out->second_at < 0)
      out->second_at = static_cast<int>(k);
  }
  out->final_number = cal->number();
  live::StatusLine::format_calibration(t1 + s.length_s, *cal, "12:00:05", out->after);
}

}  // namespace

TEST_CASE("calibrate on demand: the old calibration stays in use until the new one is made; nothing allocates") {
  const auto detector = std::make_unique<TPoseDetector>();
  const Scene& s = scene();
  REQUIRE(detector->init(&s.skeleton, &s.tpose, &s.set) == Result::ok);
  const auto cal = std::make_unique<live::LiveCalibration>();
  Flow warm, counted;
  run_flow(detector.get(), cal.get(), 0.0, &warm);  // first use outside the count
  test::start_counting_allocations();
  run_flow(detector.get(), cal.get(), 100.0, &counted);
  const long allocations = test::stop_counting_allocations();
  CHECK(allocations == 0);

  const Flow& f = counted;
  INFO("waiting: " << std::string(f.waiting.data()) << "\ncalibrated: " << std::string(f.calibrated.data())
                   << "\ncounting down: " << std::string(f.counting_down.data())
                   << "\nafter: " << std::string(f.after.data()));
  // Within the hands-free hold (1.5 s at 60 Hz; the detector may wait for the hold's end, the
  // break into the motion).
  CHECK(f.first_at >= 30);
  CHECK(f.first_at <= 100);
  CHECK(f.fed_after_first == 0);  // then the detector is no longer fed: no further event
  CHECK(f.requested);
  CHECK(f.pending_after_request);
  CHECK(f.countdown_left == doctest::Approx(0.3));
  CHECK(f.active_while_pending);  // calibration #1 kept mapping the frames meanwhile
  CHECK(f.number_while_pending == 1);
  CHECK(f.second_at >= 30);  // the hold after the request
  CHECK(f.second_at <= 100);
  CHECK(f.final_number == 2);
  CHECK(std::string(f.waiting.data()).rfind("waiting for T-pose (", 0) == 0);
  CHECK(std::string(f.calibrated.data()) == "cal #1 12:00:00");
  CHECK(std::string(f.counting_down.data()) == "cal #1 12:00:00, calibrating in 0.3 s");
  CHECK(std::string(f.after.data()) == "cal #2 12:00:05");
  CHECK(cal->made_at_s() > 100.0);
  CHECK(cal->requests() == 1);
  CHECK(cal->failures() == 0);
  // A request while one is pending is refused.
  REQUIRE(cal->request(1000.0));
  CHECK_FALSE(cal->request(1000.1));
}

TEST_CASE("the status line's calibration text stays within its buffer") {
  const auto detector = std::make_unique<TPoseDetector>();
  const Scene& s = scene();
  REQUIRE(detector->init(&s.skeleton, &s.tpose, &s.set) == Result::ok);
  live::LiveCalibration cal;
  cal.init(detector.get(), &s.set, 3.0);
  std::array<char, 24> small{};
  small.fill('x');
  live::StatusLine::format_calibration(0.0, cal, "12:00:00", small);
  CHECK(std::strlen(small.data()) < small.size());
  std::array<char, 1> one{};
  live::StatusLine::format_calibration(0.0, cal, "12:00:00", one);
  CHECK(one[0] == '\0');
}

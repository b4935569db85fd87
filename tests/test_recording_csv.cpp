// The sensor recording CSV (docs/recording-format.md): exact write -> read round trips, and
// malformed files rejected with the right line number.
#include <doctest/doctest.h>

#include <unistd.h>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>

#include "sparsecap/sim/random.h"
#include "sparsecap/sim/recording.h"

using namespace sparsecap;
using sim::Recording;
using sim::RecordingSample;
using sim::RecordingStep;

namespace {

bool same_bits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

Recording random_recording(std::uint64_t seed) {
  sim::Random rng(seed);
  Recording r;
  r.sensors = {"pelvis", "lhand", "rhand", "lankle", "rankle"};
  double t = 0.0;
  for (int k = 0; k < 300; ++k) {
    RecordingStep step;
    t += rng.uniform(1e-4, 0.02);
    step.time_s = t;
    for (int s = 0; s < 5; ++s) {
      if (rng.uniform() < 0.1) continue;  // absent from this step
      RecordingSample sample;
      sample.sensor = s;
      sample.position = Vec3(static_cast<float>(rng.normal() * 2.0), static_cast<float>(rng.normal() * 1e-6),
                             static_cast<float>(rng.normal() * 1e3));
      const Vec3 axis = rng.unit_vector();
      sample.orientation = Quat(Eigen::AngleAxisf(static_cast<float>(rng.uniform(-3.0, 3.0)), axis));
      sample.tracked = rng.uniform() < 0.8;
      step.samples.push_back(sample);
    }
    r.steps.push_back(step);
  }
  return r;
}

/// The error line of text, or -1 when it reads.
int error_line(const std::string& text, std::string* message = nullptr) {
  const sim::RecordingReadResult r = sim::read_recording(text);
  if (r.ok()) return -1;
  if (message != nullptr) *message = r.error->message;
  return r.error->line;
}

const std::string kHeader = "t,sensor,px,py,pz,qw,qx,qy,qz,tracked\n";
const std::string kRow0 = "0,pelvis,0.1,0.2,-0.9,1,0,0,0,1\n";
const std::string kRow1 = "0.01,pelvis,0.1,0.2,-0.9,0.5,-0.5,0.5,-0.5,1\n";

}  // namespace

TEST_CASE("write then read gives back the same bits") {
  const std::uint64_t seed = 20240611;
  MESSAGE("seed " << seed);
  const Recording original = random_recording(seed);
  std::string text;
  REQUIRE_FALSE(sim::write_recording(original, text).has_value());
  CHECK(text.rfind(kHeader, 0) == 0);
  const sim::RecordingReadResult read = sim::read_recording(text);
  REQUIRE_MESSAGE(read.ok(), read.error->format("text"));
  const Recording& back = read.recording;
  REQUIRE(back.steps.size() == original.steps.size());
  // Names come back in order of first appearance; map them.
  for (std::size_t k = 0; k < original.steps.size(); ++k) {
    const RecordingStep& a = original.steps[k];
    const RecordingStep& b = back.steps[k];
    CHECK(same_bits(a.time_s, b.time_s));
    REQUIRE(a.samples.size() == b.samples.size());
    for (std::size_t i = 0; i < a.samples.size(); ++i) {
      const RecordingSample& x = a.samples[i];
      const RecordingSample& y = b.samples[i];
      CHECK(original.sensors[static_cast<std::size_t>(x.sensor)] == back.sensors[static_cast<std::size_t>(y.sensor)]);
      CHECK(x.tracked == y.tracked);
      for (int c = 0; c < 3; ++c) CHECK(same_bits(x.position[c], y.position[c]));
      CHECK(same_bits(x.orientation.w(), y.orientation.w()));
      CHECK(same_bits(x.orientation.x(), y.orientation.x()));
      CHECK(same_bits(x.orientation.y(), y.orientation.y()));
      CHECK(same_bits(x.orientation.z(), y.orientation.z()));
    }
  }
  // And writing what was read gives the same text.
  std::string again;
  REQUIRE_FALSE(sim::write_recording(back, again).has_value());
  CHECK(again == text);

  // Through a file too.
  const auto path =
      std::filesystem::temp_directory_path() / ("sparsecap-recording-" + std::to_string(::getpid()) + ".csv");
  REQUIRE_FALSE(sim::write_recording_file(path, original).has_value());
  const sim::RecordingReadResult from_file = sim::read_recording_file(path);
  std::filesystem::remove(path);
  REQUIRE(from_file.ok());
  CHECK(from_file.recording.steps.size() == original.steps.size());
}

TEST_CASE("rows sharing a time form one step; CRLF and a missing final newline read") {
  const std::string text = kHeader + "0,pelvis,0,0,0,1,0,0,0,1\r\n0,lhand,1,0,0,1,0,0,0,0\r\n0.5,lhand,1,0,0,1,0,0,0,1";
  const sim::RecordingReadResult r = sim::read_recording(text);
  REQUIRE(r.ok());
  REQUIRE(r.recording.steps.size() == 2);
  CHECK(r.recording.sensors.size() == 2);
  CHECK(r.recording.steps[0].samples.size() == 2);
  CHECK_FALSE(r.recording.steps[0].samples[1].tracked);
  CHECK(r.recording.steps[1].samples.size() == 1);  // the pelvis is absent: not tracked
  CHECK(r.recording.steps[1].time_s == 0.5);

  // As core frames for a set: absent and untracked sensors are untracked, holding the last value.
  SensorSet set;
  REQUIRE(set.add("pelvis", 0) == Result::ok);
  REQUIRE(set.add("lhand", 1) == Result::ok);
  REQUIRE(set.add("head", 2) == Result::ok);  // not in the recording
  const std::vector<TrackerFrame> frames = sim::to_tracker_frames(r.recording, set);
  REQUIRE(frames.size() == 2);
  CHECK(frames[0].samples[0].tracked);
  CHECK_FALSE(frames[0].samples[1].tracked);
  CHECK_FALSE(frames[0].samples[2].tracked);
  CHECK_FALSE(frames[1].samples[0].tracked);
  CHECK(frames[1].samples[1].tracked);
  CHECK(frames[1].samples[1].position.x() == 1.0f);

  CHECK(error_line(kHeader) == -1);  // a header alone is an empty recording
}

TEST_CASE("malformed files are rejected with the right line number") {
  std::string message;
  // Bad header.
  CHECK(error_line("") == 1);
  CHECK(error_line("t,sensor,px,py,pz,qx,qy,qz,qw,tracked\n" + kRow0) == 1);
  CHECK(error_line(" t,sensor,px,py,pz,qw,qx,qy,qz,tracked\n") == 1);
  CHECK(error_line("\xEF\xBB\xBF" + kHeader, &message) == 1);  // a byte-order mark is not the header
  CHECK(message.find("header") != std::string::npos);
  // Wrong field count, including a blank line.
  CHECK(error_line(kHeader + kRow0 + "0.01,pelvis,0.1,0.2,-0.9,1,0,0,0\n", &message) == 3);
  CHECK(message.find("found 9") != std::string::npos);
  CHECK(error_line(kHeader + kRow0 + "0.01,pelvis,0.1,0.2,-0.9,1,0,0,0,1,\n") == 3);
  CHECK(error_line(kHeader + "\n" + kRow0) == 2);
  // Non-numeric and non-finite numbers.
  CHECK(error_line(kHeader + kRow0 + "0.01,pelvis,0.1,x,-0.9,1,0,0,0,1\n", &message) == 3);
  CHECK(message.find("py") != std::string::npos);
  CHECK(error_line(kHeader + "abc,pelvis,0.1,0.2,-0.9,1,0,0,0,1\n", &message) == 2);
  CHECK(message.find("t is not") != std::string::npos);
  CHECK(error_line(kHeader + kRow0 + "0.01,pelvis,0.1,0.2,nan,1,0,0,0,1\n") == 3);
  CHECK(error_line(kHeader + kRow0 + "0.01,pelvis,inf,0.2,0,1,0,0,0,1\n") == 3);
  CHECK(error_line(kHeader + kRow0 + "0.01,pelvis, 0.1,0.2,0,1,0,0,0,1\n") == 3);
  CHECK(error_line(kHeader + kRow0 + "0.01,pelvis,,0.2,0,1,0,0,0,1\n") == 3);
  CHECK(error_line(kHeader + kRow0 + "0.01,pelvis,1e999,0.2,0,1,0,0,0,1\n") == 3);
  // Non-unit quaternion beyond the tolerance (and one within it).
  CHECK(error_line(kHeader + kRow0 + kRow1 + "0.02,pelvis,0,0,0,1.01,0,0,0,1\n", &message) == 4);
  CHECK(message.find("unit") != std::string::npos);
  CHECK(error_line(kHeader + kRow0 + "0.02,pelvis,0,0,0,0,0,0,0,1\n") == 3);
  CHECK(error_line(kHeader + kRow0 + "0.02,pelvis,0,0,0,1.0005,0,0,0,1\n") == -1);
  // Time going backwards (equal times are one step).
  CHECK(error_line(kHeader + kRow1 + kRow0, &message) == 3);
  CHECK(message.find("backwards") != std::string::npos);
  // A sensor twice in one step.
  CHECK(error_line(kHeader + kRow0 + "0,lhand,0,0,0,1,0,0,0,1\n" + kRow0, &message) == 4);
  CHECK(message.find("twice") != std::string::npos);
  // Unknown tracked flag.
  CHECK(error_line(kHeader + kRow0 + "0.01,pelvis,0,0,0,1,0,0,0,2\n", &message) == 3);
  CHECK(message.find("tracked") != std::string::npos);
  CHECK(error_line(kHeader + kRow0 + "0.01,pelvis,0,0,0,1,0,0,0,true\n") == 3);
  CHECK(error_line(kHeader + kRow0 + "0.01,pelvis,0,0,0,1,0,0,0,\n") == 3);
  // Bad sensor names.
  CHECK(error_line(kHeader + "0,,0,0,0,1,0,0,0,1\n") == 2);
  CHECK(error_line(kHeader + "0,a sensor,0,0,0,1,0,0,0,1\n") == 2);
  CHECK(error_line(kHeader + "0," + std::string(16, 'a') + ",0,0,0,1,0,0,0,1\n") == 2);
  CHECK(error_line(kHeader + "0," + std::string(15, 'a') + ",0,0,0,1,0,0,0,1\n") == -1);
  CHECK(error_line(kHeader + "0,\"pelvis\",0,0,0,1,0,0,0,1\n") == 2);
  // A missing file is line 0.
  const sim::RecordingReadResult missing = sim::read_recording_file("/nonexistent/recording.csv");
  REQUIRE_FALSE(missing.ok());
  CHECK(missing.error->line == 0);
}

TEST_CASE("the writer refuses what would not read back") {
  Recording r;
  r.sensors = {"pelvis"};
  r.steps.push_back({0.0, {RecordingSample{0, Vec3::Zero(), Quat::Identity(), true}}});
  r.steps.push_back({0.0, {RecordingSample{0, Vec3::Zero(), Quat::Identity(), true}}});  // same time: would merge
  std::string out = "unchanged";
  CHECK(sim::write_recording(r, out).has_value());
  CHECK(out == "unchanged");
  r.steps[1].time_s = 0.01;
  CHECK_FALSE(sim::write_recording(r, out).has_value());
  r.steps[1].samples.push_back(r.steps[1].samples[0]);  // a sensor twice
  CHECK(sim::check_recording(r).has_value());
  r.steps[1].samples.pop_back();
  r.steps[1].samples[0].orientation = Quat(2.0f, 0.0f, 0.0f, 0.0f);
  CHECK(sim::check_recording(r).has_value());
  r.steps[1].samples[0].orientation = Quat::Identity();
  r.steps[1].samples[0].position.x() = std::numeric_limits<float>::infinity();
  CHECK(sim::check_recording(r).has_value());
  r.steps[1].samples[0].position.x() = 0.0f;
  r.steps[1].samples[0].sensor = 1;
  CHECK(sim::check_recording(r).has_value());
  r.steps[1].samples[0].sensor = 0;
  r.sensors = {"pel vis"};
  CHECK(sim::check_recording(r).has_value());
}

TEST_CASE("the example of docs/recording-format.md reads") {
  const std::string text =
      "t,sensor,px,py,pz,qw,qx,qy,qz,tracked\n"
      "0,pelvis,0.4513,-1.2021,-0.9312,0.70711,0,0,0.70711,1\n"
      "0,lhand,0.9817,-0.6650,-1.3988,0.5,-0.5,0.5,-0.5,1\n"
      "0.008333,pelvis,0.4514,-1.2020,-0.9313,0.70711,0,0,0.70711,1\n"
      "0.008333,lhand,0.9817,-0.6650,-1.3988,0.5,-0.5,0.5,-0.5,0\n";
  const sim::RecordingReadResult r = sim::read_recording(text);
  REQUIRE(r.ok());
  CHECK(r.recording.steps.size() == 2);
  CHECK(r.recording.sensors == std::vector<std::string>{"pelvis", "lhand"});
  CHECK_FALSE(r.recording.steps[1].samples[1].tracked);
}

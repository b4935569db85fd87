// The live take's header (platform/live bvh_recorder.h): the Frames: count and the Frame Time
// rewritten in place by each sync, the frame time being the period the lines measure.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <unistd.h>

#include "sparsecap/live/bvh_recorder.h"

using namespace sparsecap;

namespace {

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// The value after "key" on its line.
std::string header_field(const std::string& text, const std::string& key) {
  const std::size_t at = text.find(key);
  REQUIRE(at != std::string::npos);
  const std::size_t begin = at + key.size();
  return text.substr(begin, text.find('\n', begin) - begin);
}

}  // namespace

TEST_CASE("the take's Frame Time is the measured period, unrounded, gaps left out, rewritten with each sync") {
  Skeleton skeleton;
  REQUIRE(skeleton.add_joint("hip", -1, Vec3(0, 1, 0)) == Result::ok);
  REQUIRE(skeleton.add_joint("abdomen", 0, Vec3(0, 0.2f, 0)) == Result::ok);
  const std::string path =
      (std::filesystem::temp_directory_path() / ("sparsecap_recorder_" + std::to_string(::getpid()) + ".bvh")).string();
  live::BvhRecorder recorder;
  // Opened with the calibration's estimate (60.6 Hz), as the daemon does.
  REQUIRE(recorder.open(path, skeleton, 1.0 / 60.6, 0.5, live::BvhRecorder::SyncMode::in_frame_loop) == "");
  // The shortest decimal of the estimate, right-aligned in the take's fixed-width field.
  CHECK(header_field(read_text(path), "Frame Time: ") == std::string(6, ' ') + "0.0165016501650165");
  CHECK(std::stod(header_field(read_text(path), "Frame Time: ")) == 1.0 / 60.6);
  const Pose pose = Pose::rest(skeleton);
  // A link-limited stream: 11,520 bytes/s, 190 bytes a cycle, 60.63 Hz; 1/round(rate) = 1/61 s.
  const double period = 190.0 / 11520.0;
  double t = 100.0;
  for (int i = 0; i < 120; ++i, t += period) REQUIRE(recorder.write_frame(pose, t) == Result::ok);
  // Synced at least once by now: the header on disk already holds the measured period.
  const std::string mid = read_text(path);
  CHECK(std::stod(header_field(mid, "Frame Time: ")) == doctest::Approx(period).epsilon(1e-7));
  CHECK(std::stoll(header_field(mid, "Frames: ")) >= 60);
  t += 2.0;  // a box reboot: 2 s without frames
  for (int i = 0; i < 80; ++i, t += period) REQUIRE(recorder.write_frame(pose, t) == Result::ok);
  recorder.close();
  const std::string text = read_text(path);
  std::filesystem::remove(path);
  CHECK(header_field(text, "Frames: ") == "       200");
  const double frame_time = std::stod(header_field(text, "Frame Time: "));
  CHECK(header_field(text, "Frame Time: ").size() == 24);  // fixed width: rewritten in place
  MESSAGE("frame time " << frame_time << " s against the period " << period << " s (1/61 s: " << 1.0 / 61.0 << ")");
  CHECK(frame_time == doctest::Approx(period).epsilon(1e-7));
  CHECK(200 * frame_time == doctest::Approx(200 * period).epsilon(0.001));  // the take lasts as long as the stream
  // The opening frame time must fit the fixed-width field.
  CHECK(recorder.open(path, skeleton, 12.0, 0.5) != "");
  std::filesystem::remove(path);
}

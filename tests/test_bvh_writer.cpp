// The one BVH writer (platform/bvh_writer.h): a take written whole and the same frames streamed
// are the same bytes; the live recorder's take of a stream equals `sparsecap replay`'s take of
// the same frames; the End Site rule; the header fields; what each mode does with a value that
// is not finite. Every take is read back with tools/bvh's reader.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include "bvh_test_helpers.h"
#include "sparsecap/live/bvh_recorder.h"
#include "sparsecap/platform/bvh_writer.h"
#include "sparsecap/tools/bvh.h"

using namespace sparsecap;

namespace {

std::string temp_path(const char* name) {
  return (std::filesystem::temp_directory_path() /
          ("sparsecap-writer-" + std::to_string(::getpid()) + "-" + name + ".bvh"))
      .string();
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// The awkward skeleton of the BVH suites plus a leaf without an End Site (it gets none).
Skeleton test_skeleton() {
  Skeleton skeleton = test::awkward_bvh_skeleton();
  REQUIRE(skeleton.add_joint("spine", 0, Vec3(0, 0.21f, -0.004f)) == Result::ok);
  return skeleton;
}

std::vector<Pose> test_poses(const Skeleton& skeleton, int count) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  std::vector<Pose> poses;
  for (int f = 0; f < count; ++f) {
    Pose pose = Pose::rest(skeleton);
    for (int j = 0; j < skeleton.joint_count(); ++j) {
      pose.local_rotations[static_cast<std::size_t>(j)] =
          Quat(unit(rng), unit(rng), unit(rng), unit(rng) + 2.0f).normalized();
    }
    // Tiny and large translations: both modes must spell them the same (fixed notation).
    pose.local_translations[0] = Vec3(unit(rng) * 3.0f, 1e-7f * unit(rng), 250.0f + unit(rng));
    poses.push_back(pose);
  }
  return poses;
}

}  // namespace

TEST_CASE("a take written whole and the same frames streamed are the same bytes") {
  const Skeleton skeleton = test_skeleton();
  const std::vector<Pose> poses = test_poses(skeleton, 40);
  const double frame_time = 4.13 / 247.0;
  const std::string whole_path = temp_path("whole");
  const std::string stream_path = temp_path("stream");
  REQUIRE_FALSE(platform::write_bvh_take(whole_path, skeleton, frame_time, poses).has_value());

  platform::BvhTakeStream stream;
  REQUIRE(stream.open(stream_path, skeleton, 0.5) == "");  // a provisional frame time
  // While open the header holds the count and frame time of the last rewrite.
  for (std::size_t f = 0; f < poses.size(); ++f) {
    REQUIRE(stream.append(poses[f]) == 0);
    if (f == 9) REQUIRE(stream.rewrite_fields(10, 0.25) == 0);
  }
  const std::string open_text = read_text(stream_path);
  const tools::BvhReadResult mid = tools::read_bvh(open_text, tools::BvhReadOptions{.trust_frame_lines = true});
  REQUIRE(mid.ok());
  CHECK(mid.header_frame_count == 10);
  CHECK(mid.header_frame_time_s == 0.25);
  CHECK(mid.clip.frame_count == 40);
  stream.close(poses.size(), frame_time);

  const std::string whole = read_text(whole_path);
  const std::string streamed = read_text(stream_path);
  std::filesystem::remove(whole_path);
  std::filesystem::remove(stream_path);
  CHECK(streamed == whole);
  CHECK(streamed.size() > 2000);

  // Any BVH reader reads it; the fields are the take's fixed widths; the frame time is exact.
  const tools::BvhReadResult read = tools::read_bvh(whole);
  REQUIRE_MESSAGE(read.ok(), read.error->message);
  CHECK(read.clip.frame_count == 40);
  CHECK(read.header_frame_time_s == frame_time);
  CHECK(whole.find("\nFrames: " + std::string(8, ' ') + "40\n") != std::string::npos);
  const std::size_t at = whole.find("Frame Time: ");
  REQUIRE(at != std::string::npos);
  CHECK(whole.find('\n', at) - (at + 12) == static_cast<std::size_t>(platform::kBvhTakeFieldWidths.frame_time));
  // The End Site rule: exactly the skeleton's End Sites, none on the bare leaf.
  REQUIRE(read.clip.joints.size() == 6);
  int end_sites = 0;
  for (const tools::BvhJoint& joint : read.clip.joints) end_sites += joint.has_end_site ? 1 : 0;
  CHECK(end_sites == 2);  // left_end, right (with a child)
  const int spine = read.clip.find_joint("spine");
  REQUIRE(spine >= 0);
  CHECK_FALSE(read.clip.joints[static_cast<std::size_t>(spine)].has_end_site);
  const int left = read.clip.find_joint("left");
  REQUIRE(left >= 0);
  CHECK_FALSE(read.clip.joints[static_cast<std::size_t>(left)].has_end_site);
  // No exponent anywhere: every value in fixed notation.
  CHECK(whole.find("e-") == std::string::npos);
  CHECK(whole.find("e+") == std::string::npos);
}

TEST_CASE("the live recorder's take of a stream is the bytes of sparsecap replay's take of the same frames") {
  const Skeleton skeleton = test_skeleton();
  const std::vector<Pose> poses = test_poses(skeleton, 300);
  // 128 Hz: the line times are exact binary fractions, so the measured period is exactly 1/128.
  const double period = 1.0 / 128.0;
  const std::string live_path = temp_path("live");
  const std::string replay_path = temp_path("replay");
#if SPARSECAP_TEST_NO_THREADS
  // Under the cross emulator (qemu-user cannot start threads here): the frame loop's sync only.
  const std::vector<live::BvhRecorder::SyncMode> modes = {live::BvhRecorder::SyncMode::in_frame_loop};
#else
  const std::vector<live::BvhRecorder::SyncMode> modes = {live::BvhRecorder::SyncMode::in_frame_loop,
                                                          live::BvhRecorder::SyncMode::background};
#endif
  for (const live::BvhRecorder::SyncMode mode : modes) {
    live::BvhRecorder recorder;
    REQUIRE(recorder.open(live_path, skeleton, 1.0 / 120.0, 0.05, mode) == "");  // the estimate
    double t = 1000.0;
    for (const Pose& pose : poses) {
      REQUIRE(recorder.write_frame(pose, t) == Result::ok);
      t += period;
    }
    recorder.close();
    CHECK(recorder.current_frame_time_s() == period);
    CHECK(recorder.syncs() > 0);
    REQUIRE_FALSE(platform::write_bvh_take(replay_path, skeleton, period, poses).has_value());
    const std::string live_take = read_text(live_path);
    CHECK(live_take == read_text(replay_path));
    CHECK(tools::read_bvh(live_take).ok());
  }
  std::filesystem::remove(live_path);
  std::filesystem::remove(replay_path);
}

TEST_CASE("a value that is not finite: the whole take is refused, the stream writes 0 and stays readable") {
  const Skeleton skeleton = test_skeleton();
  std::vector<Pose> poses = test_poses(skeleton, 3);
  poses[1].local_translations[0].x() = std::numeric_limits<float>::quiet_NaN();
  const std::string path = temp_path("nan");
  const auto error = platform::write_bvh_take(path, skeleton, 0.01, poses);
  REQUIRE(error.has_value());
  CHECK(error->message == "frame 1 channel 0 is not finite");
  CHECK_FALSE(std::filesystem::exists(path));

  platform::BvhTakeStream stream;
  REQUIRE(stream.open(path, skeleton, 0.01) == "");
  for (const Pose& pose : poses) REQUIRE(stream.append(pose) == 0);
  stream.close(poses.size(), 0.01);
  const tools::BvhReadResult read = tools::read_bvh(read_text(path));
  std::filesystem::remove(path);
  REQUIRE(read.ok());
  CHECK(read.clip.frame(1)[0] == 0.0f);
  CHECK(read.clip.frame(1)[1] ==
        (poses[1].local_translations[0].y() - skeleton.rest_offset(0).y()) * platform::kBvhTakeUnitsPerMetre);
}

TEST_CASE("the header fields: right-aligned, exact, refused when they would outgrow the field") {
  char field[64];
  CHECK(std::string(field, platform::format_bvh_frames_field(42, 10, field)) == "        42");
  CHECK(std::string(field, platform::format_bvh_frames_field(42, 0, field)) == "42");
  const double frame_time = 1.0 / 60.6;
  const std::string text(field, platform::format_bvh_frame_time_field(frame_time, 24, field));
  CHECK(text.size() == 24);
  CHECK(std::stod(text) == frame_time);
  // The longest shortest-decimal double fits the take's width.
  CHECK(platform::format_bvh_frame_time_field(-2.2250738585072014e-308, 0, field) - field <= 24);

  const Skeleton skeleton = test_skeleton();
  const std::string path = temp_path("fields");
  platform::BvhTakeStream stream;
  CHECK(stream.append(Pose::rest(skeleton)) == EBADF);
  REQUIRE(stream.open(path, skeleton, 0.01) == "");
  CHECK(stream.rewrite_fields(10'000'000'000ull, 0.01) == EINVAL);  // 11 digits
  CHECK(stream.rewrite_fields(1, std::numeric_limits<double>::infinity()) == EINVAL);
  CHECK(stream.rewrite_fields(0, 0.02) == 0);
  stream.close(0, 0.02);
  const tools::BvhReadResult read = tools::read_bvh(read_text(path));
  std::filesystem::remove(path);
  REQUIRE(read.ok());
  CHECK(read.header_frame_time_s == 0.02);
  CHECK(stream.open("/nonexistent-folder/take.bvh", skeleton, 0.01) != "");
}

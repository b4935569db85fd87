// Nothing lost, nothing hung: every reader refuses FIFOs, devices, folders and oversized files
// unread (platform open_input_file, the one place of that check); a header cannot promise more
// than its file holds; an impossible tracker sample is untracked and counted (core
// SampleGate); replay's frame time is the median step; and the BVH recorder never leaves a
// partial line when the disk fills or the file size limit is reached, and goes on in the same
// take when it can write again.
#include <doctest/doctest.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>

#include <fcntl.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "sparsecap/core/sample_gate.h"
#include "sparsecap/live/bvh_recorder.h"
#include "sparsecap/platform/mapped_file.h"
#include "sparsecap/platform/text_file.h"
#include "sparsecap/replay/recording.h"
#include "sparsecap/tools/bvh.h"

using namespace sparsecap;

namespace {

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

/// A scratch folder holding a FIFO, a folder and a 2 GB sparse file; removed at the end.
struct SpecialFiles {
  std::filesystem::path dir, fifo, folder, sparse;
  SpecialFiles() {
    dir = std::filesystem::temp_directory_path() / ("sparsecap-files-" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir / "folder");
    folder = dir / "folder";
    fifo = dir / "fifo";
    REQUIRE(::mkfifo(fifo.c_str(), 0644) == 0);
    sparse = dir / "sparse";
    { std::ofstream(sparse) << ""; }
    std::filesystem::resize_file(sparse, 2ull << 30);
  }
  ~SpecialFiles() { std::filesystem::remove_all(dir); }
};

Skeleton two_joints() {
  Skeleton s;
  REQUIRE(s.add_joint("hip", kNoJoint, Vec3(0, 1, 0)) == Result::ok);
  REQUIRE(s.add_joint("knee", 0, Vec3(0, -0.5f, 0)) == Result::ok);
  return s;
}

}  // namespace

TEST_CASE("every reader refuses a FIFO, a device, a folder and a file over its limit, at once and by name") {
  SpecialFiles files;
  const double start = now_s();
  for (const std::string& path :
       {files.fifo.string(), std::string("/dev/zero"), files.folder.string(), files.sparse.string()}) {
    CAPTURE(path);
    std::string text;
    const auto e = platform::read_text_file(path, text);
    REQUIRE(e.has_value());
    CHECK(e->line == 0);
    CHECK(text.empty());
    const tools::BvhReadResult bvh = tools::read_bvh_file(path);
    REQUIRE_FALSE(bvh.ok());
    CHECK(bvh.error->format(path).rfind(path + ": ", 0) == 0);
    const replay::RecordingReadResult rec = replay::read_recording_file(path);
    REQUIRE_FALSE(rec.ok());
    CHECK(rec.error->format(path).rfind(path + ": ", 0) == 0);
  }
  CHECK(now_s() - start < 2.0);
  std::string text;
  CHECK(platform::read_text_file(files.fifo, text)->message == "is a FIFO: not read");
  CHECK(platform::read_text_file("/dev/zero", text)->message == "is a character device: not read");
  CHECK(platform::read_text_file(files.folder, text)->message == "is a directory: not read");
  CHECK(platform::read_text_file(files.sparse, text)->message ==
        "is 2147483648 bytes, more than the limit of " + std::to_string(platform::kMaxTextFileBytes));
  { std::ofstream(files.dir / "small") << "0123456789"; }
  CHECK(platform::read_text_file(files.dir / "small", text, 9)->message == "is 10 bytes, more than the limit of 9");
  CHECK(platform::read_text_file(files.dir / "small", text, 10) == std::nullopt);
  CHECK(text == "0123456789");
  // The blob mapping shares the check: a folder says so.
  platform::MappedFile mapped;
  CHECK(mapped.open(files.folder.c_str()) == Result::io_error);
  CHECK(std::string(mapped.error_message()) == "is a directory");
  CHECK(mapped.open("/dev/zero") == Result::io_error);
  CHECK(std::string(mapped.error_message()) == "is a character device");
}

TEST_CASE("a BVH header over a hierarchy without channels cannot promise more frames than lines") {
  const std::string hierarchy =
      "HIERARCHY\nROOT a\n{\n\tOFFSET 0 0 0\n\tCHANNELS 0\n\tEnd Site\n\t{\n\t\tOFFSET 0 1 0\n\t}\n}\nMOTION\n";
  const double start = now_s();
  const tools::BvhReadResult lying = tools::read_bvh(hierarchy + "Frames: 10000000\nFrame Time: 0.01\n\n\n\n");
  CHECK(now_s() - start < 0.5);
  REQUIRE_FALSE(lying.ok());
  CHECK(lying.error->message.find("declares 10000000 frames but only") != std::string::npos);
  const tools::BvhReadResult honest = tools::read_bvh(hierarchy + "Frames: 3\nFrame Time: 0.01\n\n\n\n");
  REQUIRE(honest.ok());
  CHECK(honest.clip.frame_count == 3);
}

TEST_CASE("an impossible sample is untracked for that step, counted, and holds the last accepted reading") {
  SampleGate gate;
  TrackerFrame f;
  f.sensor_count = 2;
  for (int i = 0; i < 2; ++i) {
    f.samples[static_cast<std::size_t>(i)].position = Vec3(1, 2, -1);
    f.samples[static_cast<std::size_t>(i)].tracked = true;
  }
  CHECK(gate.apply(&f) == 0);
  struct Case {
    Vec3 position;
    bool plausible;
  };
  const float inf = std::numeric_limits<float>::infinity();
  double t = 0.0;
  for (const Case& c : {Case{Vec3(3.4e38f, 0, 0), false}, Case{Vec3(1, 1e30f, 1), false}, Case{Vec3(inf, 0, 0), false},
                        Case{Vec3(150, 0, 0), false}, Case{Vec3(1, 2, 5), false},  // 6 m in 1/60 s: no body moves so
                        Case{Vec3(1.2f, 2, -1), true}}) {
    t += 1.0 / 60.0;
    f.time_s = t;
    f.samples[0].position = c.position;
    f.samples[0].tracked = true;
    f.samples[1].tracked = true;
    CAPTURE(c.position.transpose());
    CHECK(gate.apply(&f) == (c.plausible ? 0 : 1));
    CHECK(f.samples[0].tracked == c.plausible);
    CHECK(f.samples[1].tracked);
    if (!c.plausible) CHECK(f.samples[0].position.isApprox(Vec3(1, 2, -1)));
  }
  CHECK(gate.rejected() == 5);
  // A sensor far away after a long dropout is fine: the reach grows with the time.
  f.time_s = t + 2.0;
  f.samples[0].position = Vec3(20, 2, -1);
  CHECK(gate.apply(&f) == 0);
  // A quaternion far from unit length is impossible too.
  f.time_s += 0.01;
  f.samples[0].orientation = Quat(2, 0, 0, 0);
  CHECK(gate.apply(&f) == 1);
}

TEST_CASE("a recording with one 3.4e38 sample: that step untracked and counted, every step kept") {
  std::string csv = std::string(replay::kRecordingHeader) + "\n";
  for (int k = 0; k < 20; ++k) {
    const std::string t = std::to_string(k / 60.0);
    csv += t + ",pelvis," + (k == 7 ? "3.4e38" : "0.1") + ",-0.3,-0.95,1,0,0,0,1\n";
    csv += t + ",lhand,0.2,-1,-1.4,1,0,0,0,1\n";
  }
  const replay::RecordingReadResult read = replay::read_recording(csv);
  REQUIRE(read.ok());
  SensorSet set;
  REQUIRE(set.add("pelvis", 0) == Result::ok);
  REQUIRE(set.add("lhand", 1) == Result::ok);
  std::uint64_t rejected = 0;
  const std::vector<TrackerFrame> frames = replay::to_tracker_frames(read.recording, set, &rejected);
  REQUIRE(frames.size() == 20);
  CHECK(rejected == 1);
  CHECK_FALSE(frames[7].samples[0].tracked);
  CHECK(frames[7].samples[0].position.isApprox(Vec3(0.1f, -0.3f, -0.95f)));
  CHECK(frames[8].samples[0].tracked);
}

TEST_CASE("replay's frame time is the median step, and gaps are reported") {
  std::string csv = std::string(replay::kRecordingHeader) + "\n";
  double t = 0.0;
  for (int k = 0; k < 744; ++k) {
    if (k == 400) t += 1000.0;  // one 1000 s pause
    char row[128];
    std::snprintf(row, sizeof row, "%.17g,pelvis,0,0,0,1,0,0,0,1\n", t);
    csv += row;
    t += 1.0 / 60.0;
  }
  const replay::RecordingReadResult read = replay::read_recording(csv);
  REQUIRE(read.ok());
  const replay::StepTiming timing = replay::step_timing(read.recording);
  CHECK(timing.median_step_s == doctest::Approx(1.0 / 60.0).epsilon(1e-6));
  CHECK(timing.gaps == 1);
  CHECK(timing.longest_step_s == doctest::Approx(1000.0 + 1.0 / 60.0));
  CHECK(timing.longest_step_end_s == doctest::Approx(1000.0 + 400.0 / 60.0));
}

TEST_CASE("a take path is checked at start: a missing folder, /dev/full, a directory") {
  const std::filesystem::path dir = std::filesystem::temp_directory_path();
  CHECK(live::BvhRecorder::check_path((dir / "sparsecap-take-ok.bvh").string()) == "");
  CHECK(live::BvhRecorder::check_path("/nonexistent-sparsecap/take.bvh").find("No such file or directory") !=
        std::string::npos);
  CHECK(live::BvhRecorder::check_path("/dev/full") ==
        "/dev/full: is a character device (a take must be a regular file)");
  CHECK(live::BvhRecorder::check_path(dir.string()).find("is a directory") != std::string::npos);
}

namespace {

/// Writes frames until the file cannot grow, then `after` more once it can: the take must
/// read back with a plain BVH reader (exact count, no torn line), holding every frame written.
void check_fill_and_resume(const std::string& path, const std::function<void()>& fill,
                           const std::function<void()>& free_space) {
  const Skeleton skeleton = two_joints();
  live::BvhRecorder recorder;
  REQUIRE(recorder.open(path, skeleton, 1.0 / 60.0, 0.05, live::BvhRecorder::SyncMode::in_frame_loop) == "");
  Pose pose = Pose::rest(skeleton);
  int failures = 0;
  fill();
  for (int i = 0; i < 20000 && failures < 50; ++i) {
    pose.local_rotations[1] = Quat(Eigen::AngleAxisf(0.001f * static_cast<float>(i), Vec3::UnitX()));
    if (recorder.write_frame(pose, i / 60.0) != Result::ok) {
      ++failures;
      CHECK(recorder.writing_failed());
    }
  }
  REQUIRE(failures == 50);
  const std::uint64_t before = recorder.frames_written();
  CHECK(before > 0);
  free_space();
  for (int i = 0; i < 100; ++i) REQUIRE(recorder.write_frame(pose, 1000.0 + i / 60.0) == Result::ok);
  CHECK_FALSE(recorder.writing_failed());
  CHECK(recorder.frames_written() == before + 100);
  CHECK(recorder.frames_lost() == 50);
  recorder.close();
  const tools::BvhReadResult take = tools::read_bvh_file(path);  // no trust_frame_lines: a plain reader
  REQUIRE_MESSAGE(take.ok(), take.error->format(path));
  CHECK(static_cast<std::uint64_t>(take.clip.frame_count) == before + 100);
}

}  // namespace

TEST_CASE("the file size limit (EFBIG) during a take: no partial line, the take goes on when it can") {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("sparsecap-efbig-" + std::to_string(::getpid()) + ".bvh")).string();
  struct sigaction ignore {
  }, previous{};
  ignore.sa_handler = SIG_IGN;
  sigaction(SIGXFSZ, &ignore, &previous);  // as the daemon does
  rlimit saved{};
  REQUIRE(::getrlimit(RLIMIT_FSIZE, &saved) == 0);
  check_fill_and_resume(
      path,
      [&] {
        rlimit small = saved;
        small.rlim_cur = 64 * 1024 + 37;  // not on a line boundary
        REQUIRE(::setrlimit(RLIMIT_FSIZE, &small) == 0);
      },
      [&] { REQUIRE(::setrlimit(RLIMIT_FSIZE, &saved) == 0); });
  sigaction(SIGXFSZ, &previous, nullptr);
  std::filesystem::remove(path);
}

TEST_CASE("a full disk (a 200 KiB tmpfs) during a take: no partial line, the same take goes on when space returns") {
  const std::filesystem::path mount =
      std::filesystem::temp_directory_path() / ("sparsecap-tmpfs-" + std::to_string(::getpid()));
  std::filesystem::create_directories(mount);
  if (::geteuid() != 0 || ::mount("tmpfs", mount.c_str(), "tmpfs", 0, "size=200k") != 0) {
    MESSAGE("skipped: mounting a tmpfs needs root (the EFBIG case covers the same path)");
    std::filesystem::remove(mount);
    return;
  }
  const std::string path = (mount / "take.bvh").string();
  const std::string filler = (mount / "filler").string();
  check_fill_and_resume(
      path,
      [&] {
        // Fill all but about 20 KiB: the take fills the rest.
        std::ofstream out(filler, std::ios::binary);
        const std::string block(4096, 'x');
        for (int i = 0; i < 45; ++i) out << block;
      },
      [&] { std::filesystem::remove(filler); });
  ::umount(mount.c_str());
  std::filesystem::remove(mount);
}

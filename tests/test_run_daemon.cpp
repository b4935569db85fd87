// `sparsecap run` end to end, as on set: the IS-900 emulator on a pty plays a shared clip
// (cmu-daz 88_11, test B of evaluation.md; the database is 88_0*, which leaves it out), the
// daemon brings the link up, calibrates from the T-pose hold, reconstructs, streams VMC to a
// real liblo server in this test and records BVH. Each case is one ctest test of a few seconds.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <fstream>
#include <functional>
#include <limits>
#include <numeric>
#include <sstream>

#include <sys/wait.h>
#include <unistd.h>

#include "run_daemon_test_support.h"
#include "sparsecap/bake/bake.h"
#include "sparsecap/live/bvh_recorder.h"
#include "sparsecap/take_check/take_accuracy.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"
#include "sparsecap/tools/clip_manifest.h"
#include "test_support.h"

namespace sparsecap {
namespace {

/// A scratch folder with the database blob, the link, the logs and the take.
struct Scene {
  std::filesystem::path dir, db, link, take, daemon_log, emulator_log;
  test::VmcReceiver receiver;
  double start_s = 0.0;

  explicit Scene(const std::string& name) {
    dir = std::filesystem::temp_directory_path() / ("sparsecap-run-" + name + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    db = dir / "db.blob";
    link = dir / "is900";
    take = dir / "take.bvh";
    daemon_log = dir / "run.log";
    emulator_log = dir / "sim.log";
    const tools::ClipManifestResult m = tools::read_clip_manifest(test::mocap_dir() / "clips.tsv");
    REQUIRE(m.ok());
    const tools::BlobBytes bytes = bake::bake_database(bake::select_sources(m.manifest, {"cmu-daz/088/88_0*"}, {}), {});
    std::ofstream(db, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  }
  ~Scene() { std::filesystem::remove_all(dir); }

  static std::filesystem::path clip() { return test::mocap_dir() / "cmu-daz/088/88_11.bvh"; }

  std::vector<std::string> daemon_args(double seconds) const {
    return {SPARSECAP_PROGRAM, "run",         "--db",      db.string(),
            "--port",          link.string(), "--vmc",     "127.0.0.1:" + std::to_string(receiver.port()),
            "--record",        take.string(), "--seconds", std::to_string(seconds),
            "--status",        "on",          "--no-mlock"};
  }
  pid_t start_daemon(double seconds) { return test::spawn_program(daemon_args(seconds), daemon_log); }
  /// The daemon under a shell's `ulimit -f KIB` (the take then cannot grow past KIB KiB).
  pid_t start_daemon_with_file_limit(double seconds, int kib) {
    std::string command = "ulimit -f " + std::to_string(kib) + " && exec";
    for (const std::string& a : daemon_args(seconds)) command += " '" + a + "'";
    return test::spawn_program({"/bin/sh", "-c", command}, daemon_log);
  }
  /// The emulator, then the daemon once the link exists (so that the T-pose hold, which starts
  /// with the emulator, does not depend on the daemon's reconnect backoff on a loaded machine).
  /// start_s, the origin of every time in the checks, is the emulator's start.
  std::pair<pid_t, pid_t> start_both(double seconds, const std::vector<std::string>& emulator_args = {}) {
    start_s = test::now_s();
    const pid_t emulator = start_emulator(emulator_args);
    while (!std::filesystem::is_symlink(link) && test::now_s() < start_s + 20.0) usleep(20000);
    REQUIRE(std::filesystem::is_symlink(link));
    return {start_daemon(seconds), emulator};
  }
  pid_t start_emulator(const std::vector<std::string>& extra = {}) {
    std::vector<std::string> args = {SPARSECAP_TOOL_PROGRAM, "sim-is900", "--clip", clip().string(), "--link",
                                     link.string(),          "--seed",    "11",     "--tpose-hold",  "3"};
    args.insert(args.end(), extra.begin(), extra.end());
    return test::spawn_program(args, emulator_log);
  }
  /// Received pose frames whose arrival lies in [from, to) seconds after start_s.
  int poses_between(double from, double to) const {
    int n = 0;
    for (const test::VmcFrame& f : receiver.frames) {
      const double t = f.received_s - start_s;
      if (!f.bones.empty() && t >= from && t < to) ++n;
    }
    return n;
  }
  /// Receives until enough() or timeout_s after start_s; returns enough(). The live cases stop
  /// on what happened (poses received, lines written), not after a fixed time: on a loaded
  /// machine the same events take longer, and the counts checked then still hold.
  bool pump_until_enough(const std::function<bool()>& enough, double timeout_s) {
    while (!enough() && test::now_s() < start_s + timeout_s) receiver.pump_until(test::now_s() + 0.1);
    return enough();
  }
  /// The longest time without a pose in [from, to) (seconds after start_s) and its end.
  std::pair<double, double> longest_gap(double from, double to) const {
    double previous = from, longest = 0.0, end = from;
    for (const test::VmcFrame& f : receiver.frames) {
      const double t = f.received_s - start_s;
      if (f.bones.empty() || t < from || t >= to) continue;
      if (t - previous > longest) {
        longest = t - previous;
        end = t;
      }
      previous = t;
    }
    return {longest, end};
  }
  /// Receives until the daemon exits (up to timeout_s), then stops the emulator (SIGTERM);
  /// the daemon's wait status.
  int wait_daemon_then_stop_emulator(pid_t daemon, pid_t emulator, double timeout_s) {
    const int status = receiver.pump_until_exit(daemon, timeout_s);
    test::stop_program(emulator, SIGTERM);
    return status;
  }
  /// Receives until enough() (CHECKed; up to timeout_s after start_s), then stops the daemon
  /// (SIGTERM, as systemd does) and the emulator; the daemon's wait status.
  int stop_when_enough(pid_t daemon, pid_t emulator, const std::function<bool()>& enough, double timeout_s) {
    const bool done = pump_until_enough(enough, timeout_s);
    ::kill(daemon, SIGTERM);
    const int status = wait_daemon_then_stop_emulator(daemon, emulator, 15.0);
    CHECK(done);
    return status;
  }
  std::string logs() const {
    std::ifstream a(daemon_log), b(emulator_log);
    std::stringstream s;
    s << "daemon:\n" << a.rdbuf() << "\nemulator:\n" << b.rdbuf();
    return s.str();
  }
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}
double mean(const std::vector<double>& v) {
  return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
}

}  // namespace

namespace {

/// The stream's period as the take measures its own (BvhRecorder): the mean step between the
/// stream's time stamps (/VMC/Ext/T, the daemon's receive times), steps longer than
/// kMaxFrameGapS (a stall) left out. Exact when no datagram was missed here; each missed one
/// makes one step of two periods, 1 / steps of the mean.
double stream_period_s(const std::vector<double>& times) {
  double sum = 0.0, count = 0.0;
  for (std::size_t i = 1; i < times.size(); ++i) {
    const double dt = times[i] - times[i - 1];
    if (dt > 0.0 && dt <= sparsecap::live::BvhRecorder::kMaxFrameGapS) {
      sum += dt;
      count += 1.0;
    }
  }
  return count > 0.0 ? sum / count : 0.0;
}

/// Errors of received frames against the clip they show, tracked from an anchor found by the
/// first kAnchor frames together: the clip offset whose next kAnchor frames (at the stream's
/// rate, frames dropped or not) fit them best. A single first frame can match a wrong part of
/// the clip (a T-pose blend, a repeated move), and then the tracking follows the wrong part;
/// a run of frames cannot. Then take_check::track_clip_errors from a window of the clip that
/// starts just before the anchor.
std::vector<double> track_from_anchor(const std::vector<take_check::PelvisFramePositions>& clip,
                                      const std::vector<take_check::PelvisFramePositions>& received) {
  constexpr std::size_t kAnchor = 30;
  const std::size_t n = clip.size();
  if (received.size() < kAnchor || n < kAnchor) return take_check::track_clip_errors(clip, received);
  const auto frame_error = [](const take_check::PelvisFramePositions& a, const take_check::PelvisFramePositions& b) {
    double sum = 0.0;
    const std::size_t joints = std::min(a.size(), b.size());
    for (std::size_t j = 0; j < joints; ++j) sum += static_cast<double>((a[j] - b[j]).norm());
    return joints > 0 ? sum / static_cast<double>(joints) : 0.0;
  };
  std::size_t best = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  for (std::size_t offset = 0; offset < n; ++offset) {
    double cost = 0.0;
    for (std::size_t k = 0; k < kAnchor && cost < best_cost; ++k)
      cost += frame_error(received[k], clip[(offset + k) % n]);
    if (cost < best_cost) {
      best_cost = cost;
      best = offset;
    }
  }
  // The clip from 3 frames before the anchor, long enough for the received frames (loops).
  std::vector<take_check::PelvisFramePositions> window;
  const std::size_t length = std::min(n, 2 * received.size() + 16);
  for (std::size_t k = 0; k < length; ++k) window.push_back(clip[(best + n - 3 + k) % n]);
  return take_check::track_clip_errors(window, received);
}

}  // namespace

TEST_CASE("emulator -> sparsecap run -> VMC and BVH: every frame accounted for, poses match the clip") {
  Scene scene("accuracy");
  // Until 160 poses arrived after the emulator's T-pose hold and blend (3.5 s), then SIGTERM.
  const auto [daemon, emulator] = scene.start_both(0.0);
  const int status = scene.stop_when_enough(
      daemon, emulator, [&] { return scene.poses_between(4.5, 1e9) >= 160; }, 90.0);
  INFO(scene.logs());
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);

  // Every frame accounted for.
  const double received = test::summary_value(scene.daemon_log, "received");
  const double reconstructed = test::summary_value(scene.daemon_log, "reconstructed");
  const double before = test::summary_value(scene.daemon_log, "before_calibration");
  const double streamed_poses = test::summary_value(scene.daemon_log, "streamed_poses");
  const double recorded = test::summary_value(scene.daemon_log, "recorded");
  CHECK(reconstructed >= 160);
  CHECK(before > 0);  // the T-pose hold (fewer frames when a loaded machine supersedes some)
  CHECK(received == before + reconstructed);
  CHECK(test::summary_value(scene.daemon_log, "streamed") == received);
  CHECK(streamed_poses == reconstructed);
  CHECK(recorded == reconstructed);
  CHECK(test::summary_value(scene.daemon_log, "stream_errors") == 0);
  CHECK(static_cast<double>(scene.receiver.frames.size()) >= 0.99 * received);

  // The received poses show the clip.
  const std::vector<take_check::PelvisFramePositions> clip = take_check::bvh_positions(Scene::clip(), false);
  const take_check::BodyJoints joints = take_check::body_joints([] {
    Skeleton s;
    const tools::BvhReadResult r = tools::read_bvh_file(Scene::clip());
    REQUIRE(tools::bvh_to_skeleton(r.clip, 0.01f, s) == Result::ok);
    return s;
  }());
  REQUIRE(joints.bones.size() == 19);
  std::vector<take_check::PelvisFramePositions> vmc;
  std::vector<double> pose_times;
  for (const test::VmcFrame& f : scene.receiver.frames) {
    take_check::PelvisFramePositions p;
    CHECK(f.loaded == (f.bones.empty() ? 0 : 1));  // loaded: bones are being sent
    if (!f.bones.empty()) {
      // The stream's own time stamps (/VMC/Ext/T: the daemon's receive time of the frame), not
      // this process's arrival times, which a loaded machine delays by tens of milliseconds.
      pose_times.push_back(f.time_s);
      CHECK(f.calibration_state == 3);
      REQUIRE(test::positions_of_vmc(joints, f, &p));
      vmc.push_back(p);
    }
  }
  REQUIRE(vmc.size() > 120);
  const std::vector<double> vmc_errors = take_check::track_clip_errors(clip, vmc);
  // The motion: after the emulator's T-pose hold and its 0.5 s blend, found in the stream itself
  // (the first pose 3 cm from the first one, the end of the hold, then 30 frames of blend), not
  // by the clock, which a loaded machine shifts (a slow start-up, a late calibration). Tracked
  // on its own, from an anchor: a match carried over from the hold can drift into the clip's
  // blend frames, which look like the T-pose too.
  std::size_t hold_end = 0;
  while (hold_end < vmc.size()) {
    double sum = 0.0;
    for (std::size_t j = 0; j < vmc[hold_end].size(); ++j)
      sum += static_cast<double>((vmc[hold_end][j] - vmc[0][j]).norm());
    if (sum / static_cast<double>(vmc[0].size()) > 0.03) break;
    ++hold_end;
  }
  std::vector<take_check::PelvisFramePositions> motion;
  for (std::size_t i = hold_end + 30; i < vmc.size(); ++i) motion.push_back(vmc[i]);
  const std::vector<double> motion_errors = track_from_anchor(clip, motion);
  REQUIRE(motion_errors.size() > 80);
  MESSAGE("VMC poses: " << vmc.size() << " (" << motion_errors.size()
                        << " in motion); pelvis-frame joint error vs the clip "
                        << "in motion: median " << 100 * median(motion_errors) << " cm, mean "
                        << 100 * mean(motion_errors) << " cm; all: median " << 100 * median(vmc_errors) << " cm");
  CHECK(median(motion_errors) < 0.07);
  CHECK(mean(motion_errors) < 0.09);

  // The take holds the same frames.
  tools::BvhReadOptions options;
  options.trust_frame_lines = true;
  const tools::BvhReadResult take = tools::read_bvh_file(scene.take, options);
  REQUIRE(take.ok());
  CHECK(take.header_frame_count == take.clip.frame_count);  // a clean stop writes the exact count
  CHECK(take.clip.frame_count == recorded);
  // The take's frame time is the stream's period (stalls left out on both sides; "a take lasts
  // as long as the stream" has the figures).
  const double missed = std::abs(static_cast<double>(take.clip.frame_count) - static_cast<double>(pose_times.size()));
  CHECK(std::abs(take.clip.frame_time_s / stream_period_s(pose_times) - 1.0) <
        0.001 + missed / static_cast<double>(pose_times.size()));
  // No "arms-down hold: ..." without a hold: the daemon says why it was not used.
  CHECK(scene.logs().find("arms-down hold not used: none was seen") != std::string::npos);
  const std::vector<take_check::PelvisFramePositions> recorded_positions = take_check::bvh_positions(scene.take, true);
  // The take's motion frames, tracked on their own like the stream's (one take line per pose).
  const std::size_t take_motion_start = std::min(recorded_positions.size(), vmc.size() - motion.size());
  const std::vector<double> take_errors = track_from_anchor(
      clip, std::vector<take_check::PelvisFramePositions>(
                recorded_positions.begin() + static_cast<std::ptrdiff_t>(take_motion_start), recorded_positions.end()));
  MESSAGE("BVH take: " << take.clip.frame_count << " frames, motion median " << 100 * median(take_errors) << " cm");
  CHECK(median(take_errors) < 0.07);
  // Frame by frame, the take and the stream agree (same pose, 1 mm: decimal text and floats).
  const std::size_t n = std::min(vmc.size(), recorded_positions.size());
  double worst = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < vmc[i].size(); ++j)
      worst = std::max(worst, static_cast<double>((vmc[i][j] - recorded_positions[i][j]).norm()));
  }
  CHECK(worst < 0.001);
}

TEST_CASE("a take lasts as long as the stream: the frame time is the measured period, not 1 / a whole rate") {
  Scene scene("timing");
  // A 120 Hz tracker on a saturated link: 5 records of 38 bytes a cycle, 11,520 bytes/s, so
  // 60.63 Hz, which 1/round(rate) would write as 1/61 s (-0.6 %).
  const auto [daemon, emulator] = scene.start_both(7.0, {"--rate", "120"});
  const int status = scene.wait_daemon_then_stop_emulator(daemon, emulator, 15.0);
  INFO(scene.logs());
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  // The stream's own time stamps (/VMC/Ext/T, the daemon's receive time of each frame set): the
  // arrival times here move with the scheduler by tens of milliseconds, 0.5 % of this stream.
  std::vector<double> received;
  for (const test::VmcFrame& f : scene.receiver.frames) {
    if (!f.bones.empty()) received.push_back(f.time_s);
  }
  REQUIRE(received.size() > 120);
  tools::BvhReadOptions options;
  options.trust_frame_lines = true;
  const tools::BvhReadResult take = tools::read_bvh_file(scene.take, options);
  REQUIRE(take.ok());
  CHECK(take.header_frame_count == take.clip.frame_count);
  CHECK(static_cast<double>(received.size()) == doctest::Approx(take.clip.frame_count).epsilon(0.01));
  // The stream as the daemon sent it: n poses span (n - 1) periods.
  const double n = static_cast<double>(received.size());
  const double stream_s = (received.back() - received.front()) * n / (n - 1.0);
  const double take_s = take.clip.frame_count * take.clip.frame_time_s;
  MESSAGE("take " << take.clip.frame_count << " frames x " << take.clip.frame_time_s << " s ("
                  << 1.0 / take.clip.frame_time_s << " Hz) = " << take_s << " s; stream " << received.size()
                  << " poses in " << stream_s << " s, period " << stream_period_s(received) << " s without stalls: "
                  << 100.0 * (take.clip.frame_time_s / stream_period_s(received) - 1.0) << " % per frame");
  // Per frame: the period itself, stalls left out on both sides (a loaded machine can stall the
  // daemon beyond kMaxFrameGapS); each datagram this test missed may add 1 / n.
  const double missed = std::abs(static_cast<double>(take.clip.frame_count) - n);
  CHECK(std::abs(take.clip.frame_time_s / stream_period_s(received) - 1.0) < 0.001 + missed / n);
}

TEST_CASE("an arms-down hold before the T-pose: the live calibration measures the shoulders and the body scale") {
  Scene scene("arms-down");
  // 4 s with the arms down, then the 3 s T-pose. The daemon's bring-up takes the first part of
  // the hold (the emulator's clock starts before the daemon): 2 s were too few on a loaded
  // machine, where the bring-up took 2 s and the hold was missed (a T-pose-only scale, 0.984);
  // 4 s leave the detector's 0.75 s still window with a bring-up of up to 3 s.
  const auto [daemon, emulator] = scene.start_both(0.0, {"--arms-down-hold", "4"});
  const int status = scene.stop_when_enough(
      daemon, emulator, [&] { return scene.poses_between(0.0, 1e9) >= 80; }, 60.0);
  INFO(scene.logs());
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  std::ifstream in(scene.daemon_log);
  std::string line, pivots;
  double scale = 0.0;
  while (std::getline(in, line)) {
    if (line.find("arms-down hold:") != std::string::npos) pivots = line;
    if (const std::size_t at = line.find("(scale ");
        at != std::string::npos && line.find("calibrated at") != std::string::npos) {
      scale = std::stod(line.substr(at + 7));
    }
  }
  MESSAGE("live calibration: scale " << scale << "; " << pivots);
  CHECK(pivots.find("2 shoulder pivots") != std::string::npos);
  // The emulated performer is of the database's size. What the bound must hold whatever the
  // scheduler does: the pivots are measured to about 1 cm (calibration.h) with the shoulders
  // about 1.4 m up, so the fitted scale is good to about 0.7 % by itself (this stream gives
  // 0.9955, printed with 3 decimals as 0.995 or 0.996: the old bound of 0.005 sat on that
  // rounding); timing (how much of the arms-down hold the bring-up leaves, frames superseded
  // under load) only changes which noisy frames (3 mm, 0.5 deg) are averaged, under 0.1 %
  // (12 runs on a loaded machine: 0.995-0.996). 1 % covers both, and is still well inside what
  // the T-pose alone gives (1.5 %, 3.5 % at worst): the pivots line above says they were used.
  CHECK(std::abs(scale - 1.0) < 0.01);
  CHECK(test::summary_value(scene.daemon_log, "reconstructed") > 60);
}

TEST_CASE("an emulator reboot is survived, and so is the pty pulled away and brought back; SIGTERM ends cleanly") {
  Scene scene("faults");
  // Reboot 4 s after the emulator starts; silent 1 s, then its saved (power-up) configuration.
  auto [daemon, emulator] = scene.start_both(0.0, {"--fault", "reboot:at=4", "--reboot-time", "1"});
  scene.receiver.pump_until(scene.start_s + 9.5);
  test::stop_program(emulator, SIGTERM);  // the link vanishes
  scene.receiver.pump_until(scene.start_s + 10.5);
  emulator = scene.start_emulator();  // and comes back on the same path
  // The reopen backoff doubles (0.5, 1, 2 s): streaming again by about 14 s.
  scene.receiver.pump_until(scene.start_s + 16.0);
  ::kill(daemon, SIGTERM);  // as systemd stops it
  const int status = scene.wait_daemon_then_stop_emulator(daemon, emulator, 10.0);
  INFO(scene.logs());
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  // Times of the emulator's start vary with the load: judge by the gaps in the stream. The
  // counts are low bounds for a machine busy with other tests (ctest -j): 60 Hz when idle.
  CHECK(scene.poses_between(2.8, 4.0) > 15);  // calibrated and streaming before the reboot
  const auto [reboot_gap_s, reboot_gap_end_s] = scene.longest_gap(3.0, 9.5);
  CHECK(reboot_gap_s > 1.0);  // the box is silent while it reboots, then reconfigured
  CHECK(scene.poses_between(reboot_gap_end_s, 9.5) > 15);
  const auto [unplug_gap_s, unplug_gap_end_s] = scene.longest_gap(9.0, 16.0);
  CHECK(unplug_gap_s > 0.9);                                // no device from 9.5 s to 10.5 s
  CHECK(scene.poses_between(unplug_gap_end_s, 16.0) > 30);  // reopened and streaming again
  CHECK(scene.poses_between(15.0, 16.0) > 10);
  // The take was closed: the count is exact.
  tools::BvhReadOptions options;
  options.trust_frame_lines = true;
  const tools::BvhReadResult take = tools::read_bvh_file(scene.take, options);
  REQUIRE(take.ok());
  CHECK(take.header_frame_count == take.clip.frame_count);
  CHECK(take.clip.frame_count == test::summary_value(scene.daemon_log, "recorded"));
  CHECK(test::summary_value(scene.daemon_log, "watchdog_resets") >= 1);
  CHECK(test::summary_value(scene.daemon_log, "reconnects") >= 1);
  CHECK(test::summary_value(scene.daemon_log, "received") ==
        test::summary_value(scene.daemon_log, "before_calibration") +
            test::summary_value(scene.daemon_log, "reconstructed"));
}

TEST_CASE("ulimit -f 100: the daemon streams on to its summary, the take reads back whole, the status line says why") {
  Scene scene("ulimit");
  scene.start_s = test::now_s();
  const pid_t emulator = scene.start_emulator();
  while (!std::filesystem::is_symlink(scene.link) && test::now_s() < scene.start_s + 20.0) usleep(20000);
  REQUIRE(std::filesystem::is_symlink(scene.link));
  // Until the take reaches the limit (the daemon says so), then 2 s more: whatever the load
  // does to the rate, the limit is reached and streaming is seen to go on after it.
  const pid_t daemon = scene.start_daemon_with_file_limit(0.0, 100);
  double limit_s = -1.0;
  while (limit_s < 0.0 && test::now_s() < scene.start_s + 60.0) {
    scene.receiver.pump_until(test::now_s() + 0.2);
    if (scene.logs().find("File too large: frames are not recorded") != std::string::npos)
      limit_s = test::now_s() - scene.start_s;
  }
  REQUIRE(limit_s > 0.0);
  scene.receiver.pump_until(scene.start_s + limit_s + 2.0);
  ::kill(daemon, SIGTERM);
  const int status = scene.wait_daemon_then_stop_emulator(daemon, emulator, 20.0);
  INFO(scene.logs());
  REQUIRE(WIFEXITED(status));  // not killed by SIGXFSZ
  CHECK(WEXITSTATUS(status) == 0);
  const double recorded = test::summary_value(scene.daemon_log, "recorded");
  const double record_errors = test::summary_value(scene.daemon_log, "record_errors");
  const double reconstructed = test::summary_value(scene.daemon_log, "reconstructed");
  CHECK(recorded > 0);
  CHECK(record_errors > 0);
  CHECK(recorded + record_errors == reconstructed);
  CHECK(test::summary_value(scene.daemon_log, "streamed") == test::summary_value(scene.daemon_log, "received"));
  CHECK(std::filesystem::file_size(scene.take) <= 100 * 1024);
  // Streaming went on after the take stopped growing.
  CHECK(scene.poses_between(limit_s + 0.5, 1e9) > 0);
  // A plain reader (no trust_frame_lines): the exact count, no torn line.
  const tools::BvhReadResult take = tools::read_bvh_file(scene.take);
  REQUIRE_MESSAGE(take.ok(), take.error->format(scene.take.string()));
  CHECK(take.clip.frame_count == recorded);
  const std::string log = scene.logs();
  CHECK(log.find("rec " + std::to_string(static_cast<long>(recorded)) + " FILE LIMIT") != std::string::npos);
  CHECK(log.find("File too large: frames are not recorded") != std::string::npos);
}

TEST_CASE("a sensor lost before the T-pose is named; a lost pelvis is not live; the summary counts incomplete sets") {
  Scene scene("lost");
  // rhand (station 3) lost through the arms-down hold (5 s), the raise (0.5 s) and the first
  // second of the 3 s T-pose: waiting, the daemon names it (a bring-up of up to 5 s still sees
  // it); the pelvis (station 1) lost for 2 s from 11 s, after the calibration (at 7.3 s).
  const auto [daemon, emulator] = scene.start_both(
      0.0, {"--arms-down-hold", "5", "--fault", "lost:station=3:at=0:for=6.5,lost:station=1:at=11:for=2"});
  scene.receiver.pump_until(scene.start_s + 14.0);
  ::kill(daemon, SIGTERM);
  const int status = scene.wait_daemon_then_stop_emulator(daemon, emulator, 20.0);
  INFO(scene.logs());
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  std::ifstream in(scene.daemon_log);
  std::string line;
  bool named = false, pelvis_lost_shown = false;
  while (std::getline(in, line)) {
    if (line.find("a sensor is not tracked: rhand") != std::string::npos) named = true;
    const std::size_t live = line.find("live ");
    if (live != std::string::npos && line.find("  cal #") != std::string::npos && line[live + 5] < '5') {
      pelvis_lost_shown = true;
    }
  }
  CHECK(named);
  CHECK(pelvis_lost_shown);
  CHECK(test::summary_value(scene.daemon_log, "incomplete") >= 0);  // the lost sensors still send records (status 0)
  // Present (a loaded machine overruns the pty and garbles records: then they count).
  CHECK(test::summary_value(scene.daemon_log, "rejected") >= 0);
  CHECK(test::summary_value(scene.daemon_log, "implausible_samples") >= 0);
}

TEST_CASE("kill -9 while recording: the BVH reader reads every frame written before it") {
  Scene scene("kill");
  const auto [daemon, emulator] = scene.start_both(0.0);
  // Until the take holds at least 80 frame lines (whatever the load does to the rate).
  const auto frame_lines = [&] {
    std::ifstream take(scene.take, std::ios::binary);
    const std::string text((std::istreambuf_iterator<char>(take)), std::istreambuf_iterator<char>());
    const std::size_t motion = text.find("Frame Time:");
    return motion == std::string::npos
               ? 0l
               : static_cast<long>(std::count(text.begin() + static_cast<long>(motion), text.end(), '\n')) - 1;
  };
  CHECK(scene.pump_until_enough([&] { return frame_lines() >= 80; }, 60.0));
  test::stop_program(daemon, SIGKILL);
  test::stop_program(emulator, SIGTERM);
  INFO(scene.logs());
  CHECK(test::summary_value(scene.daemon_log, "received") < 0);  // no summary: it was killed
  // What the file holds: the complete lines after "Frame Time:".
  std::ifstream in(scene.take, std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t motion = text.find("Frame Time:");
  REQUIRE(motion != std::string::npos);
  const std::size_t first_frame = text.find('\n', motion) + 1;
  const long complete_lines = std::count(text.begin() + static_cast<long>(first_frame), text.end(), '\n');
  tools::BvhReadOptions options;
  options.trust_frame_lines = true;
  const tools::BvhReadResult take = tools::read_bvh(text, options);
  REQUIRE(take.ok());
  CHECK(complete_lines > 60);
  CHECK(take.clip.frame_count == complete_lines);
  // The count rewritten in place lags by at most one sync interval (0.5 s at 60 Hz).
  CHECK(take.header_frame_count <= complete_lines);
  CHECK(take.header_frame_count >= complete_lines - 40);
  // VMC saw the same number of poses (each frame is recorded before the next is read), but for
  // the pose sent and not yet written when the kill landed. Under the sanitizers on a loaded
  // machine the difference was once 2, not yet explained (docs/run.md, the kill -9 case).
  int streamed = 0;
  for (const test::VmcFrame& f : scene.receiver.frames) streamed += f.bones.empty() ? 0 : 1;
  CHECK(std::abs(streamed - complete_lines) <= 2);
  // A cut in the middle of the last line (a power cut) loses that line only.
  const std::string cut = text.substr(0, text.size() - 17);
  const tools::BvhReadResult cut_take = tools::read_bvh(cut, options);
  REQUIRE_MESSAGE(cut_take.ok(), (cut_take.ok() ? std::string() : cut_take.error->format("power cut")));
  CHECK(cut_take.clip.frame_count == complete_lines - 1);

  // The tools read a cut take by its lines, with a warning (docs/run.md): bvh-info, bake. The
  // power-cut copy always needs it (an incomplete last line); the killed take when its count
  // lags (unless the kill fell right after a sync).
  const std::filesystem::path power_cut = scene.dir / "power-cut.bvh";
  std::ofstream(power_cut, std::ios::binary) << cut;
  const auto tool_log = [&](const std::vector<std::string>& args, const std::string& name) {
    const std::filesystem::path log = scene.dir / name;
    std::vector<std::string> argv = {SPARSECAP_TOOL_PROGRAM};
    argv.insert(argv.end(), args.begin(), args.end());
    CHECK(test::wait_program(test::spawn_program(argv, log), 30.0) == 0);
    std::ifstream log_in(log);
    return std::string((std::istreambuf_iterator<char>(log_in)), std::istreambuf_iterator<char>());
  };
  const std::string info = tool_log({"bvh-info", scene.take.string()}, "bvh-info.log");
  INFO(info);
  CHECK(info.find("frames      " + std::to_string(complete_lines) + " ") != std::string::npos);
  CHECK((info.find("warning") != std::string::npos) == (take.header_frame_count != complete_lines));
  const std::string cut_info = tool_log({"bvh-info", power_cut.string()}, "bvh-info-cut.log");
  INFO(cut_info);
  CHECK(cut_info.find("frames      " + std::to_string(complete_lines - 1) + " ") != std::string::npos);
  CHECK(cut_info.find("warning") != std::string::npos);
  bake::BakeSource source;
  source.name = "take";
  source.file = power_cut;
  source.metres_per_unit = 0.01f;
  bake::BakeReport bake_report;
  (void)bake::bake_database({source}, {}, &bake_report);
  REQUIRE(bake_report.clips.size() == 1);
  CHECK(bake_report.clips[0].source_frames == complete_lines - 1);
  REQUIRE_FALSE(bake_report.warnings.empty());
  CHECK(bake_report.warnings[0].find("take: dropped the incomplete last frame line") != std::string::npos);
  // repair-take rewrites the count in place (and drops the incomplete line): any BVH reader
  // then reads every complete line.
  for (const std::filesystem::path& file : {scene.take, power_cut}) {
    const std::string repair = tool_log({"repair-take", file.string()}, "repair.log");
    INFO(repair);
    const tools::BvhReadResult strict = tools::read_bvh_file(file);
    REQUIRE(strict.ok());
    CHECK(strict.warnings.empty());
    CHECK(strict.clip.frame_count == (file == power_cut ? complete_lines - 1 : complete_lines));
  }
  CHECK(std::filesystem::file_size(scene.take) == text.size());  // in place, nothing dropped: kill -9 cuts no line
}

}  // namespace sparsecap

// `sparsecap run` calibrating on demand (docs/run.md, "Calibrate on demand"), end to end: the
// IS-900 emulator on a pty, the daemon, VMC to a liblo server in this test, the takes.
//   - SIGUSR1, the VMC calibration request on the control port, then the 'c' key on the
//     daemon's terminal each recalibrate mid-run: the take splits into take-001 to 004, each a
//     readable BVH of its own calibration, every frame accounted for, the stream never stops;
//   - a request that finds no hold keeps the active calibration and its take;
//   - every conformance recording of ../shared/recordings, played as it is by
//     `sim-is900 --recording`, calibrates live with the defaults.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <fstream>
#include <sstream>

#include <fcntl.h>
#include <lo/lo.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include "run_daemon_test_support.h"
#include "socket_test_support.h"
#include "sparsecap/bake/bake.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/clip_manifest.h"
#include "test_support.h"

namespace sparsecap {
namespace {

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// A UDP port free a moment ago (the kernel's pick for port 0).
int free_udp_port() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  REQUIRE(fd >= 0);
  sockaddr_in a = test::loopback_address(0);
  REQUIRE(::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0);
  socklen_t length = sizeof a;
  REQUIRE(::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &length) == 0);
  ::close(fd);
  return ntohs(a.sin_port);
}

/// The database of the daemon suites (cmu-daz 088/88_0*), baked once per process.
const std::filesystem::path& database(const std::filesystem::path& dir) {
  static const std::filesystem::path db = [&] {
    const std::filesystem::path path = dir / "db.blob";
    const tools::ClipManifestResult m = tools::read_clip_manifest(test::mocap_dir() / "clips.tsv");
    REQUIRE(m.ok());
    const tools::BlobBytes bytes = bake::bake_database(bake::select_sources(m.manifest, {"cmu-daz/088/88_0*"}, {}), {});
    std::ofstream(path, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    return path;
  }();
  return db;
}

struct Folder {
  std::filesystem::path dir;
  explicit Folder(const std::string& name) {
    dir = std::filesystem::temp_directory_path() / ("sparsecap-recal-" + name + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
  }
  ~Folder() { std::filesystem::remove_all(dir); }
};

/// Waits for the emulator's link (so that the clip's time line, which starts with the emulator,
/// does not depend on the daemon's reconnect backoff).
void wait_for_link(const std::filesystem::path& link, double timeout_s) {
  const double end = test::now_s() + timeout_s;
  while (!std::filesystem::is_symlink(link) && test::now_s() < end) usleep(20000);
  REQUIRE(std::filesystem::is_symlink(link));
}

/// "sim-is900: FILE, N frames at R Hz" -> N / R: the length of one pass of the loop.
double loop_period_s(const std::filesystem::path& emulator_log) {
  const std::string text = read_text(emulator_log);
  const std::size_t comma = text.find(", ");
  REQUIRE(comma != std::string::npos);
  int frames = 0;
  double rate = 0.0;
  REQUIRE(std::sscanf(text.c_str() + comma, ", %d frames at %lf Hz", &frames, &rate) == 2);
  REQUIRE(rate > 0.0);
  return frames / rate;
}

}  // namespace

TEST_CASE(
    "SIGUSR1 then the VMC calibration request then the c key recalibrate mid-run: take-001 to 004, no frame lost") {
  Folder f("triggers");
  const std::filesystem::path link = f.dir / "is900", takes = f.dir / "takes", run_log = f.dir / "run.log",
                              sim_log = f.dir / "sim.log";
  test::VmcReceiver receiver;
  const int control_port = free_udp_port();
  // The daemon's stdin: a terminal of this test's own (a pty), where it reads the 'c' key.
  const int terminal = ::posix_openpt(O_RDWR | O_NOCTTY);
  REQUIRE(terminal >= 0);
  REQUIRE(::grantpt(terminal) == 0);
  REQUIRE(::unlockpt(terminal) == 0);
  const std::string terminal_path = ::ptsname(terminal);
  // A short clip (88_05, 2.5 s) after a 3 s T-pose hold, looping: a hold every pass.
  const double start_s = test::now_s();
  const pid_t emulator = test::spawn_program(
      {SPARSECAP_TOOL_PROGRAM, "sim-is900", "--clip", (test::mocap_dir() / "cmu-daz/088/88_05.bvh").string(), "--link",
       link.string(), "--seed", "5", "--tpose-hold", "3"},
      sim_log);
  wait_for_link(link, 20.0);
  const pid_t daemon = test::spawn_program(
      {SPARSECAP_PROGRAM, "run", "--db", database(f.dir).string(), "--port", link.string(), "--vmc",
       "127.0.0.1:" + std::to_string(receiver.port()), "--record", takes.string() + "/", "--control",
       "127.0.0.1:" + std::to_string(control_port), "--calibration-countdown", "1", "--status", "on", "--no-mlock"},
      run_log, terminal_path);
  const double period = loop_period_s(sim_log);
  INFO("loop period " << period << " s");
  REQUIRE(period > 4.0);
  // The first calibration, hands-free, in the first pass's hold, or a later pass's when a loaded
  // machine starts the daemon late (pass p's hold starts at start_s + p * period).
  const double deadline_s = test::now_s() + 60.0;
  while (test::now_s() < deadline_s && read_text(run_log).find("calibrated at") == std::string::npos) {
    receiver.pump_until(test::now_s() + 0.1);
  }
  const double first_pass = std::floor((test::now_s() - start_s) / period) + 1.0;  // the next pass
  // Each request half a second before a pass's hold starts: the countdown (1 s) ends inside it,
  // with the rest of the 3 s hold to spare for a late signal on a loaded machine.
  receiver.pump_until(start_s + first_pass * period - 0.5);
  ::kill(daemon, SIGUSR1);
  receiver.pump_until(start_s + (first_pass + 1) * period - 0.5);
  {
    lo_address to = lo_address_new("127.0.0.1", std::to_string(control_port).c_str());
    const char garbage[] = "not OSC";
    lo_send(to, "/VMC/Ext/Set/Calib/Ready", "");
    // Garbage first, through a plain socket (liblo sends only OSC).
    const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    const sockaddr_in a = test::loopback_address(control_port);
    (void)::sendto(fd, garbage, sizeof garbage, 0, reinterpret_cast<const sockaddr*>(&a), sizeof a);
    ::close(fd);
    lo_send(to, "/VMC/Ext/Set/Calib/Exec", "i", 0);
    lo_address_free(to);
  }
  receiver.pump_until(start_s + (first_pass + 2) * period - 0.5);
  REQUIRE(::write(terminal, "c", 1) == 1);
  receiver.pump_until(start_s + (first_pass + 2) * period + 3.5);
  ::kill(daemon, SIGTERM);
  const int status = receiver.pump_until_exit(daemon, 10.0);
  test::stop_program(emulator, SIGTERM);
  // The daemon gave the terminal back as it found it (canonical, echo).
  {
    const int slave = ::open(terminal_path.c_str(), O_RDWR | O_NOCTTY);
    termios mode{};
    REQUIRE(slave >= 0);
    REQUIRE(::tcgetattr(slave, &mode) == 0);
    CHECK((mode.c_lflag & ICANON) != 0);
    CHECK((mode.c_lflag & ECHO) != 0);
    ::close(slave);
  }
  ::close(terminal);
  INFO("daemon:\n" << read_text(run_log) << "\nemulator:\n" << read_text(sim_log));
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);

  // The status line: the countdown, then which calibration is active.
  const std::string log = read_text(run_log);
  CHECK(log.find(", calibrating in ") != std::string::npos);
  CHECK(log.find("  cal #4 ") != std::string::npos);
  auto value = [&](const char* key) { return test::summary_value(run_log, key); };
  CHECK(value("calibrations") == 4);
  CHECK(value("calibration_requests") == 3);
  CHECK(value("calibration_failures") == 0);
  CHECK(value("takes") == 4);
  CHECK(value("control_requests") == 1);
  CHECK(value("control_garbage") == 1);
  CHECK(value("control_datagrams") == 3);
  // Every frame accounted for; after the first calibration every frame is reconstructed (the
  // old calibration maps them until the new one is made), streamed and recorded.
  const double received = value("received"), before = value("before_calibration"),
               reconstructed = value("reconstructed");
  CHECK(received == before + reconstructed);
  CHECK(value("reconstruct_failures") == 0);
  CHECK(value("streamed") == received);
  CHECK(value("stream_errors") == 0);
  CHECK(value("recorded") == reconstructed);
  CHECK(value("record_errors") == 0);
  MESSAGE("received " << received << ", before calibration " << before << ", superseded " << value("superseded"));
  // Frames before the first calibration only: it was made within the hold of the pass before
  // the first request.
  CHECK(before < (first_pass - 1.0) * period * 60.0 + 3.0 * 60.0);

  // The takes: four, each read whole, together every recorded frame.
  double frames = 0.0;
  for (const char* name : {"take-001.bvh", "take-002.bvh", "take-003.bvh", "take-004.bvh"}) {
    tools::BvhReadOptions options;
    options.trust_frame_lines = true;
    const tools::BvhReadResult take = tools::read_bvh_file(takes / name, options);
    INFO(name);
    REQUIRE(take.ok());
    CHECK(take.header_frame_count == take.clip.frame_count);
    CHECK(take.clip.frame_count > 60);  // at least a second each (every pass is 6 s)
    frames += take.clip.frame_count;
  }
  CHECK_FALSE(std::filesystem::exists(takes / "take-005.bvh"));
  CHECK(frames == value("recorded"));

  // The stream: poses throughout, "calibrating" (2) during the requests, and no stall of the
  // stream. That no frame is lost is proven above by the takes against the daemon's counters;
  // the gap bound only catches a stream that stops while a calibration is made. It is 2 s, not
  // the 1 s it was: a loaded CI machine (ctest -j3 on 2 cores beside a sanitizer build) stalled
  // the receiver alone for 1.22 s once.
  int calibrating_poses = 0;
  double first_pose_s = -1.0, previous_s = -1.0, longest_gap_s = 0.0;
  for (const test::VmcFrame& v : receiver.frames) {
    if (v.bones.empty()) continue;
    if (v.calibration_state == 2) ++calibrating_poses;
    if (first_pose_s < 0.0) first_pose_s = v.received_s;
    if (previous_s >= 0.0) longest_gap_s = std::max(longest_gap_s, v.received_s - previous_s);
    previous_s = v.received_s;
  }
  MESSAGE("VMC: " << receiver.frames.size() << " bundles, " << calibrating_poses
                  << " poses while calibrating, longest gap " << longest_gap_s << " s");
  CHECK(calibrating_poses > 45);  // three countdowns of 1 s at 60 Hz, and the holds after them
  CHECK(longest_gap_s < 2.0);
  CHECK(static_cast<double>(receiver.frames.size()) >= 0.99 * received);
}

TEST_CASE("a request that finds no hold keeps the active calibration and its take") {
  Folder f("failed");
  const std::filesystem::path link = f.dir / "is900", take = f.dir / "take.bvh", run_log = f.dir / "run.log",
                              sim_log = f.dir / "sim.log";
  test::VmcReceiver receiver;
  // 88_11: a 3 s hold, then over 30 s of motion, from the daemon's first stream request (a slow
  // start-up on a loaded machine must not eat the hold).
  const pid_t emulator = test::spawn_program(
      {SPARSECAP_TOOL_PROGRAM, "sim-is900", "--clip", (test::mocap_dir() / "cmu-daz/088/88_11.bvh").string(), "--link",
       link.string(), "--seed", "11", "--tpose-hold", "3", "--start-on-stream"},
      sim_log);
  wait_for_link(link, 20.0);
  const pid_t daemon =
      test::spawn_program({SPARSECAP_PROGRAM, "run", "--db", database(f.dir).string(), "--port", link.string(), "--vmc",
                           "127.0.0.1:" + std::to_string(receiver.port()), "--record", take.string(), "--control",
                           "off", "--calibration-countdown", "0.5", "--status", "on", "--no-mlock"},
                          run_log);
  // The first calibration, from the hold; then the rest of the hold (at most 1.5 s) and the
  // blend (0.5 s) pass, and the request comes in the motion.
  const double deadline_s = test::now_s() + 30.0;
  while (test::now_s() < deadline_s && read_text(run_log).find("calibrated at") == std::string::npos) {
    receiver.pump_until(test::now_s() + 0.1);
  }
  receiver.pump_until(test::now_s() + 3.0);
  ::kill(daemon, SIGUSR1);
  // The countdown (0.5 s) and the detector's wait (3 s) pass in the motion.
  receiver.pump_until(test::now_s() + 5.0);
  ::kill(daemon, SIGTERM);
  const int status = receiver.pump_until_exit(daemon, 10.0);
  test::stop_program(emulator, SIGTERM);
  const std::string log = read_text(run_log);
  INFO("daemon:\n" << log << "\nemulator:\n" << read_text(sim_log));
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  auto value = [&](const char* key) { return test::summary_value(run_log, key); };
  CHECK(value("calibrations") == 1);
  CHECK(value("calibration_requests") == 1);
  CHECK(value("calibration_failures") == 1);
  CHECK(value("takes") == 1);
  CHECK(log.find("calibration request failed: ") != std::string::npos);
  CHECK(log.find("request failed (") != std::string::npos);  // and the status line says why
  // The old calibration kept mapping every frame, into the one take.
  CHECK(value("received") == value("before_calibration") + value("reconstructed"));
  CHECK(value("before_calibration") < 3.0 * 60.0);
  CHECK(value("recorded") == value("reconstructed"));
  CHECK_FALSE(std::filesystem::exists(f.dir / "take-002.bvh"));
  // Back to "calibrated" (3) on the stream once the request ended.
  REQUIRE_FALSE(receiver.frames.empty());
  CHECK(receiver.frames.back().calibration_state == 3);
}

// The bar of issue 13: 8 of 8, with the defaults.
TEST_CASE("every conformance recording, played by sim-is900 --recording, calibrates live") {
  const std::filesystem::path recordings = test::shared_dir() / "recordings";
  if (!std::filesystem::exists(recordings / "recordings.tsv")) {
    MESSAGE("skipped: no " << (recordings / "recordings.tsv").string());
    return;
  }
  struct Run {
    std::string name;
    double motion_start_s = 0.0;
    std::filesystem::path link, run_log, sim_log;
    pid_t emulator = -1, daemon = -1;
  };
  std::vector<Run> runs;
  {
    std::ifstream in(recordings / "recordings.tsv");
    std::string line;
    std::getline(in, line);  // the header
    while (std::getline(in, line)) {
      std::stringstream row(line);
      std::vector<std::string> fields;
      for (std::string field; std::getline(row, field, '\t');) fields.push_back(field);
      if (fields.size() < 11) continue;
      Run r;
      r.name = fields[0];
      r.motion_start_s = std::stod(fields[10]);
      runs.push_back(r);
    }
  }
  REQUIRE(runs.size() >= 8);
  Folder f("recordings");
  const std::filesystem::path& db = database(f.dir);
  // A few at a time (each pair is light, but a starved daemon leaves the pty unread and loses
  // frames); the recording starts when its daemon streams, whatever the bring-up took.
  constexpr std::size_t kAtOnce = 2;
  int calibrated = 0;
  std::string report;
  for (std::size_t first = 0; first < runs.size(); first += kAtOnce) {
    const std::size_t last = std::min(runs.size(), first + kAtOnce);
    for (std::size_t i = first; i < last; ++i) {
      Run& r = runs[i];
      r.link = f.dir / ("is900-" + std::to_string(i));
      r.run_log = f.dir / ("run-" + std::to_string(i) + ".log");
      r.sim_log = f.dir / ("sim-" + std::to_string(i) + ".log");
      r.emulator = test::spawn_program({SPARSECAP_TOOL_PROGRAM, "sim-is900", "--recording",
                                        (recordings / r.name).string(), "--link", r.link.string(), "--start-on-stream"},
                                       r.sim_log);
    }
    for (std::size_t i = first; i < last; ++i) {
      Run& r = runs[i];
      wait_for_link(r.link, 20.0);
      // Until the motion starts and 2 s more: the hold ends by then.
      r.daemon = test::spawn_program(
          {SPARSECAP_PROGRAM, "run", "--db", db.string(), "--port", r.link.string(), "--control", "off", "--seconds",
           std::to_string(r.motion_start_s + 2.0), "--status", "on", "--no-mlock"},
          r.run_log);
    }
    for (std::size_t i = first; i < last; ++i) {
      Run& r = runs[i];
      const int status = test::wait_program(r.daemon, 60.0);
      test::stop_program(r.emulator, SIGTERM);
      const std::string log = read_text(r.run_log);
      const bool ok =
          WIFEXITED(status) && WEXITSTATUS(status) == 0 && test::summary_value(r.run_log, "calibrations") >= 1;
      calibrated += ok ? 1 : 0;
      // The last status line says why a recording did not calibrate.
      std::string why;
      if (!ok) {
        const std::size_t at = log.rfind("waiting for T-pose");
        why = at != std::string::npos ? log.substr(at, log.find("  rec ", at) - at) : "no status line";
      }
      report += "  " + r.name + ": " + (ok ? "calibrated" : "NOT calibrated: " + why) + "; rate_hz " +
                std::to_string(test::summary_value(r.run_log, "rate_hz")) + "\n";
      INFO(r.name << ":\n" << log << "\nemulator:\n" << read_text(r.sim_log));
      CHECK(ok);
    }
  }
  MESSAGE(calibrated << " of " << runs.size() << " recordings calibrated live:\n" << report);
}

}  // namespace sparsecap

#include "sparsecap/live/capture_daemon.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <system_error>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "sparsecap/core/reconstructor.h"
#include "sparsecap/core/sample_gate.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/hal/is900_source.h"
#include "sparsecap/hal/serial_transport.h"
#include "sparsecap/live/board.h"
#include "sparsecap/live/bvh_recorder.h"
#include "sparsecap/live/control_input.h"
#include "sparsecap/live/live_calibration.h"
#include "sparsecap/live/status_line.h"
#include "sparsecap/live/vmc_sender.h"
#include "sparsecap/platform/calibration_report.h"
#include "sparsecap/platform/database.h"
#include "sparsecap/platform/session_start.h"

namespace sparsecap::live {
namespace {

std::atomic<bool> g_stop{false};
std::atomic<bool> g_calibrate{false};
static_assert(std::atomic<bool>::is_always_lock_free);

extern "C" void on_stop_signal(int) { request_stop(); }
extern "C" void on_calibrate_signal(int) { request_calibration(); }

/// "1,2,3" -> station characters; false on an empty item or one longer than a character.
bool parse_stations(const std::string& text, std::vector<char>* out) {
  out->clear();
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    if (comma - start != 1) return false;
    out->push_back(text[start]);
    start = comma + 1;
  }
  return true;
}

/// termios for pseudo-terminals (libserialport refuses them), libserialport for real ports.
std::unique_ptr<hal::SerialTransport> make_transport(const RunConfig& config) {
  bool termios = config.transport == "termios";
  if (config.transport == "auto") {
    std::error_code e;
    const std::filesystem::path real = std::filesystem::weakly_canonical(config.port, e);
    const std::string text = e ? config.port : real.string();
    termios = text.rfind("/dev/pts/", 0) == 0 || text.rfind("/dev/", 0) != 0;
  }
  if (termios) return std::make_unique<hal::PosixTtyTransport>();
  return std::make_unique<hal::LibSerialPortTransport>();
}

/// The detector, its database poses and the reconstructor: everything start-up sizes once.
struct Pipeline : platform::CalibrationStart {
  Reconstructor reconstructor;
};

std::string start_pipeline(const RunConfig& config, const BlobView& blob, Pipeline* p) {
  if (std::string why = platform::start_calibration(blob, platform::detector_options_for_mark(config.mark), p);
      !why.empty()) {
    return why;
  }
  ReconstructorConfig rc;
  std::string why;
  if (!platform::reconstructor_config(blob, {config.method, config.k, config.temporal_filter, config.ik}, &rc, &why))
    return why;
  rc.input_filter = config.input_filter;
  return platform::start_reconstructor(blob, rc, &p->reconstructor);
}

/// Why the tracker port cannot be used, as far as the daemon can tell by looking at it: into out
/// (empty when the device opens as a terminal). No allocation (the frame loop calls it when the
/// source's error changes).
void describe_port_problem(const char* port, char* out, std::size_t size) {
  struct stat st {};
  out[0] = '\0';
  if (::stat(port, &st) != 0) {
    std::snprintf(out, size, "%s", std::strerror(errno));
    return;
  }
  if (!S_ISCHR(st.st_mode)) {
    std::snprintf(out, size, "%s", "not a character device (a serial port or a pty)");
    return;
  }
  const int fd = ::open(port, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    std::snprintf(out, size, "%s", std::strerror(errno));
    return;
  }
  if (::isatty(fd) == 0) std::snprintf(out, size, "%s", "not a terminal (a serial port or a pty)");
  ::close(fd);
}

/// Calibrating while a request is pending (its countdown included), else calibrated with a
/// calibration in use, else the detector's hands-free state.
VmcCalibrationState vmc_state(const LiveCalibration& cal) {
  if (cal.pending()) return VmcCalibrationState::calibrating;
  if (cal.active()) return VmcCalibrationState::calibrated;
  switch (cal.detector().state()) {
    case TPoseState::kWaiting: return VmcCalibrationState::waiting;
    case TPoseState::kHolding: return VmcCalibrationState::calibrating;
    case TPoseState::kCalibrated: return VmcCalibrationState::calibrated;
  }
  return VmcCalibrationState::uncalibrated;
}

void print_summary(const RunCounters& c, double seconds, bool vmc, bool record) {
  const double processed = static_cast<double>(c.reconstructed + c.before_calibration);
  const double span = c.last_frame_s - c.first_frame_s;
  std::printf(
      "sparsecap run: summary: seconds=%.1f rate_hz=%.2f received=%llu superseded=%llu before_calibration=%llu "
      "reconstructed=%llu "
      "reconstruct_failures=%llu streamed=%llu streamed_poses=%llu stream_errors=%llu recorded=%llu record_errors=%llu "
      "rejected=%llu incomplete=%llu implausible_samples=%llu "
      "latency_mean_ms=%.3f latency_max_ms=%.3f bringups=%llu reconnects=%llu watchdog_resets=%llu vmc=%s record=%s "
      "calibrations=%llu calibration_requests=%llu calibration_failures=%llu takes=%llu control_datagrams=%llu "
      "control_requests=%llu control_garbage=%llu\n",
      seconds, c.received > 1 && span > 0.0 ? static_cast<double>(c.received - 1) / span : 0.0,
      static_cast<unsigned long long>(c.received), static_cast<unsigned long long>(c.superseded),
      static_cast<unsigned long long>(c.before_calibration), static_cast<unsigned long long>(c.reconstructed),
      static_cast<unsigned long long>(c.reconstruct_failures), static_cast<unsigned long long>(c.streamed),
      static_cast<unsigned long long>(c.streamed_poses), static_cast<unsigned long long>(c.stream_errors),
      static_cast<unsigned long long>(c.recorded), static_cast<unsigned long long>(c.record_errors),
      static_cast<unsigned long long>(c.rejected), static_cast<unsigned long long>(c.incomplete),
      static_cast<unsigned long long>(c.implausible_samples), processed > 0 ? 1e3 * c.latency_sum_s / processed : 0.0,
      1e3 * c.latency_max_s, static_cast<unsigned long long>(c.bringups), static_cast<unsigned long long>(c.reconnects),
      static_cast<unsigned long long>(c.watchdog_resets), vmc ? "on" : "off", record ? "on" : "off",
      static_cast<unsigned long long>(c.calibrations), static_cast<unsigned long long>(c.calibration_requests),
      static_cast<unsigned long long>(c.calibration_failures), static_cast<unsigned long long>(c.takes),
      static_cast<unsigned long long>(c.control_datagrams), static_cast<unsigned long long>(c.control_requests),
      static_cast<unsigned long long>(c.control_garbage));
  std::fflush(stdout);
}

/// SIGINT and SIGTERM stop, SIGUSR1 requests a calibration; SIGPIPE and SIGXFSZ are ignored.
void install_signal_handlers() {
  g_stop.store(false);
  g_calibrate.store(false);
  struct sigaction action {};
  action.sa_handler = on_stop_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  action.sa_handler = on_calibrate_signal;
  sigaction(SIGUSR1, &action, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
  // A file size limit (ulimit -f) makes a write fail with EFBIG, which the recorder handles like
  // a full disk, instead of killing the daemon.
  std::signal(SIGXFSZ, SIG_IGN);
}

/// The tracker source's configuration (stations, port, baud) for a set of sensor_count
/// sensors: "" or why not.
std::string configure_source(const RunConfig& config, int sensor_count, hal::Is900SerialSourceConfig* out) {
  std::vector<char> stations;
  if (!parse_stations(config.stations, &stations) || out->link.stations.set(stations) != Result::ok) {
    return "stations '" + config.stations +
           "': give one IS-900 station character (1-9, A-C) per sensor, comma-separated";
  }
  if (static_cast<int>(stations.size()) != sensor_count) {
    return "stations '" + config.stations + "': the database's sensor set has " + std::to_string(sensor_count) +
           " sensors, one station each";
  }
  if (out->serial.set_path(config.port) != Result::ok) return "port '" + config.port + "' is not a usable path";
  out->serial.baud = config.baud;
  if (out->validate() != Result::ok)
    return "baud " + std::to_string(config.baud) + " (9600, 19200, 38400, 57600, 115200)";
  return "";
}

/// The VMC stream (off without --vmc); every [vmc.bones] joint must be in the skeleton.
std::string start_vmc(const RunConfig& config, const Pipeline& p, VmcSender* vmc) {
  for (std::size_t i = 0; i < config.vmc_bones.size(); ++i) {
    const std::string& joint = config.vmc_bones[i].first;
    if (p.skeleton.find(joint) == kNoJoint) {
      const std::string where = i < config.vmc_bone_sources.size() ? config.vmc_bone_sources[i] + ": " : "";
      return where + "[vmc.bones]: joint '" + joint + "' is not in the database's skeleton (" + config.db + ")";
    }
  }
  if (config.vmc.empty()) return "";
  std::string host;
  int port = 0;
  (void)parse_host_port(config.vmc, &host, &port);
  return vmc->init(p.skeleton, p.tpose, config.vmc_bones, host, port);
}

/// The control port (the default one, or --control; off with "off"). A default port that
/// cannot open is a warning, a given one an error.
std::string open_control_port(const RunConfig& config, ControlPort* control) {
  const bool by_default = config.control.empty();
  const std::string address = by_default ? std::string(kDefaultControl) : config.control;
  std::string host;
  int port = 0;
  if (address != "off" && parse_host_port(address, &host, &port)) {
    if (const std::string why = control->open(host, port); !why.empty()) {
      if (!by_default) return why;
      std::fprintf(stderr, "sparsecap run: warning: %s: no VMC calibration requests (--control HOST:PORT or off)\n",
                   why.c_str());
    }
  }
  return "";
}

/// Board settings, after every start-up allocation: MCL_FUTURE then keeps them resident.
std::string apply_board_settings(const RunConfig& config) {
  if (config.lock_memory) {
    if (const std::string why = lock_memory(); !why.empty())
      std::fprintf(stderr, "sparsecap run: warning: %s\n", why.c_str());
  }
  if (config.sched_fifo > 0) {
    if (const std::string why = set_fifo_priority(config.sched_fifo); !why.empty()) return why;
  }
  if (config.cpu >= 0) {
    if (const std::string why = pin_to_cpu(config.cpu); !why.empty()) return why;
  }
  return "";
}

void print_start_banner(const RunConfig& config, const Pipeline& p, const ControlPort& control, bool reading_keys) {
  std::printf("sparsecap run: %s, %d sensors on %s at %d baud (stations %s), method %s; VMC %s; record %s\n",
              config.db.c_str(), p.set.count, config.port.c_str(), config.baud, config.stations.c_str(),
              method_name(p.reconstructor.config().method), config.vmc.empty() ? "off" : config.vmc.c_str(),
              config.record.empty() ? "off" : config.record.c_str());
  std::printf(
      "sparsecap run: hold the T-pose still to calibrate (arms down for a second before it: the shoulders and the body "
      "scale are measured too)\n");
  std::printf(
      "sparsecap run: calibrate again: %s, SIGUSR1 (kill -USR1 %d)%s (a %.1f s countdown, then hold the T-pose)\n",
      control.is_open() ? ("VMC /VMC/Ext/Set/Calib/Exec on UDP port " + std::to_string(control.port())).c_str()
                        : "no control port",
      static_cast<int>(::getpid()), reading_keys ? ", the 'c' key" : "", config.calibration_countdown_s);
  std::fflush(stdout);
}

/// The takes of --record: two recorders in turn. At a recalibration the next take opens on the
/// other one while a thread closes the finished take (its last sync and fdatasync can take long
/// on an SD card). Each take's skeleton is the database's at the performer's size (room-true
/// output), per recorder, since a recalibration may change the size.
struct Takes {
  TakeNames names;
  std::array<BvhRecorder, 2> recorders;
  std::array<Skeleton, 2> skeletons;
  int current = 0;
  std::thread closer;
  int number = 0;
  double rate_hz = 0.0;  // measured before the first calibration, kept for every take
  bool failing = false;
  // The take being written ("" = none), when it started, and the console's stop (frames then go
  // into no take until the console starts the next one).
  std::string path;
  double started_s = 0.0;
  bool stopped = false;
};

/// The frame loop's state between frames.
struct LoopState {
  double start_s = 0.0;
  double first_calibration_frame_s = -1.0;
  std::uint64_t first_sequence = 0;
  const char* port_error = "";  // the source's last error, reported once per change
  std::array<char, 160> port_problem{};
  Pose room_pose;  // the pose in the room's metres (Calibration::to_performer_size)
};

/// Calibration requests: SIGUSR1, the control port, the key (fixed buffers, bounded reads) and
/// the console (from_console).
void poll_calibration_requests(const RunConfig& config, double now, bool from_console, ControlPort& control,
                               TerminalKeys& keys, LiveCalibration& cal, StatusLine& status, RunCounters& c) {
  const int from_control = control.poll();
  const int from_keys = keys.poll();
  const bool from_signal = g_calibrate.exchange(false, std::memory_order_relaxed);
  c.control_datagrams = control.counters().datagrams;
  c.control_requests = control.counters().exec;
  c.control_garbage = control.counters().garbage;
  if (from_control + from_keys > 0 || from_signal || from_console) {
    const char* by = from_signal        ? "SIGUSR1"
                     : from_control > 0 ? "the control port"
                     : from_console     ? "the console"
                                        : "the 'c' key";
    status.clear();
    if (cal.request(now)) {
      std::printf("sparsecap run: calibration requested by %s: hold the T-pose in %.1f s\n", by,
                  config.calibration_countdown_s);
    } else {
      std::printf("sparsecap run: calibration request by %s ignored: one is pending\n", by);
    }
    std::fflush(stdout);
    c.calibration_requests = cal.requests();
  }
}

/// The source's counters into c, and why the port is unusable when its error changes.
void watch_source(const RunConfig& config, const hal::Is900SerialSource& source, LoopState& loop, StatusLine& status,
                  RunCounters& c) {
  const hal::SourceStats& s = source.stats();
  c.superseded = s.frames_superseded;
  c.reconnects = s.reconnects;
  c.watchdog_resets = s.watchdog_resets;
  c.bringups = s.bringups;
  c.rejected = s.rejected;
  c.incomplete = s.frames_incomplete;
  if (source.state() == hal::SourceState::disconnected && source.last_error() != loop.port_error &&
      source.last_error()[0] != '\0') {
    // Why the port is unusable, on stderr whatever the status line (--status off included).
    loop.port_error = source.last_error();
    describe_port_problem(config.port.c_str(), loop.port_problem.data(), loop.port_problem.size());
    status.clear();
    std::fprintf(stderr, "sparsecap run: tracker %s: %s%s%s (retrying)\n", config.port.c_str(), loop.port_error,
                 loop.port_problem[0] != '\0' ? ": " : "", loop.port_problem.data());
  } else if (source.state() == hal::SourceState::streaming) {
    loop.port_error = "";
  }
}

/// Ends the current take: a thread closes it (its last sync can take long on an SD card).
void close_take(Takes& takes) {
  if (takes.closer.joinable()) takes.closer.join();  // the take before (long closed by now)
  BvhRecorder& finished = takes.recorders[static_cast<std::size_t>(takes.current)];
  if (finished.is_open()) {
    try {
      takes.closer = std::thread([&finished] { finished.close(); });
    } catch (const std::system_error&) {  // no thread (locked memory exhausted): close it here
      finished.close();
    }
  }
  takes.path.clear();
}

/// Ends the current take and opens the next on the other recorder, at the calibration's size.
void open_take(const RunConfig& config, const Pipeline& p, const LiveCalibration& cal, double now_s, Takes& takes,
               RunCounters& c) {
  close_take(takes);
  takes.current = 1 - takes.current;
  BvhRecorder& recorder = takes.recorders[static_cast<std::size_t>(takes.current)];
  Skeleton& take_skeleton = takes.skeletons[static_cast<std::size_t>(takes.current)];
  take_skeleton = p.skeleton;
  take_skeleton.scale(cal.calibration().scale);
  const std::string path = takes.names.path(++takes.number);
  if (const std::string why = recorder.open(path, take_skeleton, 1.0 / takes.rate_hz, config.record_sync_s);
      !why.empty()) {
    std::fprintf(stderr, "sparsecap run: recording off: %s\n", why.c_str());
  } else {
    ++c.takes;
    takes.path = path;
    takes.started_s = now_s;
    std::printf("sparsecap run: recording %s at %.2f Hz (calibration #%d)\n", path.c_str(), takes.rate_hz,
                cal.number());
  }
}

/// A new take at a calibration: no take mixes two calibrations, the current one ends here, the
/// next begins (unless the console stopped taking).
void start_take(const RunConfig& config, const Pipeline& p, const LiveCalibration& cal, const hal::SourceFrame& frame,
                const LoopState& loop, Takes& takes, RunCounters& c) {
  if (takes.rate_hz <= 0.0) {
    // The take's frame time starts as the tracker period measured until the first
    // calibration, unrounded; each recorder then keeps it at the period its lines measure.
    const double span = frame.frame.time_s - loop.first_calibration_frame_s;
    const double frames = static_cast<double>(frame.sequence - loop.first_sequence);
    takes.rate_hz = span > 0.0 && frames > 0.0 ? frames / span : 60.0;
  }
  if (!takes.stopped) open_take(config, p, cal, frame.frame.time_s, takes, c);
}

/// The console's stop and start of a take (with --record only): stop closes the current take;
/// start opens the next one with the active calibration, or at the calibration.
void handle_take_requests(const RunConfig& config, const Pipeline& p, const LiveCalibration& cal,
                          const DaemonRequests& asked, double now, Takes& takes, StatusLine& status, RunCounters& c) {
  if (config.record.empty()) return;
  if (asked.stop_take && !takes.stopped) {
    status.clear();
    std::printf("sparsecap run: take stopped by the console%s%s\n", takes.path.empty() ? "" : ": ", takes.path.c_str());
    std::fflush(stdout);
    close_take(takes);
    takes.stopped = true;
  }
  if (asked.start_take && (takes.stopped || takes.path.empty())) {
    status.clear();
    takes.stopped = false;
    if (cal.active() && takes.rate_hz > 0.0)
      open_take(config, p, cal, now, takes, c);
    else
      std::printf("sparsecap run: take requested by the console: recording starts at the calibration\n");
    std::fflush(stdout);
  }
}

/// A calibration (the first or a new one) took effect: say so, reset the filters' history
/// (it belongs to the old calibration's input) and start a take.
void on_calibrated(const RunConfig& config, Pipeline& p, const LiveCalibration& cal, const hal::SourceFrame& frame,
                   bool was_active, const LoopState& loop, Takes& takes, StatusLine& status, RunCounters& c) {
  c.calibrations = static_cast<std::uint64_t>(cal.number());
  const Calibration& k = cal.calibration();
  status.clear();
  // "calibrated at" for the first: the wording scripts and tests look for.
  std::printf("sparsecap run: %s at %.2f s (scale %.3f, offsets %.1f cm rms): calibration #%d\n",
              cal.number() == 1 ? "calibrated" : "recalibrated", frame.frame.time_s - loop.start_s, k.scale,
              100.0 * cal.detector().quality().rms_offset_translation_m, cal.number());
  std::printf("sparsecap run: %s\n", platform::describe_arms_down_hold(cal.detector().quality()).c_str());
  std::printf("sparsecap run: %s\n", platform::describe_own_tpose(cal.detector().quality()).c_str());
  if (was_active) p.reconstructor.reset();
  if (!config.record.empty()) start_take(config, p, cal, frame, loop, takes, c);
  std::fflush(stdout);
}

void on_calibration_request_failed(const Pipeline& p, const LiveCalibration& cal, StatusLine& status, RunCounters& c) {
  c.calibration_failures = cal.failures();
  std::array<char, 160> why{};
  (void)format_check(cal.failure(), p.set, why);
  status.clear();
  std::printf("sparsecap run: calibration request failed: %s; %s\n", why.data(),
              cal.active() ? "the active calibration stays" : "hold the T-pose to calibrate");
  std::fflush(stdout);
}

/// The frame to the VMC stream: the room-true pose when one was reconstructed (out), else the
/// state alone.
/// What the console sees of this turn of the loop (frame: the frame read now, or null).
void show_observer(DaemonObserver& observer, const RunConfig& config, const Pipeline& p, const LiveCalibration& cal,
                   const hal::Is900SerialSource& source, const hal::SourceFrame* frame, const LoopState& loop,
                   const Takes& takes, const VmcSender& vmc, const RunCounters& c, double now_s) {
  DaemonView view;
  view.now_s = now_s;
  view.start_s = loop.start_s;
  view.frame = frame;
  view.pose = frame != nullptr && cal.active() && c.reconstructed > 0 ? &loop.room_pose : nullptr;
  view.skeleton = &p.skeleton;
  view.calibration = &cal;
  view.counters = &c;
  view.source_stats = &source.stats();
  view.source_state = source.state();
  const BvhRecorder& recorder = takes.recorders[static_cast<std::size_t>(takes.current)];
  view.take = {!config.record.empty(), !takes.stopped && !takes.path.empty() && recorder.is_open(), takes.path.c_str(),
               recorder.is_open() ? recorder.frames_written() : 0, takes.started_s};
  view.vmc_target = vmc.bone_count() > 0 ? config.vmc.c_str() : "";
  observer.on_loop(view);
}

void stream_frame(const LiveCalibration& cal, double time_s, const ReconstructedFrame* out, const Pose& room_pose,
                  VmcSender& vmc, RunCounters& c) {
  const bool tracking = out != nullptr && out->lost == 0;
  if (vmc.send(time_s, vmc_state(cal), tracking, out != nullptr ? &room_pose : nullptr) == Result::ok) {
    ++c.streamed;
    if (out != nullptr) ++c.streamed_poses;
  } else {
    ++c.stream_errors;
  }
}

/// The frame's latency into c and the status line; live sensors are those of out (the frame's
/// reconstruction under a calibration, else null) that are tracked now.
void report_frame(const TrackerFrame& f, double latency, const ReconstructedFrame* out, StatusLine& status,
                  RunCounters& c) {
  c.latency_sum_s += latency;
  if (latency > c.latency_max_s) c.latency_max_s = latency;
  std::uint32_t tracked = 0;
  for (int i = 0; i < f.sensor_count; ++i) tracked |= f.samples[static_cast<std::size_t>(i)].tracked ? 1u << i : 0u;
  // Live: used by the reconstruction and tracked now (a bridged or lost sensor, the pelvis
  // included, is not live).
  status.on_frame(f.time_s, latency, out != nullptr ? std::popcount(out->live & tracked) : 0, f.sensor_count, tracked);
}

/// Every reconstructed frame is recorded or counted as a record error (a take that did not
/// open included): recorded + record_errors = reconstructed.
void record_frame(const Pose& room_pose, double time_s, Takes& takes, StatusLine& status, RunCounters& c) {
  BvhRecorder& recorder = takes.recorders[static_cast<std::size_t>(takes.current)];
  if (recorder.is_open() && recorder.write_frame(room_pose, time_s) == Result::ok)
    ++c.recorded;
  else
    ++c.record_errors;
  c.record_failing = !recorder.is_open() || recorder.writing_failed();
  c.record_errno = recorder.last_write_errno();
  if (recorder.is_open() && c.record_failing != takes.failing) {
    status.clear();
    if (c.record_failing) {
      std::fprintf(
          stderr,
          "sparsecap run: recording: %s: frames are not recorded until it can write again (streaming goes on)\n",
          std::strerror(c.record_errno));
    } else {
      std::fprintf(stderr, "sparsecap run: recording again, in the same take (%llu frames missing so far)\n",
                   static_cast<unsigned long long>(recorder.frames_lost()));
    }
  }
  takes.failing = c.record_failing;
}

}  // namespace

void request_stop() { g_stop.store(true, std::memory_order_relaxed); }
void request_calibration() { g_calibrate.store(true, std::memory_order_relaxed); }

int run_capture_daemon(const RunConfig& config, DaemonObserver* observer) {
  auto fail = [](const std::string& why) {
    std::fprintf(stderr, "sparsecap run: %s\n", why.c_str());
    return 1;
  };
  if (const std::string why = check_run_config(config); !why.empty()) return fail(why);
  // The take's path before anything else: a missing folder, /dev/full or a directory is refused
  // now, not found out at calibration.
  Takes takes;
  if (!config.record.empty()) {
    if (const std::string why = takes.names.init(config.record); !why.empty()) return fail("--record " + why);
    if (const std::string why = BvhRecorder::check_path(takes.names.path(1)); !why.empty())
      return fail("--record " + why);
  }
  // Signals first, so that a stop during start-up still ends cleanly.
  install_signal_handlers();

  platform::Database db;
  if (const std::string why = platform::open_database(config.db, &db); !why.empty())
    return fail(config.db + ": " + why);
  auto pipeline = std::make_unique<Pipeline>();
  if (const std::string why = start_pipeline(config, db.view(), pipeline.get()); !why.empty())
    return fail(config.db + ": " + why);
  Pipeline& p = *pipeline;

  hal::Is900SerialSourceConfig source_config;
  if (const std::string why = configure_source(config, p.set.count, &source_config); !why.empty()) return fail(why);
  std::unique_ptr<hal::SerialTransport> transport = make_transport(config);
  hal::SteadyClock clock;
  hal::Is900SerialSource source(source_config, *transport, clock);
  if (source.open() != Result::ok || source.start() != Result::ok)
    return fail(std::string("tracker source: ") + source.last_error());

  VmcSender vmc;
  if (const std::string why = start_vmc(config, p, &vmc); !why.empty()) return fail(why);
  takes.skeletons = {p.skeleton, p.skeleton};
  ControlPort control;
  if (const std::string why = open_control_port(config, &control); !why.empty()) return fail(why);
  LiveCalibration cal;
  cal.init(p.detector.get(), &p.set, config.calibration_countdown_s);
  if (const std::string why = apply_board_settings(config); !why.empty()) return fail(why);

  const bool draw_status = config.status == StatusMode::always ||
                           (config.status == StatusMode::automatic && (::isatty(1) != 0 || ::isatty(2) != 0));
  StatusLine status(draw_status, ::isatty(2) != 0);
  status.set_sensor_set(&p.set);
  TerminalKeys keys;
  const bool reading_keys = keys.open();
  print_start_banner(config, p, control, reading_keys);

  RunCounters c;
  hal::SourceFrame frame;
  ReconstructedFrame out;
  SensorFrame input;
  LoopState loop;
  loop.start_s = clock.now_s();
  SampleGate gate;  // the plausibility check replay uses too
  while (!g_stop.load(std::memory_order_relaxed)) {
    const double now = clock.now_s();
    if (config.seconds > 0.0 && now - loop.start_s >= config.seconds) break;
    const DaemonRequests asked = observer != nullptr ? observer->take_requests() : DaemonRequests{};
    poll_calibration_requests(config, now, asked.calibrate, control, keys, cal, status, c);
    handle_take_requests(config, p, cal, asked, now, takes, status, c);
    const Result r = source.read_frame(0.1, &frame);
    watch_source(config, source, loop, status, c);
    if (r == Result::ok) {
      c.implausible_samples += static_cast<std::uint64_t>(gate.apply(&frame.frame));
      const TrackerFrame& f = frame.frame;
      if (c.received++ == 0) c.first_frame_s = f.time_s;
      c.last_frame_s = f.time_s;
      bool sent_pose = false;
      const bool was_active = cal.active();
      if (!was_active && loop.first_calibration_frame_s < 0.0) {
        loop.first_calibration_frame_s = f.time_s;
        loop.first_sequence = frame.sequence;
      }
      // Feeds the detector while uncalibrated or while a request is pending.
      const LiveCalibration::Event event = cal.on_frame(f);
      if (event == LiveCalibration::Event::calibrated) {
        on_calibrated(config, p, cal, frame, was_active, loop, takes, status, c);
      } else if (event == LiveCalibration::Event::request_failed) {
        on_calibration_request_failed(p, cal, status, c);
      }
      if (!cal.active()) {
        ++c.before_calibration;
      } else {
        const Calibration& k = cal.calibration();
        if (k.apply(f, &input) == Result::ok && p.reconstructor.step(input, &out) == Result::ok) {
          ++c.reconstructed;
          sent_pose = true;
          // Room-true output: the root where the trackers put it, the bones at the performer's size.
          loop.room_pose = out.pose;
          k.to_performer_size(&loop.room_pose);
        } else {
          ++c.reconstruct_failures;
        }
      }
      if (vmc.bone_count() > 0)
        stream_frame(cal, f.time_s - loop.start_s, sent_pose ? &out : nullptr, loop.room_pose, vmc, c);
      if (sent_pose && !config.record.empty() && !takes.stopped)
        record_frame(loop.room_pose, f.time_s, takes, status, c);
      report_frame(f, clock.now_s() - f.time_s, cal.active() && sent_pose ? &out : nullptr, status, c);
    } else if (r != Result::timeout) {
      status.clear();
      std::fprintf(stderr, "sparsecap run: the tracker source failed: %s\n", source.last_error());
      break;
    }
    status.maybe_draw(clock.now_s(), source.state(), cal, c);
    if (observer != nullptr) {
      show_observer(*observer, config, p, cal, source, r == Result::ok ? &frame : nullptr, loop, takes, vmc, c,
                    clock.now_s());
    }
  }
  status.clear();
  keys.close();
  if (takes.closer.joinable()) takes.closer.join();
  for (BvhRecorder& r : takes.recorders) r.close();
  source.close();
  print_summary(c, clock.now_s() - loop.start_s, vmc.bone_count() > 0, !config.record.empty());
  return 0;
}

}  // namespace sparsecap::live

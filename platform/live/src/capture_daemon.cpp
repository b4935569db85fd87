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
#include "sparsecap/platform/calibration_report.h"
#include "sparsecap/hal/is900_source.h"
#include "sparsecap/hal/serial_transport.h"
#include "sparsecap/live/board.h"
#include "sparsecap/live/bvh_recorder.h"
#include "sparsecap/live/control_input.h"
#include "sparsecap/live/live_calibration.h"
#include "sparsecap/live/status_line.h"
#include "sparsecap/live/vmc_sender.h"
#include "sparsecap/platform/database.h"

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
struct Pipeline {
  Skeleton skeleton;
  SensorSet set;
  Pose tpose;
  std::vector<Pose> alternatives;
  std::unique_ptr<TPoseDetector> detector = std::make_unique<TPoseDetector>();
  Reconstructor reconstructor;
};

std::string start_pipeline(const RunConfig& config, const BlobView& blob, Pipeline* p) {
  if (blob.load_skeleton(&p->skeleton) != Result::ok || blob.load_sensor_set(&p->set) != Result::ok) {
    return "the database has no usable skeleton or sensor set";
  }
  if (blob.load_calibration_pose(&p->tpose) != Result::ok) return "the database has no calibration T-pose";
  TPoseDetectorOptions detector;
  if (!config.mark.empty()) {
    detector.use_mark = true;
    detector.mark.facing_yaw_rad = degrees_to_radians(config.mark[0]);
    detector.mark.translation = Vec3(config.mark[1], config.mark[2], config.mark[3]);
    detector.mark.scale = config.mark.size() == 5 ? config.mark[4] : 0.0f;
    detector.calibration.center_tpose_horizontally = true;
  }
  if (p->detector->init(&p->skeleton, &p->tpose, &p->set, detector) != Result::ok) {
    return "the T-pose detector rejected the database";
  }
  p->alternatives.resize(static_cast<std::size_t>(std::max(0, blob.calibration_pose_count() - 1)));
  for (std::size_t i = 0; i < p->alternatives.size(); ++i) {
    if (blob.load_calibration_pose(static_cast<int>(i) + 1, &p->alternatives[i]) != Result::ok) {
      return "the database has an unreadable calibration pose";
    }
  }
  if (p->detector->set_alternative_poses(p->alternatives) != Result::ok) return "the T-pose detector rejected a calibration pose";
  // "auto": the product pipeline (krr on a blob with the global model, else kcca).
  ReconstructorConfig rc = product_config(blob);
  if (config.method != "auto" && !parse_method(config.method.c_str(), &rc.method)) {
    return "unknown method '" + config.method + "' (auto, ik, nn, blend, linear, kcca, kcca-global, krr)";
  }
  rc.k = config.k;
  rc.temporal_filter = config.temporal_filter;
  rc.ik = config.ik;
  rc.input_filter = config.input_filter;
  if (const Result r = p->reconstructor.init(blob, rc); r != Result::ok) {
    return r == Result::not_found ? "method krr needs a database baked with the global pose model"
                                  : "the reconstruction cannot start with this database and configuration";
  }
  return "";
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
      "sparsecap run: summary: seconds=%.1f rate_hz=%.2f received=%llu superseded=%llu before_calibration=%llu reconstructed=%llu "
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
      static_cast<unsigned long long>(c.implausible_samples), processed > 0 ? 1e3 * c.latency_sum_s / processed : 0.0, 1e3 * c.latency_max_s,
      static_cast<unsigned long long>(c.bringups), static_cast<unsigned long long>(c.reconnects),
      static_cast<unsigned long long>(c.watchdog_resets), vmc ? "on" : "off", record ? "on" : "off",
      static_cast<unsigned long long>(c.calibrations), static_cast<unsigned long long>(c.calibration_requests),
      static_cast<unsigned long long>(c.calibration_failures), static_cast<unsigned long long>(c.takes),
      static_cast<unsigned long long>(c.control_datagrams), static_cast<unsigned long long>(c.control_requests),
      static_cast<unsigned long long>(c.control_garbage));
  std::fflush(stdout);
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
  TakeNames takes;
  if (!config.record.empty()) {
    if (const std::string why = takes.init(config.record); !why.empty()) return fail("--record " + why);
    if (const std::string why = BvhRecorder::check_path(takes.path(1)); !why.empty()) return fail("--record " + why);
  }

  // Signals first, so that a stop during start-up still ends cleanly.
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

  platform::Database db;
  BlobErrorDetail blob_error;
  if (const Result r = db.open(config.db.c_str(), {}, &blob_error); failed(r)) {
    std::array<char, 256> text{};
    (void)format_blob_error(blob_error, text);
    return fail(config.db + ": " + (r == Result::io_error ? db.io_error_message() : text.data()));
  }
  auto pipeline = std::make_unique<Pipeline>();
  if (const std::string why = start_pipeline(config, db.view(), pipeline.get()); !why.empty()) return fail(config.db + ": " + why);
  Pipeline& p = *pipeline;

  std::vector<char> stations;
  hal::Is900SerialSourceConfig source_config;
  if (!parse_stations(config.stations, &stations) || source_config.link.stations.set(stations) != Result::ok) {
    return fail("stations '" + config.stations + "': give one IS-900 station character (1-9, A-C) per sensor, comma-separated");
  }
  if (static_cast<int>(stations.size()) != p.set.count) {
    return fail("stations '" + config.stations + "': the database's sensor set has " + std::to_string(p.set.count) +
                " sensors, one station each");
  }
  if (source_config.serial.set_path(config.port) != Result::ok) return fail("port '" + config.port + "' is not a usable path");
  source_config.serial.baud = config.baud;
  if (source_config.validate() != Result::ok) return fail("baud " + std::to_string(config.baud) + " (9600, 19200, 38400, 57600, 115200)");
  std::unique_ptr<hal::SerialTransport> transport = make_transport(config);
  hal::SteadyClock clock;
  hal::Is900SerialSource source(source_config, *transport, clock);
  if (source.open() != Result::ok || source.start() != Result::ok) return fail(std::string("tracker source: ") + source.last_error());

  VmcSender vmc;
  for (std::size_t i = 0; i < config.vmc_bones.size(); ++i) {
    const std::string& joint = config.vmc_bones[i].first;
    if (p.skeleton.find(joint) == kNoJoint) {
      const std::string where = i < config.vmc_bone_sources.size() ? config.vmc_bone_sources[i] + ": " : "";
      return fail(where + "[vmc.bones]: joint '" + joint + "' is not in the database's skeleton (" + config.db + ")");
    }
  }
  if (!config.vmc.empty()) {
    std::string host;
    int port = 0;
    (void)parse_host_port(config.vmc, &host, &port);
    if (const std::string why = vmc.init(p.skeleton, p.tpose, config.vmc_bones, host, port); !why.empty()) return fail(why);
  }
  // Two recorders in turn: at a recalibration the next take opens on the other one while a
  // thread closes the finished take (its last sync and fdatasync can take long on an SD card).
  std::array<BvhRecorder, 2> recorders;
  // Each take's skeleton: the database's at the performer's size (room-true output), per
  // recorder, since a recalibration may change the size.
  std::array<Skeleton, 2> take_skeletons{p.skeleton, p.skeleton};
  int current_recorder = 0;
  std::thread take_closer;
  ControlPort control;
  {
    const bool by_default = config.control.empty();
    const std::string address = by_default ? std::string(kDefaultControl) : config.control;
    std::string host;
    int port = 0;
    if (address != "off" && parse_host_port(address, &host, &port)) {
      if (const std::string why = control.open(host, port); !why.empty()) {
        if (!by_default) return fail(why);
        std::fprintf(stderr, "sparsecap run: warning: %s: no VMC calibration requests (--control HOST:PORT or off)\n", why.c_str());
      }
    }
  }
  LiveCalibration cal;
  cal.init(p.detector.get(), &p.set, config.calibration_countdown_s);

  // Board settings last, after every start-up allocation: MCL_FUTURE then keeps them resident.
  if (config.lock_memory) {
    if (const std::string why = lock_memory(); !why.empty()) std::fprintf(stderr, "sparsecap run: warning: %s\n", why.c_str());
  }
  if (config.sched_fifo > 0) {
    if (const std::string why = set_fifo_priority(config.sched_fifo); !why.empty()) return fail(why);
  }
  if (config.cpu >= 0) {
    if (const std::string why = pin_to_cpu(config.cpu); !why.empty()) return fail(why);
  }

  const bool draw_status = config.status == StatusMode::always ||
                           (config.status == StatusMode::automatic && (::isatty(1) != 0 || ::isatty(2) != 0));
  StatusLine status(draw_status, ::isatty(2) != 0);
  status.set_sensor_set(&p.set);
  TerminalKeys keys;
  const bool reading_keys = keys.open();
  std::printf("sparsecap run: %s, %d sensors on %s at %d baud (stations %s), method %s; VMC %s; record %s\n", config.db.c_str(),
              p.set.count, config.port.c_str(), config.baud, config.stations.c_str(), method_name(p.reconstructor.config().method),
              config.vmc.empty() ? "off" : config.vmc.c_str(), config.record.empty() ? "off" : config.record.c_str());
  std::printf("sparsecap run: hold the T-pose still to calibrate (arms down for a second before it: the shoulders and the body scale are measured too)\n");
  std::printf("sparsecap run: calibrate again: %s, SIGUSR1 (kill -USR1 %d)%s (a %.1f s countdown, then hold the T-pose)\n",
              control.is_open() ? ("VMC /VMC/Ext/Set/Calib/Exec on UDP port " + std::to_string(control.port())).c_str() : "no control port",
              static_cast<int>(::getpid()), reading_keys ? ", the 'c' key" : "", config.calibration_countdown_s);
  std::fflush(stdout);

  RunCounters c;
  hal::SourceFrame frame;
  ReconstructedFrame out;
  SensorFrame input;
  const double start_s = clock.now_s();
  double first_calibration_frame_s = -1.0;
  std::uint64_t first_sequence = 0;
  double take_rate_hz = 0.0;  // measured before the first calibration, kept for every take
  int take_number = 0;
  SampleGate gate;                  // the plausibility check replay uses too
  const char* port_error = "";      // the source's last error, reported once per change
  std::array<char, 160> port_problem{};
  bool record_failing = false;
  Pose room_pose;                   // the pose in the room's metres (Calibration::to_performer_size)
  // The take being written and the console's stop (frames then go into no take); the console
  // starts the next take with the active calibration.
  std::string take_path;
  double take_started_s = 0.0;
  bool take_stopped = false;
  auto close_take = [&] {
    if (take_closer.joinable()) take_closer.join();  // the take before (long closed by now)
    BvhRecorder& finished = recorders[static_cast<std::size_t>(current_recorder)];
    if (finished.is_open()) {
      try {
        take_closer = std::thread([&finished] { finished.close(); });
      } catch (const std::system_error&) {  // no thread (locked memory exhausted): close it here
        finished.close();
      }
    }
    take_path.clear();
  };
  auto open_take = [&](const Calibration& k, double now_s) {
    close_take();
    current_recorder = 1 - current_recorder;
    BvhRecorder& recorder = recorders[static_cast<std::size_t>(current_recorder)];
    Skeleton& take_skeleton = take_skeletons[static_cast<std::size_t>(current_recorder)];
    take_skeleton = p.skeleton;
    take_skeleton.scale(k.scale);
    const std::string path = takes.path(++take_number);
    if (const std::string why = recorder.open(path, take_skeleton, 1.0 / take_rate_hz, config.record_sync_s); !why.empty()) {
      std::fprintf(stderr, "sparsecap run: recording off: %s\n", why.c_str());
    } else {
      ++c.takes;
      take_path = path;
      take_started_s = now_s;
      std::printf("sparsecap run: recording %s at %.2f Hz (calibration #%d)\n", path.c_str(), take_rate_hz, cal.number());
    }
  };
  while (!g_stop.load(std::memory_order_relaxed)) {
    const double now = clock.now_s();
    if (config.seconds > 0.0 && now - start_s >= config.seconds) break;
    // Calibration requests: SIGUSR1, the control port, the key (fixed buffers, bounded reads).
    const int from_control = control.poll();
    const int from_keys = keys.poll();
    const bool from_signal = g_calibrate.exchange(false, std::memory_order_relaxed);
    const DaemonRequests asked = observer != nullptr ? observer->take_requests() : DaemonRequests{};
    c.control_datagrams = control.counters().datagrams;
    c.control_requests = control.counters().exec;
    c.control_garbage = control.counters().garbage;
    if (from_control + from_keys > 0 || from_signal || asked.calibrate) {
      const char* by = from_signal ? "SIGUSR1" : from_control > 0 ? "the control port" : asked.calibrate ? "the console" : "the 'c' key";
      status.clear();
      if (cal.request(now)) {
        std::printf("sparsecap run: calibration requested by %s: hold the T-pose in %.1f s\n", by, config.calibration_countdown_s);
      } else {
        std::printf("sparsecap run: calibration request by %s ignored: one is pending\n", by);
      }
      std::fflush(stdout);
      c.calibration_requests = cal.requests();
    }
    if (asked.stop_take && !config.record.empty() && !take_stopped) {
      status.clear();
      std::printf("sparsecap run: take stopped by the console%s%s\n", take_path.empty() ? "" : ": ", take_path.c_str());
      std::fflush(stdout);
      close_take();
      take_stopped = true;
    }
    if (asked.start_take && !config.record.empty() && (take_stopped || take_path.empty())) {
      status.clear();
      take_stopped = false;
      if (cal.active() && take_rate_hz > 0.0) open_take(cal.calibration(), now);
      else std::printf("sparsecap run: take requested by the console: recording starts at the calibration\n");
      std::fflush(stdout);
    }
    const Result r = source.read_frame(0.1, &frame);
    const hal::SourceStats& s = source.stats();
    c.superseded = s.frames_superseded;
    c.reconnects = s.reconnects;
    c.watchdog_resets = s.watchdog_resets;
    c.bringups = s.bringups;
    c.rejected = s.rejected;
    c.incomplete = s.frames_incomplete;
    if (source.state() == hal::SourceState::disconnected && source.last_error() != port_error && source.last_error()[0] != '\0') {
      // Why the port is unusable, on stderr whatever the status line (--status off included).
      port_error = source.last_error();
      describe_port_problem(config.port.c_str(), port_problem.data(), port_problem.size());
      status.clear();
      std::fprintf(stderr, "sparsecap run: tracker %s: %s%s%s (retrying)\n", config.port.c_str(), port_error,
                   port_problem[0] != '\0' ? ": " : "", port_problem.data());
    } else if (source.state() == hal::SourceState::streaming) {
      port_error = "";
    }
    if (r == Result::ok) {
      c.implausible_samples += static_cast<std::uint64_t>(gate.apply(&frame.frame));
      const TrackerFrame& f = frame.frame;
      if (c.received++ == 0) c.first_frame_s = f.time_s;
      c.last_frame_s = f.time_s;
      bool sent_pose = false;
      const bool was_active = cal.active();
      if (!was_active && first_calibration_frame_s < 0.0) {
        first_calibration_frame_s = f.time_s;
        first_sequence = frame.sequence;
      }
      // Feeds the detector while uncalibrated or while a request is pending.
      const LiveCalibration::Event event = cal.on_frame(f);
      if (event == LiveCalibration::Event::calibrated) {
        c.calibrations = static_cast<std::uint64_t>(cal.number());
        const Calibration& k = cal.calibration();
        status.clear();
        // "calibrated at" for the first: the wording scripts and tests look for.
        std::printf("sparsecap run: %s at %.2f s (scale %.3f, offsets %.1f cm rms): calibration #%d\n",
                    cal.number() == 1 ? "calibrated" : "recalibrated", f.time_s - start_s, k.scale,
                    100.0 * cal.detector().quality().rms_offset_translation_m, cal.number());
        std::printf("sparsecap run: %s\n", platform::describe_arms_down_hold(cal.detector().quality()).c_str());
        std::printf("sparsecap run: %s\n", platform::describe_own_tpose(cal.detector().quality()).c_str());
        // The filters' history belongs to the old calibration's input.
        if (was_active) p.reconstructor.reset();
        if (!config.record.empty()) {
          if (take_rate_hz <= 0.0) {
            // The take's frame time starts as the tracker period measured until the first
            // calibration, unrounded; each recorder then keeps it at the period its lines measure.
            const double span = f.time_s - first_calibration_frame_s;
            const double frames = static_cast<double>(frame.sequence - first_sequence);
            take_rate_hz = span > 0.0 && frames > 0.0 ? frames / span : 60.0;
          }
          // No take mixes two calibrations: the current one ends here, the next begins (unless
          // the console stopped taking).
          if (!take_stopped) open_take(k, f.time_s);
        }
        std::fflush(stdout);
      } else if (event == LiveCalibration::Event::request_failed) {
        c.calibration_failures = cal.failures();
        std::array<char, 160> why{};
        (void)format_check(cal.failure(), p.set, why);
        status.clear();
        std::printf("sparsecap run: calibration request failed: %s; %s\n", why.data(),
                    cal.active() ? "the active calibration stays" : "hold the T-pose to calibrate");
        std::fflush(stdout);
      }
      if (!cal.active()) {
        ++c.before_calibration;
      } else {
        const Calibration& k = cal.calibration();
        input.time_s = f.time_s;
        input.tracked = 0;
        for (int i = 0; i < f.sensor_count; ++i) {
          input.samples[static_cast<std::size_t>(i)] = k.apply(i, f.samples[static_cast<std::size_t>(i)]);
          if (f.samples[static_cast<std::size_t>(i)].tracked) input.tracked |= 1u << i;
        }
        if (p.reconstructor.step(input, &out) == Result::ok) {
          ++c.reconstructed;
          sent_pose = true;
          // Room-true output: the root where the trackers put it, the bones at the performer's size.
          room_pose = out.pose;
          k.to_performer_size(&room_pose);
        } else {
          ++c.reconstruct_failures;
        }
      }
      if (vmc.bone_count() > 0) {
        const bool tracking = sent_pose && out.lost == 0;
        if (vmc.send(f.time_s - start_s, vmc_state(cal), tracking, sent_pose ? &room_pose : nullptr) == Result::ok) {
          ++c.streamed;
          if (sent_pose) ++c.streamed_poses;
        } else {
          ++c.stream_errors;
        }
      }
      BvhRecorder& recorder = recorders[static_cast<std::size_t>(current_recorder)];
      if (sent_pose && !config.record.empty() && !take_stopped) {
        // Every reconstructed frame is recorded or counted as a record error (a take that did
        // not open included): recorded + record_errors = reconstructed.
        if (recorder.is_open() && recorder.write_frame(room_pose, f.time_s) == Result::ok) ++c.recorded;
        else ++c.record_errors;
        c.record_failing = !recorder.is_open() || recorder.writing_failed();
        c.record_errno = recorder.last_write_errno();
        if (recorder.is_open() && c.record_failing != record_failing) {
          status.clear();
          if (c.record_failing) {
            std::fprintf(stderr, "sparsecap run: recording: %s: frames are not recorded until it can write again (streaming goes on)\n",
                         std::strerror(c.record_errno));
          } else {
            std::fprintf(stderr, "sparsecap run: recording again, in the same take (%llu frames missing so far)\n",
                         static_cast<unsigned long long>(recorder.frames_lost()));
          }
        }
        record_failing = c.record_failing;
      }
      const double latency = clock.now_s() - f.time_s;
      c.latency_sum_s += latency;
      if (latency > c.latency_max_s) c.latency_max_s = latency;
      std::uint32_t tracked = 0;
      for (int i = 0; i < f.sensor_count; ++i) tracked |= f.samples[static_cast<std::size_t>(i)].tracked ? 1u << i : 0u;
      // Live: used by the reconstruction and tracked now (a bridged or lost sensor, the pelvis
      // included, is not live).
      status.on_frame(f.time_s, latency, cal.active() && sent_pose ? std::popcount(out.live & tracked) : 0, f.sensor_count, tracked);
    } else if (r != Result::timeout) {
      status.clear();
      std::fprintf(stderr, "sparsecap run: the tracker source failed: %s\n", source.last_error());
      break;
    }
    status.maybe_draw(clock.now_s(), source.state(), cal, c);
    if (observer != nullptr) {
      DaemonView view;
      view.now_s = clock.now_s();
      view.start_s = start_s;
      view.frame = r == Result::ok ? &frame : nullptr;
      view.pose = r == Result::ok && cal.active() && c.reconstructed > 0 ? &room_pose : nullptr;
      view.skeleton = &p.skeleton;
      view.calibration = &cal;
      view.counters = &c;
      view.source_stats = &source.stats();
      view.source_state = source.state();
      const BvhRecorder& recorder = recorders[static_cast<std::size_t>(current_recorder)];
      view.take = {!config.record.empty(), !take_stopped && !take_path.empty() && recorder.is_open(), take_path.c_str(),
                   recorder.is_open() ? recorder.frames_written() : 0, take_started_s};
      view.vmc_target = vmc.bone_count() > 0 ? config.vmc.c_str() : "";
      observer->on_loop(view);
    }
  }
  status.clear();
  keys.close();
  if (take_closer.joinable()) take_closer.join();
  for (BvhRecorder& r : recorders) r.close();
  source.close();
  print_summary(c, clock.now_s() - start_s, vmc.bone_count() > 0, !config.record.empty());
  return 0;
}

}  // namespace sparsecap::live

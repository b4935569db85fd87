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
#include "sparsecap/live/status_line.h"
#include "sparsecap/live/vmc_sender.h"
#include "sparsecap/platform/database.h"

namespace sparsecap::live {
namespace {

std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free);

extern "C" void on_stop_signal(int) { request_stop(); }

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

VmcCalibrationState vmc_state(TPoseState s) {
  switch (s) {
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
      "rejected=%llu incomplete=%llu implausible_samples=%llu latency_mean_ms=%.3f latency_max_ms=%.3f bringups=%llu "
      "reconnects=%llu watchdog_resets=%llu vmc=%s record=%s\n",
      seconds, c.received > 1 && span > 0.0 ? static_cast<double>(c.received - 1) / span : 0.0,
      static_cast<unsigned long long>(c.received), static_cast<unsigned long long>(c.superseded),
      static_cast<unsigned long long>(c.before_calibration), static_cast<unsigned long long>(c.reconstructed),
      static_cast<unsigned long long>(c.reconstruct_failures), static_cast<unsigned long long>(c.streamed),
      static_cast<unsigned long long>(c.streamed_poses), static_cast<unsigned long long>(c.stream_errors),
      static_cast<unsigned long long>(c.recorded), static_cast<unsigned long long>(c.record_errors),
      static_cast<unsigned long long>(c.rejected), static_cast<unsigned long long>(c.incomplete),
      static_cast<unsigned long long>(c.implausible_samples), processed > 0 ? 1e3 * c.latency_sum_s / processed : 0.0,
      1e3 * c.latency_max_s,
      static_cast<unsigned long long>(c.bringups), static_cast<unsigned long long>(c.reconnects),
      static_cast<unsigned long long>(c.watchdog_resets), vmc ? "on" : "off", record ? "on" : "off");
  std::fflush(stdout);
}

}  // namespace

void request_stop() { g_stop.store(true, std::memory_order_relaxed); }

int run_capture_daemon(const RunConfig& config) {
  auto fail = [](const std::string& why) {
    std::fprintf(stderr, "sparsecap run: %s\n", why.c_str());
    return 1;
  };
  if (const std::string why = check_run_config(config); !why.empty()) return fail(why);
  // The take's path before anything else: a missing folder, /dev/full or a directory is
  // refused now, not found out at calibration.
  if (!config.record.empty()) {
    if (const std::string why = BvhRecorder::check_path(config.record); !why.empty()) return fail("--record " + why);
  }

  // Signals first, so that a stop during start-up still ends cleanly.
  g_stop.store(false);
  struct sigaction action {};
  action.sa_handler = on_stop_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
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
  BvhRecorder recorder;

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
  std::printf("sparsecap run: %s, %d sensors on %s at %d baud (stations %s), method %s; VMC %s; record %s\n", config.db.c_str(),
              p.set.count, config.port.c_str(), config.baud, config.stations.c_str(), method_name(p.reconstructor.config().method),
              config.vmc.empty() ? "off" : config.vmc.c_str(), config.record.empty() ? "off" : config.record.c_str());
  std::printf("sparsecap run: hold the T-pose still to calibrate (arms down for a second before it: the shoulders and the body scale are measured too)\n");
  std::fflush(stdout);

  RunCounters c;
  hal::SourceFrame frame;
  ReconstructedFrame out;
  SensorFrame input;
  const double start_s = clock.now_s();
  double first_calibration_frame_s = -1.0;
  std::uint64_t first_sequence = 0;
  bool calibrated = false;
  SampleGate gate;                  // the plausibility check replay uses too
  const char* port_error = "";      // the source's last error, reported once per change
  std::array<char, 160> port_problem{};
  bool record_failing = false;
  while (!g_stop.load(std::memory_order_relaxed)) {
    const double now = clock.now_s();
    if (config.seconds > 0.0 && now - start_s >= config.seconds) break;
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
      if (!calibrated) {
        ++c.before_calibration;
        if (first_calibration_frame_s < 0.0) {
          first_calibration_frame_s = f.time_s;
          first_sequence = frame.sequence;
        }
        (void)p.detector->feed(f.time_s, {f.samples.data(), static_cast<std::size_t>(f.sensor_count)});
        if (p.detector->state() == TPoseState::kCalibrated) {
          calibrated = true;
          const Calibration& cal = p.detector->calibration();
          status.clear();
          std::printf("sparsecap run: calibrated at %.2f s (scale %.3f, offsets %.1f cm rms)\n", f.time_s - start_s, cal.scale,
                      100.0 * p.detector->quality().rms_offset_translation_m);
          std::printf("sparsecap run: %s\n", platform::describe_arms_down_hold(p.detector->quality()).c_str());
          std::printf("sparsecap run: %s\n", platform::describe_own_tpose(p.detector->quality()).c_str());
          if (!config.record.empty()) {
            // The take's frame time starts as the tracker period measured over the calibration,
            // unrounded; the recorder then keeps it at the period its own lines measure.
            const double span = f.time_s - first_calibration_frame_s;
            const double frames = static_cast<double>(frame.sequence - first_sequence);
            const double rate = span > 0.0 && frames > 0.0 ? frames / span : 60.0;
            if (const std::string why = recorder.open(config.record, p.skeleton, 1.0 / rate, config.record_sync_s); !why.empty()) {
              std::fprintf(stderr, "sparsecap run: recording off: %s\n", why.c_str());
            } else {
              std::printf("sparsecap run: recording %s at %.2f Hz\n", config.record.c_str(), rate);
            }
          }
          std::fflush(stdout);
        }
      } else {
        const Calibration& cal = p.detector->calibration();
        input.time_s = f.time_s;
        input.tracked = 0;
        for (int i = 0; i < f.sensor_count; ++i) {
          input.samples[static_cast<std::size_t>(i)] = cal.apply(i, f.samples[static_cast<std::size_t>(i)]);
          if (f.samples[static_cast<std::size_t>(i)].tracked) input.tracked |= 1u << i;
        }
        if (p.reconstructor.step(input, &out) == Result::ok) {
          ++c.reconstructed;
          sent_pose = true;
        } else {
          ++c.reconstruct_failures;
        }
      }
      if (vmc.bone_count() > 0) {
        const bool tracking = sent_pose && out.lost == 0;
        if (vmc.send(f.time_s - start_s, vmc_state(p.detector->state()), tracking, sent_pose ? &out.pose : nullptr) == Result::ok) {
          ++c.streamed;
          if (sent_pose) ++c.streamed_poses;
        } else {
          ++c.stream_errors;
        }
      }
      if (sent_pose && !config.record.empty()) {
        // Every reconstructed frame is recorded or counted as a record error (a take that did
        // not open included): recorded + record_errors = reconstructed.
        if (recorder.is_open() && recorder.write_frame(out.pose, f.time_s) == Result::ok) ++c.recorded;
        else ++c.record_errors;
        c.record_failing = !recorder.is_open() || recorder.writing_failed();
        c.record_errno = recorder.last_write_errno();
        if (recorder.is_open() && c.record_failing != record_failing) {
          status.clear();
          if (c.record_failing) {
            std::fprintf(stderr, "sparsecap run: recording %s: %s: frames are not recorded until it can write again (streaming goes on)\n",
                         config.record.c_str(), std::strerror(c.record_errno));
          } else {
            std::fprintf(stderr, "sparsecap run: recording %s again, in the same take (%llu frames missing so far)\n",
                         config.record.c_str(), static_cast<unsigned long long>(recorder.frames_lost()));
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
      status.on_frame(f.time_s, latency, calibrated && sent_pose ? std::popcount(out.live & tracked) : 0, f.sensor_count, tracked);
    } else if (r != Result::timeout) {
      status.clear();
      std::fprintf(stderr, "sparsecap run: the tracker source failed: %s\n", source.last_error());
      break;
    }
    status.maybe_draw(clock.now_s(), source.state(), *p.detector, c);
  }
  status.clear();
  recorder.close();
  source.close();
  print_summary(c, clock.now_s() - start_s, vmc.bone_count() > 0, !config.record.empty());
  return 0;
}

}  // namespace sparsecap::live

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

#include <unistd.h>

#include "sparsecap/core/reconstructor.h"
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
      "latency_mean_ms=%.3f latency_max_ms=%.3f bringups=%llu reconnects=%llu watchdog_resets=%llu vmc=%s record=%s "
      "calibrations=%llu calibration_requests=%llu calibration_failures=%llu takes=%llu control_datagrams=%llu "
      "control_requests=%llu control_garbage=%llu\n",
      seconds, c.received > 1 && span > 0.0 ? static_cast<double>(c.received - 1) / span : 0.0,
      static_cast<unsigned long long>(c.received), static_cast<unsigned long long>(c.superseded),
      static_cast<unsigned long long>(c.before_calibration), static_cast<unsigned long long>(c.reconstructed),
      static_cast<unsigned long long>(c.reconstruct_failures), static_cast<unsigned long long>(c.streamed),
      static_cast<unsigned long long>(c.streamed_poses), static_cast<unsigned long long>(c.stream_errors),
      static_cast<unsigned long long>(c.recorded), static_cast<unsigned long long>(c.record_errors),
      processed > 0 ? 1e3 * c.latency_sum_s / processed : 0.0, 1e3 * c.latency_max_s,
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

int run_capture_daemon(const RunConfig& config) {
  auto fail = [](const std::string& why) {
    std::fprintf(stderr, "sparsecap run: %s\n", why.c_str());
    return 1;
  };
  if (const std::string why = check_run_config(config); !why.empty()) return fail(why);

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
  if (!config.vmc.empty()) {
    std::string host;
    int port = 0;
    (void)parse_host_port(config.vmc, &host, &port);
    if (const std::string why = vmc.init(p.skeleton, config.vmc_bones, host, port); !why.empty()) return fail(why);
  }
  // Two recorders in turn: at a recalibration the next take opens on the other one while a
  // thread closes the finished take (its last sync and fdatasync can take long on an SD card).
  std::array<BvhRecorder, 2> recorders;
  int current_recorder = 0;
  std::thread take_closer;
  TakeNames takes;
  if (!config.record.empty()) {
    if (const std::string why = takes.init(config.record); !why.empty()) return fail("record: " + why);
  }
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
  while (!g_stop.load(std::memory_order_relaxed)) {
    const double now = clock.now_s();
    if (config.seconds > 0.0 && now - start_s >= config.seconds) break;
    // Calibration requests: SIGUSR1, the control port, the key (fixed buffers, bounded reads).
    const int from_control = control.poll();
    const int from_keys = keys.poll();
    const bool from_signal = g_calibrate.exchange(false, std::memory_order_relaxed);
    c.control_datagrams = control.counters().datagrams;
    c.control_requests = control.counters().exec;
    c.control_garbage = control.counters().garbage;
    if (from_control + from_keys > 0 || from_signal) {
      const char* by = from_signal ? "SIGUSR1" : from_control > 0 ? "the control port" : "the 'c' key";
      status.clear();
      if (cal.request(now)) {
        std::printf("sparsecap run: calibration requested by %s: hold the T-pose in %.1f s\n", by, config.calibration_countdown_s);
      } else {
        std::printf("sparsecap run: calibration request by %s ignored: one is pending\n", by);
      }
      std::fflush(stdout);
      c.calibration_requests = cal.requests();
    }
    const Result r = source.read_frame(0.1, &frame);
    const hal::SourceStats& s = source.stats();
    c.superseded = s.frames_superseded;
    c.reconnects = s.reconnects;
    c.watchdog_resets = s.watchdog_resets;
    c.bringups = s.bringups;
    if (r == Result::ok) {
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
        if (const std::string pivots = platform::describe_arms_down_hold(cal.detector().quality()); !pivots.empty()) {
          std::printf("sparsecap run: %s\n", pivots.c_str());
        }
        std::printf("sparsecap run: %s\n", platform::describe_own_tpose(cal.detector().quality()).c_str());
        // The filters' history belongs to the old calibration's input.
        if (was_active) p.reconstructor.reset();
        if (!config.record.empty()) {
          if (take_rate_hz <= 0.0) {
            // The take's frame time is the tracker rate measured until the first calibration.
            const double span = f.time_s - first_calibration_frame_s;
            const double frames = static_cast<double>(frame.sequence - first_sequence);
            take_rate_hz = span > 0.0 && frames > 0.0 ? std::round(frames / span) : 60.0;
          }
          // No take mixes two calibrations: the current one ends here, the next begins.
          if (take_closer.joinable()) take_closer.join();  // the take before (long closed by now)
          BvhRecorder& finished = recorders[static_cast<std::size_t>(current_recorder)];
          if (finished.is_open()) {
            try {
              take_closer = std::thread([&finished] { finished.close(); });
            } catch (const std::system_error&) {  // no thread (locked memory exhausted): close it here
              finished.close();
            }
          }
          current_recorder = 1 - current_recorder;
          BvhRecorder& recorder = recorders[static_cast<std::size_t>(current_recorder)];
          const std::string path = takes.path(++take_number);
          if (const std::string why = recorder.open(path, p.skeleton, 1.0 / take_rate_hz, config.record_sync_s); !why.empty()) {
            std::fprintf(stderr, "sparsecap run: recording off: %s\n", why.c_str());
          } else {
            ++c.takes;
            std::printf("sparsecap run: recording %s at %.0f Hz (calibration #%d)\n", path.c_str(), take_rate_hz, cal.number());
          }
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
        } else {
          ++c.reconstruct_failures;
        }
      }
      if (vmc.bone_count() > 0) {
        const bool tracking = sent_pose && out.lost == 0;
        if (vmc.send(f.time_s - start_s, vmc_state(cal), tracking, sent_pose ? &out.pose : nullptr) == Result::ok) {
          ++c.streamed;
          if (sent_pose) ++c.streamed_poses;
        } else {
          ++c.stream_errors;
        }
      }
      BvhRecorder& recorder = recorders[static_cast<std::size_t>(current_recorder)];
      if (sent_pose && recorder.is_open()) {
        if (recorder.write_frame(out.pose, f.time_s) == Result::ok) ++c.recorded;
        else ++c.record_errors;
      }
      const double latency = clock.now_s() - f.time_s;
      c.latency_sum_s += latency;
      if (latency > c.latency_max_s) c.latency_max_s = latency;
      status.on_frame(f.time_s, latency, cal.active() ? std::popcount(out.live) : 0, f.sensor_count);
    } else if (r != Result::timeout) {
      status.clear();
      std::fprintf(stderr, "sparsecap run: the tracker source failed: %s\n", source.last_error());
      break;
    }
    status.maybe_draw(clock.now_s(), source.state(), cal, c);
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

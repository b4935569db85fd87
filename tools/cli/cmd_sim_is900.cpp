// sparsecap-tool sim-is900: an IS-900 tracker emulator on a pseudo-terminal, playing a BVH clip
// through the sensor simulator, or a tracker recording as it is (docs/is900-emulator.md).
#include <array>
#include <atomic>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include "commands.h"
#include "sparsecap/is900_emulator/clip_playback.h"
#include "sparsecap/is900_emulator/is900_emulator.h"
#include "sparsecap/is900_emulator/pty_link.h"
#include "sparsecap/is900_emulator/recording_playback.h"

namespace sparsecap::cli {
namespace {

std::atomic<bool> g_stop{false};

extern "C" void on_stop_signal(int) { g_stop.store(true); }

struct SimIs900Args {
  std::string clip, recording, link, faults;
  int baud = 115200;
  double rate_hz = 0.0;
  std::uint64_t seed = 1;
  double reboot_s = 2.0;
  double tpose_hold_s = 1.5;
  bool once = false, start_on_stream = false;
  bool no_offsets = false, no_noise = false;
  double arms_down_hold_s = 0.0;
  int stations = 0;
  std::string station_ids, saved_config;
};

/// The configuration saved in the box: --saved-config's changes to the factory one with the
/// stations that have a sensor enabled (sensor_of_slot: emu::station_sensors).
emu::Is900BoxConfig saved_config_of(const std::string& changes,
                                    const std::array<int, hal::kIs900MaxStations>& sensor_of_slot) {
  emu::Is900BoxConfig factory = emu::factory_config(0);
  for (int slot = 0; slot < hal::kIs900MaxStations; ++slot) {
    if (sensor_of_slot[static_cast<std::size_t>(slot)] >= 0) factory.enabled_mask |= 1u << slot;
  }
  return emu::parse_box_config(changes, factory);
}

/// CLI11 check of --station-ids: what emu::station_sensors refuses for as many sensors as a box
/// can have (the count is checked against the clip's sensors when it is read).
std::string check_station_ids(const std::string& ids) {
  if (ids.empty()) return "one to " + std::to_string(kMaxSensors) + " station IDs, one per sensor";
  emu::Is900EmulatorOptions options;
  options.station_ids = ids;
  try {
    (void)emu::station_sensors(options, kMaxSensors);
    return {};
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
}

int run_sim_is900(const SimIs900Args& a) {
  emu::ClipPlaybackOptions playback_options;
  playback_options.rate_hz = a.rate_hz;
  playback_options.simulation.seed = a.seed;
  playback_options.simulation.tpose_hold_s = a.tpose_hold_s;
  playback_options.simulation.arms_down_hold_s = a.arms_down_hold_s;
  playback_options.simulation.mounting_offsets = !a.no_offsets;
  if (a.no_noise) playback_options.simulation.position_noise_m = playback_options.simulation.rotation_noise_rad = 0.0f;
  if (a.clip.empty() == a.recording.empty())
    throw std::invalid_argument("give --clip FILE.bvh or --recording FILE.csv, not both");
  const emu::ClipPlayback playback = a.recording.empty() ? emu::simulate_clip_playback(a.clip, playback_options)
                                                         : emu::load_recording_playback(a.recording);

  emu::Is900EmulatorOptions options;
  options.baud = a.baud;
  options.update_rate_hz = playback.rate_hz;
  options.loop = !a.once;
  options.start_on_stream = a.start_on_stream;
  options.reboot_s = a.reboot_s;
  options.seed = a.seed;
  options.faults = emu::parse_faults(a.faults);
  options.stations = a.stations;
  options.station_ids = a.station_ids;
  if (playback.frames.empty()) throw std::invalid_argument("no frames to play");
  const std::array<int, hal::kIs900MaxStations> sensor_of_slot =
      emu::station_sensors(options, playback.frames.front().sensor_count);
  if (!a.saved_config.empty()) options.saved_config = saved_config_of(a.saved_config, sensor_of_slot);
  emu::Is900Emulator emulator(playback.frames, options);

  // Handlers before the link exists, so that a signal always ends in the link's removal.
  struct sigaction action {};
  action.sa_handler = on_stop_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  std::signal(SIGPIPE, SIG_IGN);

  emu::PtyLink link(a.link);
  if (a.recording.empty()) {
    std::printf("sim-is900: %s, %zu frames at %.1f Hz (clip %.1f fps%s, T-pose %s), %s, seed %llu\n", a.clip.c_str(),
                playback.frames.size(), playback.rate_hz, playback.clip_fps,
                playback.from_manifest ? " from clips.tsv" : " from the header",
                playback.frame0_is_tpose     ? "frame 0"
                : playback.tpose_synthesised ? "synthesised"
                                             : "rest pose",
                a.once ? "once" : "looping", static_cast<unsigned long long>(a.seed));
  } else {
    std::printf("sim-is900: recording %s, %zu steps at %.2f Hz (its own time line), %s\n", a.recording.c_str(),
                playback.frames.size(), playback.rate_hz, a.once ? "once" : "looping");
  }
  std::printf("sim-is900: stations");
  for (int slot = 0; slot < hal::kIs900MaxStations; ++slot) {
    const int sensor = sensor_of_slot[static_cast<std::size_t>(slot)];
    if (sensor >= 0) {
      std::printf(" %c=%s", hal::is900_station_id(slot),
                  playback.sensor_names[static_cast<std::size_t>(sensor)].c_str());
    }
  }
  std::printf("; %d baud (%d bytes/s); reboot %.1f s\n", a.baud, a.baud / 10, a.reboot_s);
  std::printf("sim-is900: power-up (%s): %s\n", options.saved_config ? "--saved-config" : "factory",
              emu::format_box_config(emulator.saved_config()).c_str());
  for (const emu::FaultSpec& f : options.faults) std::printf("sim-is900: fault %s\n", emu::format_fault(f).c_str());
  std::printf("sim-is900: %s -> %s (Ctrl-C to stop)\n", link.link_path().c_str(), link.slave_name().c_str());
  std::fflush(stdout);

  const emu::LoopStats loop = emu::run_emulator_loop(emulator, link, g_stop);
  const emu::Is900EmulatorStats& s = emulator.stats();
  std::printf(
      "sim-is900: sent %llu bytes (%llu dropped unread), %llu data records in %llu cycles (%llu skipped: link "
      "busy), %llu replies; received %llu bytes, %llu commands (%llu ignored); %llu reboots\n",
      static_cast<unsigned long long>(loop.bytes_written), static_cast<unsigned long long>(loop.bytes_dropped),
      static_cast<unsigned long long>(s.data_records), static_cast<unsigned long long>(s.cycles),
      static_cast<unsigned long long>(s.cycles_skipped), static_cast<unsigned long long>(s.system_records),
      static_cast<unsigned long long>(loop.bytes_read), static_cast<unsigned long long>(s.commands),
      static_cast<unsigned long long>(s.ignored_commands), static_cast<unsigned long long>(s.reboots));
  return 0;
}

}  // namespace

void add_sim_is900_command(CLI::App& app, int& exit_status) {
  auto a = std::make_shared<SimIs900Args>();
  CLI::App* cmd = app.add_subcommand(
      "sim-is900", "IS-900 tracker emulator on a pseudo-terminal, playing a BVH clip or a tracker recording");
  cmd->add_option("--clip", a->clip, "BVH clip played as the trackers (cmu-daz sensors)")->check(CLI::ExistingFile);
  cmd->add_option(
         "--recording", a->recording,
         "Tracker recording (CSV, docs/recording-format.md) played as it is, at its own rate: sensors pelvis, lhand, "
         "rhand, lankle, rankle are stations 1-5 (instead of --clip; the simulation options do not apply)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--link", a->link, "Path of the symlink to the pty's slave side (the 'serial port')")->required();
  cmd->add_option("--baud", a->baud, "Simulated link speed; bytes/s = baud / 10")->check(CLI::Range(300, 4000000));
  cmd->add_option("--rate", a->rate_hz, "Tracker update rate, Hz (default: the clip's true rate)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--seed", a->seed, "Seed of the sensor simulation and of the faults");
  cmd->add_option("--fault", a->faults,
                  "Faults, comma-separated, each kind[:key=value...]: split[:max=7:gap=5] garbage[:p=0.05:max=8] "
                  "bitflip[:p=0.01] unknown[:p=0.05:station=7] silence[:at=5:for=3:every=0] reboot[:at=10:every=0] "
                  "lost[:station=2:at=4:for=2:every=0] status54 units[:count=1:at=0:for=0] nolist "
                  "(docs/is900-emulator.md)");
  cmd->add_option("--reboot-time", a->reboot_s, "Seconds the box is silent after ^Y (a real one: 15-20)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--tpose-hold", a->tpose_hold_s, "Seconds of T-pose before the motion")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--once", a->once, "Play the clip once and exit (default: loop)");
  cmd->add_flag("--start-on-stream", a->start_on_stream,
                "Start the clip or recording when the host first turns continuous output on (C), not at power-up");
  cmd->add_option(
         "--arms-down-hold", a->arms_down_hold_s,
         "Seconds the performer first holds the arms down, then raises them into the T-pose (a second calibration hold "
         "that measures the shoulders; 0: none, the default). The daemon's bring-up takes the first half second or so")
      ->check(CLI::NonNegativeNumber);
  CLI::Option* stations =
      cmd->add_option("--stations", a->stations,
                      "Stations the box has: the first N sensors (1 pelvis, 2 lhand, 3 rhand, 4 lankle, 5 rankle) as "
                      "stations 1-N; the others send nothing and read 0 in the l* reply (default: all 5; VRPN's "
                      "driver handles 4)")
          ->check(CLI::PositiveNumber);
  cmd->add_option("--station-ids", a->station_ids,
                  "Stations the sensors are plugged into, one ID (1-9, A-C) per sensor in sensor order: 14 puts "
                  "pelvis on station 1 and lhand on station 4, 2 and 3 absent (instead of --stations; records still "
                  "go out in station order)")
      ->check(check_station_ids)
      ->excludes(stations);
  cmd->add_option(
         "--saved-config", a->saved_config,
         "Configuration saved in the box (^K) before it was switched on: it powers up in it and returns to it after "
         "a reboot. Changes to the factory one (continuous, ascii, inches, ms, list=2:4:1, every station with a "
         "sensor enabled), comma-separated: continuous|polled, ascii|binary, inches|cm, ms|us, list=CODES (every "
         "station), list{ID}=CODES (one station), enabled=IDS|none. E.g. polled,binary,cm,list=2:11:21:40:1")
      ->check([](const std::string& changes) {
        try {
          (void)emu::parse_box_config(changes, emu::factory_config(0));
          return std::string{};
        } catch (const std::invalid_argument& e) {
          return std::string(e.what());
        }
      });
  cmd->add_flag("--no-offsets", a->no_offsets, "Trackers without mounting offsets");
  cmd->add_flag("--no-noise", a->no_noise, "Trackers without noise");
  cmd->callback(
      [a, &exit_status] { exit_status = run_reporting_errors("sim-is900", [&] { return run_sim_is900(*a); }); });
}

}  // namespace sparsecap::cli

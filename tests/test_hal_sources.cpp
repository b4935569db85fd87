// The tracker sources of hal (docs/hal.md): the IS-900 driver's bring-up, watchdog and reconnect
// state machine against the IS-900 emulator (tools/is900_emulator, docs/is900-emulator.md) on a
// manual clock: a box already streaming ASCII, wrong units, silence, a reboot, a pulled cable,
// the raw capture and its replay, the frame replay and fake backends, and the driver over a real
// pseudo-terminal with the emulator's loop.
#include <doctest/doctest.h>

#include <fcntl.h>
#include <poll.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#if !SPARSECAP_TEST_NO_THREADS
#include <thread>
#endif
#include <vector>

#include "sparsecap/hal/fake_source.h"
#include "sparsecap/hal/frame_replay_source.h"
#include "sparsecap/hal/is900_capture.h"
#include "sparsecap/hal/is900_source.h"
#include "sparsecap/hal/serial_transport.h"
#include "sparsecap/is900_emulator/is900_emulator.h"
#include "sparsecap/is900_emulator/pty_link.h"

using namespace sparsecap;
using namespace sparsecap::hal;
using sparsecap::emu::Is900BoxConfig;
using sparsecap::emu::Is900Emulator;
using sparsecap::emu::Is900EmulatorOptions;

namespace {

using Bytes = std::vector<std::uint8_t>;

// ---------------------------------------------------------------------------------------------
// The box: the emulator with two sensors on stations 1 and 4
// ---------------------------------------------------------------------------------------------

/// What the trackers do: 500 updates, looping. Sensor s moves along x and turns about z; sensor 1
/// (station 4) loses tracking every seventh update.
std::vector<TrackerFrame> box_clip() {
  std::vector<TrackerFrame> clip(500);
  for (std::size_t k = 0; k < clip.size(); ++k) {
    TrackerFrame& f = clip[k];
    f.time_s = 0.01 * static_cast<double>(k);
    f.sensor_count = 2;
    for (std::size_t s = 0; s < 2; ++s) {
      TrackerSample& sample = f.samples[s];
      sample.position = Vec3(0.1f * static_cast<float>(s) + 0.001f * static_cast<float>(k), -0.2f, 1.0f);
      sample.orientation =
          Quat(Eigen::AngleAxisf(0.01f * static_cast<float>(k) + 0.1f * static_cast<float>(s), Vec3::UnitZ()));
      sample.tracked = !(s == 1 && k % 7 == 3);
    }
  }
  return clip;
}

/// A box with sensors on stations 1 and 4 at 100 Hz, saved (so switched on) polled, ASCII, inches,
/// list 2,4,1: powered up, not streaming. A reboot takes 0.5 s.
Is900EmulatorOptions quiet_box() {
  Is900EmulatorOptions o;
  o.update_rate_hz = 100.0;
  o.reboot_s = 0.5;
  o.station_ids = "14";
  o.saved_config = emu::factory_config(0);
  o.saved_config->enabled_mask = 1u << 0 | 1u << 3;
  o.saved_config->continuous = false;
  return o;
}

/// Saved continuous ASCII in inches with the driver's list 2,11,21,40,1: switched on, it streams.
Is900BoxConfig streaming_ascii_config() {
  Is900BoxConfig c = *quiet_box().saved_config;
  c.continuous = true;
  for (Is900OutputList& list : c.output_lists) list = Is900OutputList::recommended();
  return c;
}

/// The serial port of a box on a manual clock. What the box sends while the port is closed is
/// lost; a read waits on the clock in 1 ms steps until the box has sent something.
struct BoxTransport final : SerialTransport {
  ManualClock& clock;
  Is900Emulator* box = nullptr;
  double origin_s = 0.0;  ///< clock time of the box's time 0 (switched on)
  bool plugged = true;
  bool opened = false;
  int chunk = 48;  ///< bytes per read at most, so records split across reads
  std::vector<double> open_times;
  std::vector<std::string> writes;
  std::string written;
  std::size_t queued_at_open = 0;  ///< bytes the box still had to send when the port last opened
  std::size_t queued_at_stop = 0;  ///< bytes the box still had to send after the last `c`
  Bytes pending;                   ///< sent by the box, not yet read

  explicit BoxTransport(ManualClock& c) : clock(c) {}
  double box_time() const { return clock.now_s() - origin_s; }
  void run_box() {
    box->advance(box_time(), &pending);
    if (!opened || !plugged) pending.clear();
  }
  void to_box(std::string_view text) {
    box->receive({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}, box_time());
  }

  Result open(const SerialSettings&) override {
    open_times.push_back(clock.now_s());
    if (!plugged) return Result::io_error;
    run_box();
    queued_at_open = box->queued();
    opened = true;
    return Result::ok;
  }
  void close() override { opened = false; }
  bool is_open() const override { return opened; }
  Result read(std::span<std::uint8_t> out, double timeout_s, int* out_count) override {
    *out_count = 0;
    if (!opened || !plugged) return Result::io_error;
    const double end = clock.now_s() + timeout_s;
    run_box();
    while (pending.empty() && clock.now_s() < end) {
      clock.sleep_until(std::min(end, clock.now_s() + 0.001));
      run_box();
    }
    if (pending.empty()) return Result::timeout;
    const std::size_t n = std::min({pending.size(), out.size(), static_cast<std::size_t>(chunk)});
    std::copy_n(pending.begin(), n, out.begin());
    pending.erase(pending.begin(), pending.begin() + static_cast<long>(n));
    *out_count = static_cast<int>(n);
    return Result::ok;
  }
  Result write(std::span<const std::uint8_t> bytes) override {
    if (!opened || !plugged) return Result::io_error;
    writes.emplace_back(bytes.begin(), bytes.end());
    written.append(bytes.begin(), bytes.end());
    box->receive(bytes, box_time());
    if (writes.back() == "c") queued_at_stop = box->queued();
    return Result::ok;
  }
  Result flush_input() override {
    if (!opened || !plugged) return Result::io_error;
    run_box();
    pending.clear();
    return Result::ok;
  }
};

Is900SerialSourceConfig driver_config() {
  Is900SerialSourceConfig c;
  REQUIRE(c.serial.set_path("/dev/ttyS0") == Result::ok);
  const std::vector<char> ids{'1', '4'};
  REQUIRE(c.link.stations.set(ids) == Result::ok);
  return c;
}

const std::string kBringup = "cSuSO1,2,11,21,40,1\rO1\rO4,2,11,21,40,1\rO4\rfMT\rMZ\rC";

/// The frame carries what the box sent in one update cycle: the one its device time (item 21,
/// counted from the box's MZ) falls on, and that cycle's samples of the clip.
void check_frame_values(const SourceFrame& f, const Is900Emulator& box) {
  CHECK(f.has_device_time);
  const double cycle = (f.device_time_s + box.timestamp_zero_s()) * box.options().update_rate_hz;
  const auto k = static_cast<std::uint64_t>(std::llround(cycle));
  CHECK(std::fabs(cycle - static_cast<double>(k)) < 1e-3);
  const TrackerFrame& sent = box.frame_of_cycle(k);
  for (std::size_t s = 0; s < static_cast<std::size_t>(sent.sensor_count); ++s) {
    const TrackerSample& sample = f.frame.samples[s];
    CHECK(f.updated[s]);
    CHECK((sample.position - sent.samples[s].position).norm() < 1e-5f);
    CHECK(std::fabs(std::fabs(sample.orientation.dot(sent.samples[s].orientation)) - 1.0f) < 1e-5f);
    CHECK(sample.tracked == sent.samples[s].tracked);
  }
}

/// Reads frames until n arrived or max_s of clock time passed.
std::vector<SourceFrame> read_frames(TrackerSource& src, Clock& clock, int n, double max_s) {
  std::vector<SourceFrame> frames;
  const double end = clock.now_s() + max_s;
  while (static_cast<int>(frames.size()) < n && clock.now_s() < end) {
    SourceFrame f;
    const Result r = src.read_frame(0.1, &f);
    if (r == Result::ok)
      frames.push_back(f);
    else if (r != Result::timeout)
      break;
  }
  return frames;
}

/// The driver on a box on a manual clock: box options and config tweaks go before start().
struct Rig {
  ManualClock clock;
  Is900EmulatorOptions box_options = quiet_box();
  double box_on_s = 0.0;  ///< the box was switched on this long before start()
  std::optional<Is900Emulator> box;
  BoxTransport link{clock};
  Is900SerialSourceConfig config = driver_config();
  std::optional<Is900SerialSource> source;

  explicit Rig(double t0 = 0.0) : clock(t0) {}
  Is900SerialSource& start() {
    box.emplace(box_clip(), box_options);
    link.box = &*box;
    link.origin_s = clock.now_s() - box_on_s;
    source.emplace(config, link, clock);
    REQUIRE(source->open() == Result::ok);
    REQUIRE(source->start() == Result::ok);
    return *source;
  }
  std::vector<SourceFrame> frames(int n, double max_s) { return read_frames(*source, clock, n, max_s); }
  /// The box reboots now (as by ^Y: a power glitch, or someone at its serial console).
  void reboot_box() { link.to_box("\x19"); }
};

std::string temp_path(const char* name) {
  return (std::filesystem::temp_directory_path() /
          (std::string("sparsecap_") + std::to_string(::getpid()) + "_" + name))
      .string();
}

void check_same_frames(const std::vector<SourceFrame>& a, const std::vector<SourceFrame>& b) {
  REQUIRE(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    CHECK(a[i].sequence == b[i].sequence);
    CHECK(a[i].frame.time_s == b[i].frame.time_s);
    CHECK(a[i].device_time_s == b[i].device_time_s);
    CHECK(a[i].frame.sensor_count == b[i].frame.sensor_count);
    for (int s = 0; s < a[i].frame.sensor_count; ++s) {
      const auto k = static_cast<std::size_t>(s);
      CHECK(a[i].updated[k] == b[i].updated[k]);
      CHECK(a[i].frame.samples[k].tracked == b[i].frame.samples[k].tracked);
      CHECK(a[i].frame.samples[k].position == b[i].frame.samples[k].position);
      CHECK(a[i].frame.samples[k].orientation.coeffs() == b[i].frame.samples[k].orientation.coeffs());
    }
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Interface pieces
// ---------------------------------------------------------------------------------------------

TEST_CASE("StationMap validates IDs and maps stations to sensors") {
  StationMap map;
  const std::vector<char> good{'1', 'b', '4'};
  REQUIRE(map.set(good) == Result::ok);
  CHECK(map.sensor_count() == 3);
  CHECK(map.station(1) == 'B');
  CHECK(map.sensor_of('4') == 2);
  CHECK(map.sensor_of('b') == 1);
  CHECK(map.sensor_of('2') == -1);
  const std::vector<char> dup{'1', '1'};
  const std::vector<char> bad{'1', 'D'};
  const std::vector<char> many{'1', '2', '3', '4', '5', '6', '7'};
  CHECK(map.set(dup) == Result::invalid_argument);
  CHECK(map.set(bad) == Result::invalid_argument);
  CHECK(map.set(many) == Result::capacity_exceeded);
  CHECK(map.sensor_count() == 3);
}

TEST_CASE("TrackerSource enforces the call order") {
  ManualClock clock;
  FakeSourceConfig fc;
  FakeTrackerSource src(fc, clock);
  SourceFrame f;
  CHECK(src.read_frame(0.0, &f) == Result::invalid_argument);
  CHECK(src.start() == Result::invalid_argument);
  REQUIRE(src.open() == Result::ok);
  CHECK(src.open() == Result::invalid_argument);
  CHECK(src.state() == SourceState::idle);
  CHECK(src.read_frame(0.0, &f) == Result::invalid_argument);
  REQUIRE(src.start() == Result::ok);
  CHECK(src.read_frame(-1.0, &f) == Result::invalid_argument);
  CHECK(src.read_frame(NAN, &f) == Result::invalid_argument);
  CHECK(src.read_frame(0.0, nullptr) == Result::invalid_argument);
  CHECK(src.read_frame(0.0, &f) == Result::ok);
  src.close();
  CHECK(src.state() == SourceState::closed);
  CHECK(src.stats().frames_delivered == 1);
  CHECK(std::string(describe(SourceState::streaming)) == "streaming");
}

// ---------------------------------------------------------------------------------------------
// IS-900 driver against the emulator on a manual clock
// ---------------------------------------------------------------------------------------------

TEST_CASE("IS-900 bring-up sends the commands in order and streams frames") {
  for (const bool short_status : {false, true}) {
    CAPTURE(short_status);
    Rig r(100.0);
    if (short_status) r.box_options.faults = emu::parse_faults("status54");
    Is900SerialSource& src = r.start();
    CHECK(src.state() == SourceState::disconnected);

    const std::vector<SourceFrame> frames = r.frames(50, 10.0);
    REQUIRE(frames.size() == 50);
    CHECK(src.state() == SourceState::streaming);
    CHECK(r.link.written == kBringup);
    const std::vector<std::string> expected{
        "c", "S", "u", "S", "O1,2,11,21,40,1\r", "O1\r", "O4,2,11,21,40,1\r", "O4\r", "f", "MT\r", "MZ\r", "C"};
    CHECK(r.link.writes == expected);
    CHECK(r.box->config().format.units == Is900Units::centimetres);
    CHECK(r.box->config().format.mode == Is900Mode::binary);
    // Host times on the manual clock: the stop settle (0.25 s) precedes the first status.
    CHECK(frames.front().frame.time_s > 100.25);
    for (std::size_t i = 0; i < frames.size(); ++i) {
      check_frame_values(frames[i], *r.box);
      CHECK(frames[i].frame.sensor_count == 2);
      if (i > 0) {
        CHECK(frames[i].sequence == frames[i - 1].sequence + 1);
        CHECK(frames[i].frame.time_s > frames[i - 1].frame.time_s);
      }
    }
    const SourceStats& s = src.stats();
    CHECK(s.records == 100);
    CHECK(s.frames_completed == 50);
    CHECK(s.frames_delivered == 50);
    CHECK(s.frames_superseded == 0);
    CHECK(s.frames_incomplete == 0);
    CHECK(s.bringups == 1);
    CHECK(s.units_mismatches == 0);
    CHECK(s.output_lists_unverified == 0);
    CHECK(s.system_records == 4);  // two status records, two list replies
    CHECK(r.box->stats().system_records == 4);
    CHECK(s.bytes_sent == kBringup.size());
    CHECK(s.watchdog_resets == 0);
    CHECK(s.reconnects == 0);
    CHECK(std::string(src.last_error()).empty());
  }
}

TEST_CASE("IS-900 driver returns only the newest frame when several completed") {
  Rig r;
  r.link.chunk = 4096;
  Is900SerialSource& src = r.start();
  REQUIRE(r.frames(1, 5.0).size() == 1);
  // Three updates pile up before the host reads.
  r.clock.advance(3.0 / r.box_options.update_rate_hz);
  SourceFrame f;
  REQUIRE(src.read_frame(0.0, &f) == Result::ok);
  CHECK(src.stats().frames_superseded == 2);
  check_frame_values(f, *r.box);
  CHECK(f.sequence == 3);
}

TEST_CASE("IS-900 driver tolerates a box without output-list replies") {
  Rig r;
  r.box_options.faults = emu::parse_faults("nolist");
  Is900SerialSource& src = r.start();
  REQUIRE(r.frames(10, 5.0).size() == 10);
  CHECK(r.link.written == kBringup);
  CHECK(r.box->stats().list_queries_unanswered == 2);
  CHECK(src.stats().output_lists_unverified == 2);
}

TEST_CASE("IS-900 driver stops a box already streaming ASCII") {
  Rig r;
  r.box_options.saved_config = streaming_ascii_config();
  // Streaming for a while when the port opens: ASCII at 100 Hz fills the link, so the port opens
  // in the middle of a record and `c` arrives in the middle of another, whose rest still comes.
  r.box_on_s = 1.0037;
  Is900SerialSource& src = r.start();
  const std::vector<SourceFrame> frames = r.frames(20, 5.0);
  REQUIRE(frames.size() == 20);
  CHECK(r.link.queued_at_open > 0);
  CHECK(r.link.queued_at_stop > 0);
  CHECK(r.link.written == kBringup);
  CHECK(r.box->config().format.mode == Is900Mode::binary);
  CHECK(src.stats().bytes_discarded > 0);  // the tail and the in-flight rest after `c`, drained
  for (const SourceFrame& f : frames) check_frame_values(f, *r.box);
}

TEST_CASE("IS-900 driver notices wrong units through the status record") {
  SUBCASE("the box ignores the first u: retried") {
    Rig r;
    r.box_options.faults = emu::parse_faults("units:count=1");
    Is900SerialSource& src = r.start();
    REQUIRE(r.frames(5, 5.0).size() == 5);
    CHECK(r.link.written == "cSuSuSO1,2,11,21,40,1\rO1\rO4,2,11,21,40,1\rO4\rfMT\rMZ\rC");
    CHECK(r.box->stats().units_ignored == 1);
    CHECK(src.stats().units_mismatches == 1);
    CHECK(src.stats().bringup_failures == 0);
  }
  SUBCASE("the box takes no units for 3 s: reported, retried after backoff") {
    Rig r;
    r.box_options.faults = emu::parse_faults("units:count=0:at=0:for=3");
    Is900SerialSource& src = r.start();
    CHECK(r.frames(1, 3.0).empty());
    CHECK(src.state() != SourceState::streaming);
    CHECK(src.stats().units_mismatches >= 3);
    CHECK(src.stats().bringup_failures >= 1);
    CHECK(std::string(src.last_error()).find("units") != std::string::npos);
    CHECK(r.link.written.rfind("cSuSuSuS", 0) == 0);
    CHECK(r.link.written.find('O') == std::string::npos);  // never configured stations, never streamed
    CHECK(r.link.written.find('C') == std::string::npos);
    CHECK(r.link.open_times.size() >= 2);  // reopened after the abandoned bring-up
    CHECK(r.box->stats().units_ignored == src.stats().units_mismatches);
    // From 3 s the box takes them: the driver recovers on its own.
    REQUIRE(r.frames(5, 20.0).size() == 5);
    CHECK(src.state() == SourceState::streaming);
    CHECK(src.stats().reconnects == 1);
  }
}

TEST_CASE("IS-900 driver abandons bring-up without status and reopens") {
  Rig r;
  // A box rebooting for 4 s from the start: deaf and silent, S is never answered.
  r.box_options.reboot_s = 4.0;
  r.box_options.faults = emu::parse_faults("reboot:at=0");
  Is900SerialSource& src = r.start();
  CHECK(r.frames(1, 4.0).empty());
  CHECK(r.link.written.rfind("cSSS", 0) == 0);  // three status attempts, one second apart
  CHECK(src.stats().bringup_failures >= 1);
  CHECK(std::string(src.last_error()).find("status") != std::string::npos);
  CHECK(r.box->stats().reboots == 1);
  REQUIRE(r.frames(3, 20.0).size() == 3);
}

TEST_CASE("IS-900 watchdog: silence for 2 s means a full reconfiguration") {
  Rig r;
  Is900SerialSource& src = r.start();
  const std::vector<SourceFrame> before = r.frames(30, 5.0);
  REQUIRE(before.size() == 30);
  const double last = before.back().frame.time_s;
  r.reboot_box();  // then back in its saved configuration: ASCII, inches, polled
  std::vector<SourceFrame> after = r.frames(10, 10.0);
  REQUIRE(after.size() == 10);
  CHECK(src.stats().watchdog_resets == 1);
  CHECK(src.stats().bringups == 2);
  CHECK(r.link.written == kBringup + kBringup);  // the whole configuration again
  CHECK(after.front().frame.time_s - last > 2.0);
  CHECK(after.front().frame.time_s - last < 3.0);
  CHECK(r.link.open_times.size() == 1);  // the port stayed open
  for (const SourceFrame& f : after) check_frame_values(f, *r.box);
}

TEST_CASE("IS-900 driver reconnects with backoff after the cable is pulled") {
  Rig r;
  Is900SerialSource& src = r.start();
  REQUIRE(r.frames(10, 5.0).size() == 10);
  r.link.plugged = false;  // the device path vanished
  r.link.opened = false;
  const double pulled = r.clock.now_s();
  CHECK(r.frames(1, 20.0).empty());
  CHECK(src.state() == SourceState::disconnected);
  CHECK(src.stats().link_losses == 1);
  // Attempts: at once (start), then 0.5, 1, 2, 4, 8, 8 ... after the loss.
  REQUIRE(r.link.open_times.size() >= 5);
  CHECK(r.link.open_times[1] - pulled == doctest::Approx(0.5).epsilon(0.05));
  CHECK(r.link.open_times[2] - r.link.open_times[1] == doctest::Approx(1.0));
  CHECK(r.link.open_times[3] - r.link.open_times[2] == doctest::Approx(2.0));
  CHECK(r.link.open_times[4] - r.link.open_times[3] == doctest::Approx(4.0));
  for (std::size_t i = 5; i < r.link.open_times.size(); ++i) {
    CHECK(r.link.open_times[i] - r.link.open_times[i - 1] == doctest::Approx(8.0));
  }
  CHECK(src.stats().open_failures == r.link.open_times.size() - 1);
  r.link.plugged = true;  // plugged back; the box kept streaming meanwhile
  const std::vector<SourceFrame> frames = r.frames(10, 20.0);
  REQUIRE(frames.size() == 10);
  CHECK(src.stats().reconnects == 1);
  CHECK(src.backoff_s() == r.config.backoff_initial_s);
  CHECK(r.link.written == kBringup + kBringup);
  for (const SourceFrame& f : frames) check_frame_values(f, *r.box);
}

TEST_CASE("A missing station makes incomplete frames with held, untracked samples") {
  Rig r;
  Is900SerialSource& src = r.start();
  const std::vector<SourceFrame> good = r.frames(5, 5.0);
  REQUIRE(good.size() == 5);
  r.link.to_box("l4,0\r");  // station 4 is switched off at the box: it stops reporting
  const std::vector<SourceFrame> frames = r.frames(5, 5.0);
  REQUIRE(frames.size() == 5);
  for (const SourceFrame& f : frames) {
    CHECK(f.updated[0]);
    CHECK_FALSE(f.updated[1]);
    CHECK_FALSE(f.frame.samples[1].tracked);
    CHECK(f.frame.samples[1].position == good.back().frame.samples[1].position);
  }
  CHECK(src.stats().frames_incomplete >= 4);
}

TEST_CASE("Raw capture written by the driver replays to the same frames") {
  const std::string path = temp_path("capture.bin");
  std::vector<SourceFrame> live;
  {
    Rig r;
    // Already streaming ASCII, then a reboot: drains, resets, two bring-ups.
    r.box_options.saved_config = streaming_ascii_config();
    r.box_on_s = 1.0037;
    RawCaptureWriter writer;
    REQUIRE(writer.open(path.c_str()) == Result::ok);
    r.config.capture = &writer;
    Is900SerialSource& src = r.start();
    live = r.frames(25, 20.0);
    REQUIRE(live.size() == 25);
    CHECK(r.link.queued_at_stop > 0);
    r.reboot_box();
    const std::vector<SourceFrame> after = r.frames(15, 20.0);
    live.insert(live.end(), after.begin(), after.end());
    REQUIRE(live.size() == 40);
    CHECK(src.stats().watchdog_resets == 1);
    CHECK(src.stats().frames_superseded == 0);
    CHECK(src.stats().capture_errors == 0);
    REQUIRE(writer.close() == Result::ok);
  }
  for (const ReplayPacing pacing : {ReplayPacing::as_fast_as_possible, ReplayPacing::recorded}) {
    CAPTURE(static_cast<int>(pacing));
    ManualClock clock(5000.0);
    Is900CaptureReplayConfig rc;
    REQUIRE(rc.set_path(path) == Result::ok);
    const std::vector<char> ids{'1', '4'};
    REQUIRE(rc.link.stations.set(ids) == Result::ok);
    rc.pacing = pacing;
    Is900CaptureReplaySource replay(rc, clock);
    REQUIRE(replay.open() == Result::ok);
    REQUIRE(replay.start() == Result::ok);
    std::vector<SourceFrame> frames;
    SourceFrame f;
    Result res = Result::ok;
    while ((res = replay.read_frame(0.05, &f)) != Result::no_data) {
      REQUIRE(succeeded(res));
      if (res == Result::ok) frames.push_back(f);
    }
    CHECK(replay.state() == SourceState::finished);
    check_same_frames(live, frames);
    CHECK(replay.stats().bytes_discarded > 0);
    if (pacing == ReplayPacing::recorded) {
      // The last frame came out when the clock reached its recorded offset.
      CHECK(clock.now_s() - 5000.0 == doctest::Approx(live.back().frame.time_s).epsilon(0.01));
    }
  }
  std::filesystem::remove(path);
}

TEST_CASE("Raw capture reader rejects malformed files") {
  const std::string path = temp_path("bad.bin");
  RawCaptureReader reader;
  CHECK(reader.open(path.c_str()) == Result::io_error);
  // Not regular files: refused unread, and a FIFO without a writer does not block the open.
  CHECK(reader.open(std::filesystem::temp_directory_path().c_str()) == Result::invalid_argument);
  CHECK(reader.open("/dev/zero") == Result::invalid_argument);
  {
    const std::string fifo = temp_path("capture.fifo");
    std::filesystem::remove(fifo);
    REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
    CHECK(reader.open(fifo.c_str()) == Result::invalid_argument);
    std::filesystem::remove(fifo);
  }
  {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    std::fputs("NOTACAPTUREFILE!", f);
    std::fclose(f);
  }
  CHECK(reader.open(path.c_str()) == Result::invalid_argument);
  {
    RawCaptureWriter w;
    REQUIRE(w.open(path.c_str()) == Result::ok);
    const Bytes b{1, 2, 3};
    REQUIRE(w.write(RawCaptureKind::received, 1.5, b) == Result::ok);
    REQUIRE(w.close() == Result::ok);
  }
  REQUIRE(reader.open(path.c_str()) == Result::ok);
  RawCaptureChunk c;
  REQUIRE(reader.next(&c) == Result::ok);
  CHECK(c.kind == RawCaptureKind::received);
  CHECK(c.host_time_s == 1.5);
  CHECK(c.bytes.size() == 3);
  CHECK(reader.next(&c) == Result::no_data);
  // Truncate the payload.
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 1);
  REQUIRE(reader.open(path.c_str()) == Result::ok);
  CHECK(reader.next(&c) == Result::invalid_argument);
  reader.close();
  std::filesystem::remove(path);
}

// ---------------------------------------------------------------------------------------------
// Frame replay and fake
// ---------------------------------------------------------------------------------------------

TEST_CASE("FrameReplaySource plays caller frames in order, paced or not") {
  std::vector<TrackerFrame> frames(5);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    frames[i].time_s = 10.0 + 0.1 * static_cast<double>(i);
    frames[i].sensor_count = 2;
    frames[i].samples[0].position = Vec3(static_cast<float>(i), 0, 0);
    frames[i].samples[0].tracked = true;
    frames[i].samples[1].tracked = i % 2 == 0;
  }
  SUBCASE("as fast as possible") {
    ManualClock clock;
    FrameReplaySource src({}, frames, clock);
    REQUIRE(src.open() == Result::ok);
    frames.clear();  // copied at open
    REQUIRE(src.start() == Result::ok);
    SourceFrame f;
    for (int i = 0; i < 5; ++i) {
      REQUIRE(src.read_frame(0.0, &f) == Result::ok);
      CHECK(f.sequence == static_cast<std::uint64_t>(i));
      CHECK(f.frame.time_s == doctest::Approx(10.0 + 0.1 * i));
      CHECK(f.frame.samples[0].position.x() == static_cast<float>(i));
      CHECK(f.updated[1] == (i % 2 == 0));
    }
    CHECK(src.read_frame(0.0, &f) == Result::no_data);
    CHECK(src.state() == SourceState::finished);
    CHECK(clock.now_s() == 0.0);
  }
  SUBCASE("recorded pacing, looping") {
    ManualClock clock(1.0);
    FrameReplayConfig c;
    c.pacing = FramePacing::recorded;
    c.loop = true;
    FrameReplaySource src(c, frames, clock);
    REQUIRE(src.open() == Result::ok);
    REQUIRE(src.start() == Result::ok);
    SourceFrame f;
    REQUIRE(src.read_frame(0.0, &f) == Result::ok);
    CHECK(f.frame.time_s == 1.0);
    CHECK(src.read_frame(0.05, &f) == Result::timeout);
    REQUIRE(src.read_frame(0.1, &f) == Result::ok);
    CHECK(f.frame.time_s == doctest::Approx(1.1));
    for (int i = 0; i < 4; ++i) REQUIRE(src.read_frame(1.0, &f) == Result::ok);
    CHECK(f.frame.samples[0].position.x() == 0.0f);  // looped
    CHECK(f.frame.time_s == doctest::Approx(1.5));
  }
  SUBCASE("bad input") {
    ManualClock clock;
    frames[2].time_s = 0.0;
    FrameReplaySource src({}, frames, clock);
    CHECK(src.open() == Result::invalid_argument);
    CHECK(src.state() == SourceState::closed);
  }
}

TEST_CASE("FakeTrackerSource is deterministic and paced by its clock") {
  ManualClock clock(3.0);
  FakeSourceConfig c;
  c.sensor_count = 3;
  c.rate_hz = 100.0;
  c.untracked_every = 4;
  c.untracked_sensor = 2;
  FakeTrackerSource a(c, clock);
  REQUIRE(a.open() == Result::ok);
  REQUIRE(a.start() == Result::ok);
  SourceFrame f;
  for (int k = 0; k < 10; ++k) {
    REQUIRE(a.read_frame(0.02, &f) == Result::ok);
    CHECK(f.sequence == static_cast<std::uint64_t>(k));
    CHECK(f.frame.time_s == doctest::Approx(3.0 + 0.01 * k));
    CHECK(f.frame.sensor_count == 3);
    CHECK(f.frame.samples[2].tracked == (k % 4 != 0));
    CHECK(f.frame.samples[0].tracked);
    CHECK(std::fabs(f.frame.samples[1].orientation.norm() - 1.0f) < 1e-5f);
    const TrackerSample expected = a.sample(1, static_cast<std::uint64_t>(k));
    CHECK(f.frame.samples[1].position == expected.position);
  }
  CHECK(a.read_frame(0.001, &f) == Result::timeout);
  // Synthetic motion moves; fixed does not.
  FakeSourceConfig fixed = c;
  fixed.motion = FakeSourceConfig::Motion::fixed;
  fixed.fixed_samples[0].position = Vec3(1, 2, 3);
  FakeTrackerSource b(fixed, clock);
  CHECK(b.sample(0, 0).position == b.sample(0, 50).position);
  CHECK(b.sample(0, 0).position == Vec3(1, 2, 3));
  CHECK(a.sample(0, 0).position != a.sample(0, 50).position);
  FakeSourceConfig bad = c;
  bad.untracked_sensor = 3;
  FakeTrackerSource d(bad, clock);
  CHECK(d.open() == Result::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// A real pseudo-terminal
// ---------------------------------------------------------------------------------------------

namespace {

struct Pty {
  int master = -1;
  std::string slave;
  Pty() {
    master = ::posix_openpt(O_RDWR | O_NOCTTY);
    REQUIRE(master >= 0);
    REQUIRE(::grantpt(master) == 0);
    REQUIRE(::unlockpt(master) == 0);
    slave = ::ptsname(master);
    // Non-blocking, so a read of the master never hangs when nothing was written.
    REQUIRE(::fcntl(master, F_SETFL, ::fcntl(master, F_GETFL) | O_NONBLOCK) == 0);
  }
  ~Pty() {
    if (master >= 0) ::close(master);
  }
};

/// The termios transport with the emulator pumped around every call: the pty test in one thread,
/// for cross builds whose tests run under qemu-user (CMAKE_CROSSCOMPILING_EMULATOR), which cannot
/// start threads here.
struct PumpedTty final : SerialTransport {
  PosixTtyTransport tty;
  Is900Emulator& box;
  emu::PtyLink& link;
  const Clock& clock;
  double origin_s;
  emu::LoopStats stats;
  PumpedTty(Is900Emulator& b, emu::PtyLink& l, const Clock& c) : box(b), link(l), clock(c), origin_s(c.now_s()) {}
  void pump() { emu::pump_emulator(box, link, clock.now_s() - origin_s, {}, &stats); }
  Result open(const SerialSettings& s) override { return tty.open(s); }
  void close() override { tty.close(); }
  bool is_open() const override { return tty.is_open(); }
  Result read(std::span<std::uint8_t> out, double timeout_s, int* n) override {
    pump();
    return tty.read(out, std::min(timeout_s, 0.002), n);
  }
  Result write(std::span<const std::uint8_t> b) override {
    const Result r = tty.write(b);
    pump();
    return r;
  }
  Result flush_input() override { return tty.flush_input(); }
};

}  // namespace

TEST_CASE("IS-900 driver over a real pseudo-terminal with the emulator") {
  emu::PtyLink link(temp_path("is900"));
  Is900Emulator box(box_clip(), quiet_box());
  SteadyClock clock;
  Is900SerialSourceConfig config = driver_config();
  REQUIRE(config.serial.set_path(link.slave_name()) == Result::ok);
  config.stop_settle_s = 0.05;
  std::vector<SourceFrame> frames;
  SourceStats stats;
#if SPARSECAP_TEST_NO_THREADS
  MESSAGE("cross build: the emulator is pumped from the driver's thread");
  PumpedTty tty(box, link, clock);
  Is900SerialSource src(config, tty, clock);
  REQUIRE(src.open() == Result::ok);
  REQUIRE(src.start() == Result::ok);
  frames = read_frames(src, clock, 30, 20.0);
  stats = src.stats();
#else
  std::atomic<bool> stop{false};
  std::thread device([&] { (void)emu::run_emulator_loop(box, link, stop); });
  PosixTtyTransport tty;
  Is900SerialSource src(config, tty, clock);
  REQUIRE(src.open() == Result::ok);
  REQUIRE(src.start() == Result::ok);
  frames = read_frames(src, clock, 30, 10.0);
  stats = src.stats();
  stop = true;
  device.join();
#endif
  INFO("state ", describe(src.state()), ", last error '", src.last_error(), "', bytes ", stats.bytes_received,
       ", sent ", stats.bytes_sent, ", bring-ups ", stats.bringups, ", link losses ", stats.link_losses, ", rejected ",
       stats.rejected);
  REQUIRE(frames.size() == 30);
  CHECK(stats.bringups == 1);
  CHECK(stats.units_mismatches == 0);
  CHECK(stats.output_lists_unverified == 0);
  for (const SourceFrame& f : frames) check_frame_values(f, box);
  // Host times are monotonic seconds and increase.
  for (std::size_t i = 1; i < frames.size(); ++i) CHECK(frames[i].frame.time_s >= frames[i - 1].frame.time_s);
  src.close();
}
TEST_CASE("PosixTtyTransport reports a hang-up; libserialport and missing devices fail cleanly") {
  SerialSettings settings;
  REQUIRE(settings.set_path("/dev/sparsecap-no-such-device") == Result::ok);
  PosixTtyTransport tty;
  LibSerialPortTransport lsp;
  CHECK(tty.open(settings) == Result::io_error);
  CHECK(lsp.open(settings) == Result::io_error);
  settings.baud = 12345;
  CHECK(tty.open(settings) == Result::invalid_argument);

  Pty pty;
  REQUIRE(settings.set_path(pty.slave) == Result::ok);
  settings.baud = 115200;
  // libserialport 0.1.1 refuses pseudo-terminals (no /sys/class/tty entry; TIOCMGET fails). If a
  // later version takes them, it must carry bytes.
  const Result lr = lsp.open(settings);
  CHECK((lr == Result::io_error || lr == Result::ok));
  if (lr == Result::ok) {
    const Bytes ping{'S'};
    CHECK(lsp.write(ping) == Result::ok);
    lsp.close();
  }
  CHECK_FALSE(lsp.is_open());

  REQUIRE(tty.open(settings) == Result::ok);
  const Bytes cmd{'c', 0x13, 0x11, '\r', 'S'};  // ^S and ^Q pass: no XON/XOFF
  REQUIRE(tty.write(cmd) == Result::ok);
  std::array<std::uint8_t, 16> buf{};
  pollfd pfd{pty.master, POLLIN, 0};
  REQUIRE(::poll(&pfd, 1, 1000) == 1);
  CHECK(::read(pty.master, buf.data(), buf.size()) == static_cast<ssize_t>(cmd.size()));
  CHECK(std::memcmp(buf.data(), cmd.data(), cmd.size()) == 0);
  const std::uint8_t reply[] = {0x00, 0x0d, 0x0a, 0x13, 0xff};
  REQUIRE(::write(pty.master, reply, sizeof reply) == static_cast<ssize_t>(sizeof reply));
  int n = 0;
  REQUIRE(tty.read(buf, 1.0, &n) == Result::ok);
  CHECK(n == static_cast<int>(sizeof reply));
  CHECK(std::memcmp(buf.data(), reply, sizeof reply) == 0);
  CHECK(tty.read(buf, 0.01, &n) == Result::timeout);
  CHECK(tty.flush_input() == Result::ok);
  ::close(pty.master);  // the cable is pulled
  pty.master = -1;
  CHECK(tty.read(buf, 1.0, &n) == Result::io_error);
  tty.close();
}

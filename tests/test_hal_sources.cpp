// The tracker sources of hal (docs/hal.md): the IS-900 driver's bring-up, watchdog and reconnect
// state machine against a scripted transport on a manual clock (the box answers with
// encoder-built replies), a box already streaming ASCII, wrong units, silence, a pulled cable,
// the raw capture and its replay, the frame replay and fake backends, and the driver over a real
// pseudo-terminal with a device thread.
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
#include <map>
#include <optional>
#include <string>
#if !SPARSECAP_TEST_NO_THREADS
#include <thread>
#endif
#include <vector>

#include "sparsecap/hal/fake_source.h"
#include "sparsecap/hal/frame_replay_source.h"
#include "sparsecap/hal/is900_capture.h"
#include "sparsecap/hal/is900_encoder.h"
#include "sparsecap/hal/is900_source.h"
#include "sparsecap/hal/serial_transport.h"

using namespace sparsecap;
using namespace sparsecap::hal;

namespace {

using Bytes = std::vector<std::uint8_t>;

// ---------------------------------------------------------------------------------------------
// A simulated IS-900: commands in, replies and records out (no I/O, no threads, no clock).
// ---------------------------------------------------------------------------------------------

struct DeviceModel {
  std::vector<char> stations{'1', '4'};  ///< stations that report, in order
  bool binary = true;
  bool centimetres = false;  ///< power-up: inches, so the driver must set the units
  bool continuous = false;
  std::map<char, std::vector<std::uint8_t>> lists;  ///< per station; absent: the saved 2,4,1
  bool short_status = false;
  int ignore_units = 0;  ///< `u`/`U` commands to ignore
  bool answer_list_query = true;
  bool in_flight_after_stop = false;  ///< after `c`, half a record still comes out
  double rate_hz = 100.0;
  double next_frame_s = 0.0;
  double mz_s = 0.0;
  std::uint64_t frame = 0;
  long reboot_after_frames = -1;      ///< after this many frames: reboot into the saved configuration
  std::vector<std::string> commands;  ///< as received, line commands without CR
  std::string line;
  bool in_line = false;
  Bytes out;  ///< to the host

  static Vec3 position(char station, std::uint64_t k) {
    const int slot = is900_station_slot(static_cast<std::uint8_t>(station));
    return Vec3(0.1f * static_cast<float>(slot) + 0.001f * static_cast<float>(k % 500), -0.2f, 1.0f);
  }
  static Quat orientation(char station, std::uint64_t k) {
    const int slot = is900_station_slot(static_cast<std::uint8_t>(station));
    return Quat(
        Eigen::AngleAxisf(0.01f * static_cast<float>(k % 500) + 0.1f * static_cast<float>(slot), Vec3::UnitZ()));
  }
  static bool lost(char station, std::uint64_t k) { return station == '4' && k % 7 == 3; }

  void receive(std::span<const std::uint8_t> bytes, double now) {
    for (const std::uint8_t b : bytes) {
      if (in_line) {
        if (b == '\r' || b == '\n') {
          in_line = false;
          command(line, now);
        } else {
          line.push_back(static_cast<char>(b));
        }
        continue;
      }
      if (b == 'O' || b == 'M' || b == 'l') {
        in_line = true;
        line.assign(1, static_cast<char>(b));
        continue;
      }
      command(std::string(1, static_cast<char>(b)), now);
    }
  }

  void command(const std::string& c, double now) {
    commands.push_back(c);
    if (c == "c") {
      continuous = false;
      if (in_flight_after_stop) {
        Bytes r = record(stations.front(), frame);
        out.insert(out.end(), r.begin(), r.begin() + static_cast<long>(r.size() / 2));
      }
    } else if (c == "C") {
      continuous = true;
      next_frame_s = now + 1.0 / rate_hz;
    } else if (c == "S") {
      Is900StatusValues v;
      v.binary = binary;
      v.centimetres = centimetres;
      v.continuous = continuous;
      std::array<std::uint8_t, 64> buf{};
      int n = 0;
      REQUIRE(encode_is900_status_record(v, short_status ? Is900StatusLength::short_ : Is900StatusLength::full, buf,
                                         &n) == Result::ok);
      out.insert(out.end(), buf.begin(), buf.begin() + n);
    } else if (c == "u" || c == "U") {
      if (ignore_units > 0) {
        --ignore_units;
      } else {
        centimetres = c == "u";
      }
    } else if (c == "f") {
      binary = true;
    } else if (c == "F") {
      binary = false;
    } else if (c == "MZ") {
      mz_s = now;
    } else if (c.size() >= 2 && c[0] == 'O') {
      const char station = c[1];
      if (c.size() == 2) {
        if (!answer_list_query) return;
        const std::vector<std::uint8_t> codes = list_of(station);
        std::array<std::uint8_t, 128> buf{};
        int n = 0;
        REQUIRE(encode_is900_output_list_reply(station, codes, buf, &n) == Result::ok);
        out.insert(out.end(), buf.begin(), buf.begin() + n);
      } else {
        std::vector<std::uint8_t> codes;
        const char* p = c.c_str() + 2;
        while (*p == ',') {
          codes.push_back(static_cast<std::uint8_t>(std::strtol(p + 1, const_cast<char**>(&p), 10)));
        }
        lists[station] = codes;
      }
    }
  }

  std::vector<std::uint8_t> list_of(char station) const {
    const auto it = lists.find(station);
    return it != lists.end() ? it->second : std::vector<std::uint8_t>{2, 4, 1};
  }

  Bytes record(char station, std::uint64_t k) const {
    Is900OutputList list;
    std::vector<int> codes;
    for (const std::uint8_t c : list_of(station)) codes.push_back(c);
    REQUIRE(list.set(codes) == Result::ok);
    Is900Format format;
    format.mode = binary ? Is900Mode::binary : Is900Mode::ascii;
    format.units = centimetres ? Is900Units::centimetres : Is900Units::inches;
    Is900RecordValues v;
    v.station = station;
    v.position_m = position(station, k);
    v.orientation = orientation(station, k);
    v.timestamp = static_cast<float>(static_cast<double>(k) * 10.0);
    v.tracking_status = lost(station, k) ? 0 : 200;
    std::array<std::uint8_t, 256> buf{};
    int n = 0;
    REQUIRE(encode_is900_data_record(v, list, format, buf, &n) == Result::ok);
    return Bytes(buf.begin(), buf.begin() + n);
  }

  bool due(double now) const { return continuous && now >= next_frame_s; }

  /// One update: a record of every reporting station (or the reboot).
  void produce(double now) {
    if (reboot_after_frames >= 0 && frame == static_cast<std::uint64_t>(reboot_after_frames)) {
      reboot_after_frames = -1;
      continuous = false;
      binary = false;
      centimetres = false;
      lists.clear();
      return;
    }
    for (const char s : stations) {
      const Bytes r = record(s, frame);
      out.insert(out.end(), r.begin(), r.end());
    }
    ++frame;
    next_frame_s = now + 1.0 / rate_hz;
  }
};

// ---------------------------------------------------------------------------------------------
// The scripted transport: the model on a manual clock.
// ---------------------------------------------------------------------------------------------

struct ScriptedTransport final : SerialTransport {
  DeviceModel& dev;
  ManualClock& clock;
  bool plugged = true;
  bool opened = false;
  int chunk = 48;  ///< bytes per read, so records split across reads
  std::vector<double> open_times;
  std::vector<std::string> writes;
  std::string written;

  ScriptedTransport(DeviceModel& d, ManualClock& c) : dev(d), clock(c) {}

  Result open(const SerialSettings&) override {
    open_times.push_back(clock.now_s());
    if (!plugged) return Result::io_error;
    opened = true;
    return Result::ok;
  }
  void close() override { opened = false; }
  bool is_open() const override { return opened; }
  Result read(std::span<std::uint8_t> out, double timeout_s, int* out_count) override {
    *out_count = 0;
    if (!opened || !plugged) return Result::io_error;
    if (dev.out.empty()) {
      if (dev.continuous && dev.next_frame_s <= clock.now_s() + timeout_s) {
        clock.sleep_until(dev.next_frame_s);
        dev.produce(clock.now_s());
      }
      if (dev.out.empty()) {
        clock.advance(timeout_s);
        return Result::timeout;
      }
    }
    const std::size_t n = std::min({dev.out.size(), out.size(), static_cast<std::size_t>(chunk)});
    std::copy_n(dev.out.begin(), n, out.begin());
    dev.out.erase(dev.out.begin(), dev.out.begin() + static_cast<long>(n));
    *out_count = static_cast<int>(n);
    return Result::ok;
  }
  Result write(std::span<const std::uint8_t> bytes) override {
    if (!opened || !plugged) return Result::io_error;
    writes.emplace_back(bytes.begin(), bytes.end());
    written.append(bytes.begin(), bytes.end());
    dev.receive(bytes, clock.now_s());
    return Result::ok;
  }
  Result flush_input() override {
    if (!opened || !plugged) return Result::io_error;
    dev.out.clear();
    return Result::ok;
  }
};

Is900SerialSourceConfig driver_config(std::initializer_list<char> stations = {'1', '4'}) {
  Is900SerialSourceConfig c;
  REQUIRE(c.serial.set_path("/dev/ttyS0") == Result::ok);
  const std::vector<char> ids(stations);
  REQUIRE(c.link.stations.set(ids) == Result::ok);
  return c;
}

const std::string kBringup = "cSuSO1,2,11,21,40,1\rO1\rO4,2,11,21,40,1\rO4\rfMT\rMZ\rC";

/// The frame carries the values the model sent for one update k (found from sensor 0).
void check_frame_values(const SourceFrame& f, const std::vector<char>& stations) {
  const float x0 = f.frame.samples[0].position.x() -
                   0.1f * static_cast<float>(is900_station_slot(static_cast<std::uint8_t>(stations[0])));
  const auto k = static_cast<std::uint64_t>(std::lround(x0 / 0.001f));
  for (std::size_t s = 0; s < stations.size(); ++s) {
    const TrackerSample& sample = f.frame.samples[s];
    CHECK(f.updated[s]);
    CHECK((sample.position - DeviceModel::position(stations[s], k)).norm() < 1e-5f);
    CHECK(std::fabs(std::fabs(sample.orientation.dot(DeviceModel::orientation(stations[s], k))) - 1.0f) < 1e-5f);
    CHECK(sample.tracked == !DeviceModel::lost(stations[s], k));
  }
  CHECK(f.has_device_time);
  CHECK(f.device_time_s == doctest::Approx(static_cast<double>(k) * 0.01).epsilon(1e-6));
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

/// A driver on a scripted box on a manual clock: r.dev tweaks go before r.start().
struct Rig {
  ManualClock clock;
  DeviceModel dev;
  ScriptedTransport link{dev, clock};
  Is900SerialSourceConfig config = driver_config();
  std::optional<Is900SerialSource> source;

  explicit Rig(double t0 = 0.0) : clock(t0) {}
  Is900SerialSource& start(SerialTransport* transport = nullptr) {
    source.emplace(config, transport != nullptr ? *transport : link, clock);
    REQUIRE(source->open() == Result::ok);
    REQUIRE(source->start() == Result::ok);
    return *source;
  }
  std::vector<SourceFrame> frames(int n, double max_s) { return read_frames(*source, clock, n, max_s); }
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
// IS-900 driver against the scripted transport
// ---------------------------------------------------------------------------------------------

TEST_CASE("IS-900 bring-up sends the commands in order and streams frames") {
  for (const bool short_status : {false, true}) {
    CAPTURE(short_status);
    Rig r(100.0);
    r.dev.short_status = short_status;
    Is900SerialSource& src = r.start();
    CHECK(src.state() == SourceState::disconnected);

    const std::vector<SourceFrame> frames = r.frames(50, 10.0);
    REQUIRE(frames.size() == 50);
    CHECK(src.state() == SourceState::streaming);
    CHECK(r.link.written == kBringup);
    const std::vector<std::string> expected{
        "c", "S", "u", "S", "O1,2,11,21,40,1\r", "O1\r", "O4,2,11,21,40,1\r", "O4\r", "f", "MT\r", "MZ\r", "C"};
    CHECK(r.link.writes == expected);
    CHECK(r.dev.centimetres);
    CHECK(r.dev.binary);
    // Host times on the manual clock: the stop settle (0.25 s) precedes the first status.
    CHECK(frames.front().frame.time_s > 100.25);
    for (std::size_t i = 0; i < frames.size(); ++i) {
      check_frame_values(frames[i], {'1', '4'});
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
  for (int i = 0; i < 3; ++i) r.dev.produce(r.clock.now_s());
  SourceFrame f;
  REQUIRE(src.read_frame(0.0, &f) == Result::ok);
  CHECK(src.stats().frames_superseded == 2);
  check_frame_values(f, {'1', '4'});
  CHECK(f.sequence == 3);
}

TEST_CASE("IS-900 driver tolerates a box without output-list replies") {
  Rig r;
  r.dev.answer_list_query = false;
  Is900SerialSource& src = r.start();
  REQUIRE(r.frames(10, 5.0).size() == 10);
  CHECK(r.link.written == kBringup);
  CHECK(src.stats().output_lists_unverified == 2);
}

TEST_CASE("IS-900 driver stops a box already streaming ASCII") {
  Rig r;
  r.dev.binary = false;
  r.dev.continuous = true;
  r.dev.in_flight_after_stop = true;
  r.dev.lists['1'] = {2, 11, 21, 40, 1};
  r.dev.lists['4'] = {2, 11, 21, 40, 1};
  // The port opens in the middle of a record.
  const Bytes partial = r.dev.record('4', 0);
  r.dev.out.assign(partial.begin() + 9, partial.end());
  Is900SerialSource& src = r.start();
  const std::vector<SourceFrame> frames = r.frames(20, 5.0);
  REQUIRE(frames.size() == 20);
  CHECK(r.link.written == kBringup);
  CHECK(r.dev.binary);
  CHECK(src.stats().bytes_discarded > 0);  // the tail and the in-flight half record, drained
  for (const SourceFrame& f : frames) check_frame_values(f, {'1', '4'});
}

TEST_CASE("IS-900 driver notices wrong units through the status record") {
  SUBCASE("the box ignores the first u: retried") {
    Rig r;
    r.dev.ignore_units = 1;
    Is900SerialSource& src = r.start();
    REQUIRE(r.frames(5, 5.0).size() == 5);
    CHECK(r.link.written == "cSuSuSO1,2,11,21,40,1\rO1\rO4,2,11,21,40,1\rO4\rfMT\rMZ\rC");
    CHECK(src.stats().units_mismatches == 1);
    CHECK(src.stats().bringup_failures == 0);
  }
  SUBCASE("the box never takes the units: reported, retried after backoff") {
    Rig r;
    r.dev.ignore_units = 1000000;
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
    // The box is fixed: the driver recovers on its own.
    r.dev.ignore_units = 0;
    REQUIRE(r.frames(5, 20.0).size() == 5);
    CHECK(src.state() == SourceState::streaming);
    CHECK(src.stats().reconnects == 1);
  }
}

TEST_CASE("IS-900 driver abandons bring-up without status and reopens") {
  Rig r;
  // A box that says nothing (rebooting): S is never answered.
  struct Mute final : SerialTransport {
    ScriptedTransport& inner;
    bool mute = true;
    explicit Mute(ScriptedTransport& i) : inner(i) {}
    Result open(const SerialSettings& s) override { return inner.open(s); }
    void close() override { inner.close(); }
    bool is_open() const override { return inner.is_open(); }
    Result read(std::span<std::uint8_t> out, double t, int* n) override {
      if (mute) inner.dev.out.clear();
      return inner.read(out, t, n);
    }
    Result write(std::span<const std::uint8_t> b) override { return inner.write(b); }
    Result flush_input() override { return inner.flush_input(); }
  } mute(r.link);
  Is900SerialSource& src = r.start(&mute);
  CHECK(r.frames(1, 4.0).empty());
  CHECK(r.link.written.rfind("cSSS", 0) == 0);  // three status attempts, one second apart
  CHECK(src.stats().bringup_failures >= 1);
  CHECK(std::string(src.last_error()).find("status") != std::string::npos);
  mute.mute = false;
  REQUIRE(r.frames(3, 20.0).size() == 3);
  r.source.reset();  // the source closes its transport: before `mute` (declared after r) goes
}

TEST_CASE("IS-900 watchdog: silence for 2 s means a full reconfiguration") {
  Rig r;
  r.dev.reboot_after_frames = 30;  // then back in its saved configuration: ASCII, inches, polled
  Is900SerialSource& src = r.start();
  const std::vector<SourceFrame> before = r.frames(30, 5.0);
  REQUIRE(before.size() == 30);
  const double last = before.back().frame.time_s;
  std::vector<SourceFrame> after = r.frames(10, 10.0);
  REQUIRE(after.size() == 10);
  CHECK(src.stats().watchdog_resets == 1);
  CHECK(src.stats().bringups == 2);
  CHECK(r.link.written == kBringup + kBringup);  // the whole configuration again
  CHECK(after.front().frame.time_s - last > 2.0);
  CHECK(after.front().frame.time_s - last < 3.0);
  CHECK(r.link.open_times.size() == 1);  // the port stayed open
  for (const SourceFrame& f : after) check_frame_values(f, {'1', '4'});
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
  for (const SourceFrame& f : frames) check_frame_values(f, {'1', '4'});
}

TEST_CASE("A missing station makes incomplete frames with held, untracked samples") {
  Rig r;
  Is900SerialSource& src = r.start();
  const std::vector<SourceFrame> good = r.frames(5, 5.0);
  REQUIRE(good.size() == 5);
  r.dev.stations = {'1'};  // station 4 stops reporting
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
    r.dev.binary = false;  // already streaming ASCII, then a reboot: drains, resets, two bring-ups
    r.dev.continuous = true;
    r.dev.in_flight_after_stop = true;
    r.dev.reboot_after_frames = 25;
    RawCaptureWriter writer;
    REQUIRE(writer.open(path.c_str()) == Result::ok);
    r.config.capture = &writer;
    Is900SerialSource& src = r.start();
    live = r.frames(40, 20.0);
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
    // Non-blocking, so a device thread never hangs on a full buffer when the host stops reading.
    REQUIRE(::fcntl(master, F_SETFL, ::fcntl(master, F_GETFL) | O_NONBLOCK) == 0);
  }
  ~Pty() {
    if (master >= 0) ::close(master);
  }
};

/// The device side of a pty: reads commands from the master, sends replies and due records.
void service_pty_device(int master, DeviceModel& dev, const Clock& clock) {
  std::array<std::uint8_t, 256> buf{};
  ssize_t n = 0;
  while ((n = ::read(master, buf.data(), buf.size())) > 0) {
    dev.receive(std::span<const std::uint8_t>(buf.data(), static_cast<std::size_t>(n)), clock.now_s());
  }
  if (dev.due(clock.now_s())) dev.produce(clock.now_s());
  std::size_t done = 0;
  while (done < dev.out.size()) {
    const ssize_t w = ::write(master, dev.out.data() + done, dev.out.size() - done);
    if (w <= 0) break;  // full: the rest is lost, as on a saturated link
    done += static_cast<std::size_t>(w);
  }
  dev.out.clear();
}

/// The termios transport with the device serviced around every call: the pty test in one thread,
/// for emulators that cannot run threads (qemu-user under CMAKE_CROSSCOMPILING_EMULATOR).
struct PumpedTty final : SerialTransport {
  PosixTtyTransport tty;
  int master;
  DeviceModel& dev;
  const Clock& clock;
  PumpedTty(int m, DeviceModel& d, const Clock& c) : master(m), dev(d), clock(c) {}
  Result open(const SerialSettings& s) override { return tty.open(s); }
  void close() override { tty.close(); }
  bool is_open() const override { return tty.is_open(); }
  Result read(std::span<std::uint8_t> out, double timeout_s, int* n) override {
    service_pty_device(master, dev, clock);
    return tty.read(out, std::min(timeout_s, 0.002), n);
  }
  Result write(std::span<const std::uint8_t> b) override {
    const Result r = tty.write(b);
    service_pty_device(master, dev, clock);
    return r;
  }
  Result flush_input() override { return tty.flush_input(); }
};

}  // namespace

TEST_CASE("IS-900 driver over a real pseudo-terminal with a device thread") {
  Pty pty;
  SteadyClock clock;
  Is900SerialSourceConfig config = driver_config();
  REQUIRE(config.serial.set_path(pty.slave) == Result::ok);
  config.stop_settle_s = 0.05;
  std::vector<SourceFrame> frames;
  SourceStats stats;
#if SPARSECAP_TEST_NO_THREADS
  MESSAGE("cross build: the pty device is serviced from the driver's thread");
  DeviceModel dev;
  PumpedTty tty(pty.master, dev, clock);
  Is900SerialSource src(config, tty, clock);
  REQUIRE(src.open() == Result::ok);
  REQUIRE(src.start() == Result::ok);
  frames = read_frames(src, clock, 30, 20.0);
  stats = src.stats();
#else
  std::atomic<bool> stop{false};
  std::thread device([&] {
    DeviceModel dev;
    while (!stop.load()) {
      pollfd pfd{pty.master, POLLIN, 0};
      (void)::poll(&pfd, 1, 2);
      service_pty_device(pty.master, dev, clock);
    }
  });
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
  for (const SourceFrame& f : frames) check_frame_values(f, {'1', '4'});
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

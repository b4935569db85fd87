// The streaming path of the capture daemon allocates nothing once started: the IS-900 parser
// fed a binary stream, the serial driver's read loop (bring-up first, then 3000 frames), the
// VMC bundle send, the plausibility check of each frame set and the BVH frame write, and the
// control port read while calibration requests and garbage arrive. Single-threaded; every heap
// allocation of the process is counted (counting_allocator.h).
#include <doctest/doctest.h>

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "counting_allocator.h"
#include "socket_test_support.h"
#include "sparsecap/core/sample_gate.h"
#include "sparsecap/hal/is900_encoder.h"
#include "sparsecap/hal/is900_protocol.h"
#include "sparsecap/hal/is900_source.h"
#include "sparsecap/live/bvh_recorder.h"
#include "sparsecap/live/control_input.h"
#include "sparsecap/live/vmc_sender.h"

using namespace sparsecap;
using namespace sparsecap::hal;

namespace {

constexpr int kStations = 5;
constexpr int kCycles = 64;  ///< update cycles encoded once, replayed in a loop

/// A box for the driver that needs no heap once built: it answers `S` with a status record
/// (centimetres once `u` was sent) and, after `C`, streams kCycles pre-encoded cycles in a loop
/// at 60 Hz on the manual clock. Line commands (O..., M...) are accepted and ignored.
struct StreamingBox final : SerialTransport {
  ManualClock& clock;
  std::vector<std::uint8_t> stream;       ///< kCycles cycles of kStations records
  std::vector<std::size_t> cycle_starts;  ///< offsets of each cycle in stream
  std::array<std::uint8_t, 64> reply{};
  int reply_size = 0, reply_at = 0;
  bool centimetres = false, continuous = false, in_line = false;
  int cycle = 0;
  std::size_t at = 0, cycle_end = 0;
  double next_cycle_s = 0.0;

  explicit StreamingBox(ManualClock& c) : clock(c) {
    Is900OutputList list = Is900OutputList::recommended();
    Is900Format format;
    format.mode = Is900Mode::binary;
    format.units = Is900Units::centimetres;
    for (int k = 0; k < kCycles; ++k) {
      cycle_starts.push_back(stream.size());
      for (int s = 0; s < kStations; ++s) {
        Is900RecordValues v;
        v.station = is900_station_id(s);
        v.position_m = Vec3(0.1f * s, 0.001f * k, -1.0f);
        v.orientation = Quat(Eigen::AngleAxisf(0.01f * k, Vec3::UnitZ()));
        v.timestamp = static_cast<float>(k);
        v.tracking_status = 255;
        std::array<std::uint8_t, 128> buf{};
        int n = 0;
        REQUIRE(encode_is900_data_record(v, list, format, buf, &n) == Result::ok);
        stream.insert(stream.end(), buf.begin(), buf.begin() + n);
      }
    }
    cycle_starts.push_back(stream.size());
  }

  Result open(const SerialSettings&) override { return Result::ok; }
  void close() override {}
  bool is_open() const override { return true; }
  Result flush_input() override {
    reply_size = reply_at = 0;
    return Result::ok;
  }
  Result write(std::span<const std::uint8_t> bytes) override {
    for (const std::uint8_t b : bytes) {
      if (in_line) {
        in_line = b != '\r';
      } else if (b == 'O' || b == 'M' || b == 'l') {
        in_line = true;
      } else if (b == 'u') {
        centimetres = true;
      } else if (b == 'c') {
        continuous = false;
      } else if (b == 'C') {
        continuous = true;
        next_cycle_s = clock.now_s();
      } else if (b == 'S') {
        Is900StatusValues v;
        v.centimetres = centimetres;
        v.continuous = continuous;
        REQUIRE(encode_is900_status_record(v, Is900StatusLength::full, reply, &reply_size) == Result::ok);
        reply_at = 0;
      }
    }
    return Result::ok;
  }
  Result read(std::span<std::uint8_t> out, double timeout_s, int* out_count) override {
    *out_count = 0;
    if (reply_at < reply_size) {
      const int n = std::min(reply_size - reply_at, static_cast<int>(out.size()));
      std::copy_n(reply.begin() + reply_at, n, out.begin());
      reply_at += n;
      *out_count = n;
      return Result::ok;
    }
    if (continuous && at == cycle_end && next_cycle_s <= clock.now_s() + timeout_s) {
      clock.sleep_until(next_cycle_s);
      next_cycle_s += 1.0 / 60.0;
      at = cycle_starts[static_cast<std::size_t>(cycle)];
      cycle_end = cycle_starts[static_cast<std::size_t>(cycle) + 1];
      cycle = (cycle + 1) % kCycles;
    }
    if (at == cycle_end) {
      clock.advance(timeout_s);
      return Result::timeout;
    }
    const std::size_t n = std::min({cycle_end - at, out.size(), std::size_t{37}});  // records split across reads
    std::copy_n(stream.begin() + static_cast<long>(at), n, out.begin());
    at += n;
    *out_count = static_cast<int>(n);
    return Result::ok;
  }
};

struct NullSink final : Is900EventSink {
  long data = 0;
  void on_data(const Is900DataEvent&) override { ++data; }
};

/// A small cmu-daz-named skeleton: hip, abdomen, chest, the left leg (lButtock folds into the hip).
Skeleton daz_skeleton() {
  Skeleton s;
  REQUIRE(s.add_joint("hip", -1, Vec3(0, 1, 0)) == Result::ok);
  REQUIRE(s.add_joint("abdomen", 0, Vec3(0, 0.2f, 0)) == Result::ok);
  REQUIRE(s.add_joint("chest", 1, Vec3(0, 0.12f, 0)) == Result::ok);
  REQUIRE(s.add_joint("lButtock", 0, Vec3(0.1f, 0, 0)) == Result::ok);
  REQUIRE(s.add_joint("lThigh", 3, Vec3(0, -0.05f, 0)) == Result::ok);
  REQUIRE(s.add_joint("lShin", 4, Vec3(0, -0.45f, 0)) == Result::ok);
  return s;
}

}  // namespace

TEST_CASE("the IS-900 parser allocates nothing while streaming") {
  ManualClock clock;
  StreamingBox box(clock);
  Is900Config config;
  config.format.mode = Is900Mode::binary;
  config.format.units = Is900Units::centimetres;
  for (int i = 0; i < kStations; ++i)
    REQUIRE(config.add_station(is900_station_id(i), Is900OutputList::recommended(), i) == Result::ok);
  Is900Parser parser;
  REQUIRE(parser.configure(config) == Result::ok);
  NullSink sink;
  test::start_counting_allocations();
  for (int pass = 0; pass < 50; ++pass) {
    for (std::size_t i = 0; i < box.stream.size(); i += 29) {
      parser.feed({box.stream.data() + i, std::min<std::size_t>(29, box.stream.size() - i)}, sink);
    }
  }
  const long allocations = test::stop_counting_allocations();
  CHECK(sink.data == 50L * kCycles * kStations);
  CHECK(allocations == 0);
}

TEST_CASE("the serial driver's read loop allocates nothing while streaming") {
  ManualClock clock;
  StreamingBox box(clock);
  Is900SerialSourceConfig config;
  REQUIRE(config.serial.set_path("/dev/ttyS0") == Result::ok);
  const std::array<char, kStations> stations{'1', '2', '3', '4', '5'};
  REQUIRE(config.link.stations.set(stations) == Result::ok);
  config.verify_output_lists = false;
  Is900SerialSource source(config, box, clock);
  REQUIRE(source.open() == Result::ok);
  REQUIRE(source.start() == Result::ok);
  SourceFrame frame;
  for (int i = 0; i < 200 && source.state() != SourceState::streaming; ++i) (void)source.read_frame(0.05, &frame);
  REQUIRE(source.state() == SourceState::streaming);
  int frames = 0;
  test::start_counting_allocations();
  for (int i = 0; i < 3000; ++i) {
    if (source.read_frame(0.1, &frame) == Result::ok) ++frames;
  }
  const long allocations = test::stop_counting_allocations();
  CHECK(frames == 3000);
  CHECK(source.state() == SourceState::streaming);
  CHECK(source.stats().rejected == 0);
  CHECK(allocations == 0);
}

TEST_CASE("the VMC send and the BVH frame write allocate nothing") {
  const Skeleton skeleton = daz_skeleton();
  live::VmcSender vmc;
  REQUIRE(vmc.init(skeleton, Pose::rest(skeleton), {}, "127.0.0.1", 39539 + (::getpid() % 1000) + 1) == "");
  CHECK(vmc.bone_count() == 5);  // hip, abdomen, chest, lThigh, lShin; lButtock folds in
  const std::string path =
      (std::filesystem::temp_directory_path() / ("sparsecap_live_alloc_" + std::to_string(::getpid()) + ".bvh"))
          .string();
  live::BvhRecorder recorder;
  REQUIRE(recorder.open(path, skeleton, 1.0 / 60.0, 0.5, live::BvhRecorder::SyncMode::in_frame_loop) == "");
  Pose pose = Pose::rest(skeleton);
  int sent = 0;
  SampleGate gate;  // the daemon checks each frame set's samples first
  TrackerFrame frame;
  frame.sensor_count = 5;
  test::start_counting_allocations();
  for (int i = 0; i < 600; ++i) {
    frame.time_s = i / 60.0;
    for (int k = 0; k < 5; ++k) {
      frame.samples[static_cast<std::size_t>(k)].position =
          Vec3(0.01f * static_cast<float>(i), 1, k == 2 && i == 300 ? 3.4e38f : 0);
      frame.samples[static_cast<std::size_t>(k)].tracked = true;
    }
    (void)gate.apply(&frame);
    pose.local_rotations[4] = Quat(Eigen::AngleAxisf(0.01f * i, Vec3::UnitX()));
    if (vmc.send(i / 60.0, live::VmcCalibrationState::calibrated, true, &pose) == Result::ok) ++sent;
    if (recorder.write_frame(pose, i / 60.0) != Result::ok) break;
  }
  const long allocations = test::stop_counting_allocations();
  recorder.close();
  std::filesystem::remove(path);
  CHECK(sent == 600);
  CHECK(recorder.frames_written() == 600);
  CHECK(recorder.syncs() >= 10);
  CHECK(gate.rejected() == 1);
  CHECK(allocations == 0);
  // The counter itself works.
  test::start_counting_allocations();
  {
    std::vector<int> v(100, 1);
    CHECK(v.size() == 100);
  }
  CHECK(test::stop_counting_allocations() > 0);
  MESSAGE("heap allocations counted through " << std::string(test::allocation_counting_method()));
}

TEST_CASE("the control port allocates nothing while requests and garbage arrive") {
  live::ControlPort port;
  REQUIRE(port.open("127.0.0.1", 0) == "");
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  REQUIRE(fd >= 0);
  const sockaddr_in to = test::loopback_address(port.port());
  // /VMC/Ext/Set/Calib/Exec ,i 0 in a bundle, and bytes that are not OSC.
  static constexpr char kExec[] = "#bundle\0\0\0\0\0\0\0\0\1\0\0\0\x20/VMC/Ext/Set/Calib/Exec\0,i\0\0\0\0\0\0";
  static constexpr char kGarbage[] = "\xff\xfe not OSC at all";
  live::TerminalKeys keys;  // not a terminal here: poll() reads nothing
  int requests = 0;
  test::start_counting_allocations();
  for (int round = 0; round < 200; ++round) {
    (void)::sendto(fd, kExec, sizeof kExec - 1, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
    (void)::sendto(fd, kGarbage, sizeof kGarbage - 1, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
    requests += port.poll() + keys.poll();
  }
  for (int i = 0; i < 20; ++i) requests += port.poll();
  const long allocations = test::stop_counting_allocations();
  ::close(fd);
  CHECK(requests == 200);
  CHECK(port.counters().exec == 200);
  CHECK(port.counters().garbage == 200);
  CHECK(allocations == 0);
}

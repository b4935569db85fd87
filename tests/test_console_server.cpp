// The console's real-time side (platform/console): the frame loop's publication allocates
// nothing and keeps its 120 Hz pace while the server serves several event-stream clients, one
// that polls /api/state, and one that never reads (a stalled socket, dropped after the write
// timeout); the snapshot triple buffer hands over whole snapshots; the helpers of the security
// rules (token comparison, take names, addresses).
#include <doctest/doctest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "calibration_test_support.h"
#include "counting_allocator.h"
#include "socket_test_support.h"
#include "sparsecap/console/console_server.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/live/capture_daemon.h"
#include "sparsecap/sim/sensor_simulator.h"

using namespace sparsecap;
using Clock = std::chrono::steady_clock;

namespace {

using test::connect_to;

void send_text(int fd, const std::string& text) {
  REQUIRE(::send(fd, text.data(), text.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(text.size()));
}

}  // namespace

TEST_CASE("the snapshot buffer hands whole snapshots from one writer to many readers") {
  console::SnapshotBuffer buffer;
  std::atomic<bool> stop{false};
  std::atomic<long> torn{0}, reads{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 3; ++r) {
    readers.emplace_back([&] {
      console::ConsoleSnapshot s;
      std::uint64_t last = 0;
      while (!stop.load()) {
        buffer.read(&s);
        ++reads;
        // Every field the writer sets carries the same number: a mix of two publications shows.
        if (s.received != s.sequence || s.reconstructed != s.sequence || s.time_s != static_cast<double>(s.sequence))
          ++torn;
        if (s.sequence < last) ++torn;  // never an older one after a newer
        last = s.sequence;
      }
    });
  }
  // The readers are reading before the writer starts, so the two overlap even on a loaded
  // machine where a thread may wait for its first slice until the writer is done.
  while (reads.load() < 3) std::this_thread::yield();
  for (std::uint64_t i = 1; i <= 200000; ++i) {
    console::ConsoleSnapshot& s = buffer.back();
    s.sequence = s.received = s.reconstructed = i;
    s.time_s = static_cast<double>(i);
    buffer.publish();
  }
  stop = true;
  for (std::thread& t : readers) t.join();
  CHECK(reads.load() > 0);
  CHECK(torn.load() == 0);
}

TEST_CASE("the security helpers: token comparison, take names, addresses") {
  CHECK(console::constant_time_equal("0123456789abcdef", "0123456789abcdef"));
  CHECK_FALSE(console::constant_time_equal("0123456789abcdef", "0123456789abcdeg"));
  CHECK_FALSE(console::constant_time_equal("0123456789abcdef", "0123456789abcde"));
  CHECK_FALSE(console::constant_time_equal("", "x"));
  CHECK(console::is_take_name("take-001.bvh"));
  CHECK(console::is_take_name("show_2.take-002.bvh"));
  for (const char* bad : {"../take.bvh", "..bvh", ".hidden.bvh", "/etc/passwd", "a/b.bvh", "take.txt", "a..b.bvh",
                          "take%2f.bvh", "", ".bvh"}) {
    CHECK_MESSAGE(!console::is_take_name(bad), bad);
  }
  std::string host;
  int port = 0;
  CHECK(console::parse_http_address("8080", &host, &port));
  CHECK((host == "127.0.0.1" && port == 8080));
  CHECK(console::parse_http_address("0.0.0.0:9000", &host, &port));
  CHECK((host == "0.0.0.0" && port == 9000));
  CHECK(console::parse_http_address("[::1]:9000", &host, &port));
  CHECK(host == "::1");
  for (const char* bad : {"", ":80", "host:", "host:99999", "host:8x", "-1"})
    CHECK_MESSAGE(!console::parse_http_address(bad, &host, &port), bad);
  CHECK(console::is_loopback_host("127.0.0.1"));
  CHECK(console::is_loopback_host("127.1.2.3"));
  CHECK(console::is_loopback_host("localhost"));
  CHECK_FALSE(console::is_loopback_host("0.0.0.0"));
  CHECK_FALSE(console::is_loopback_host("192.0.2.1"));
  console::ConsolePublisher publisher;
  console::ConsoleServer server;
  console::ConsoleServerOptions off_loopback;
  off_loopback.host = "0.0.0.0";
  CHECK(server.start(off_loopback, &publisher).find("needs a token") != std::string::npos);
}

TEST_CASE("the frame loop publishes allocation-free at 120 Hz while clients read, poll and stall") {
  // A humanoid, a detector and a live calibration, as the daemon holds them.
  Skeleton skeleton;
  SensorSet set;
  test::make_humanoid(skeleton, set);
  Pose tpose = Pose::rest(skeleton);
  std::vector<Pose> motion(240, tpose);
  for (std::size_t f = 0; f < motion.size(); ++f)
    motion[f].local_translations[0] += Vec3(0.0f, 0.0f, 0.005f * static_cast<float>(f));
  sim::SimulationOptions so;
  so.seed = 3;
  so.tpose_hold_s = 1.5;
  const sim::Simulation simulation = sim::simulate(skeleton, &tpose, motion, 120.0, set, so);
  const std::vector<TrackerFrame> frames = sim::to_tracker_frames(simulation.recording, set);
  REQUIRE(frames.size() > 100);
  auto detector = std::make_unique<TPoseDetector>();
  REQUIRE(detector->init(&skeleton, &tpose, &set, {}) == Result::ok);
  live::LiveCalibration cal;
  cal.init(detector.get(), &set, 0.5);

  console::ConsolePublisher publisher;
  console::ConsoleServer server;
  console::ConsoleServerOptions options;
  options.write_timeout_s = 1;
  REQUIRE(server.start(options, &publisher) == "");
  const int port = server.port();

  // Clients: three event streams read on, one polls the state, one never reads.
  std::atomic<bool> stop{false};
  std::atomic<long> event_bytes[3] = {0, 0, 0};
  std::atomic<long> polls{0};
  std::vector<std::thread> clients;
  for (int i = 0; i < 3; ++i) {
    clients.emplace_back([&, i] {
      const int fd = connect_to(port);
      send_text(fd, "GET /api/events HTTP/1.1\r\nHost: x\r\n\r\n");
      char buffer[8192];
      while (!stop.load()) {
        pollfd p{fd, POLLIN, 0};
        if (::poll(&p, 1, 50) <= 0) continue;
        const ssize_t n = ::recv(fd, buffer, sizeof(buffer), 0);
        if (n <= 0) break;
        event_bytes[i] += n;
      }
      ::close(fd);
    });
  }
  clients.emplace_back([&] {
    while (!stop.load()) {
      const int fd = connect_to(port);
      send_text(fd, "GET /api/state HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
      if (test::read_until_closed(fd, 1.0).find("\"sequence\"") != std::string::npos) ++polls;
      ::close(fd);
    }
  });
  const int stalled = connect_to(port, 4096);
  send_text(stalled, "GET /api/events HTTP/1.1\r\nHost: x\r\n\r\n");
  // It reads nothing for 5.5 s (its socket buffers and the server's 32 KiB fill within 4 s, the
  // write timeout is 1 s), then finds out whether the server dropped it meanwhile.
  bool eof = false;
  long stalled_bytes = 0;
  std::thread stall_check([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(5500));
    stalled_bytes = static_cast<long>(test::read_until_closed(stalled, 1.0, &eof).size());
  });

  // The frame loop: 120 Hz for 6 s, each turn's publication counted and timed.
  hal::SourceFrame frame;
  live::RunCounters counters;
  hal::SourceStats stats;
  Pose pose = tpose;
  const auto period = std::chrono::microseconds(8333);
  const auto start = Clock::now();
  auto next = start;
  double worst_turn_s = 0.0, late_s = 0.0;
  long allocations = 0;
  const int turns = 720;
  for (int i = 0; i < turns; ++i) {
    std::this_thread::sleep_until(next);
    const auto turn_start = Clock::now();
    late_s = std::max(late_s, std::chrono::duration<double>(turn_start - next).count());
    test::start_counting_thread_allocations();
    frame.frame = frames[static_cast<std::size_t>(i) % frames.size()];
    frame.frame.time_s = std::chrono::duration<double>(turn_start - start).count();
    frame.sequence = static_cast<std::uint64_t>(i);
    (void)cal.on_frame(frame.frame);
    ++counters.received;
    live::DaemonView view;
    view.now_s = frame.frame.time_s;
    view.frame = &frame;
    view.pose = cal.active() ? &pose : nullptr;
    view.skeleton = &skeleton;
    view.calibration = &cal;
    view.counters = &counters;
    view.source_stats = &stats;
    view.source_state = hal::SourceState::streaming;
    view.take = {true, cal.active(), "/takes/take-001.bvh", static_cast<std::uint64_t>(i), 0.5};
    publisher.on_loop(view);
    (void)publisher.take_requests();
    allocations += test::stop_counting_thread_allocations();
    worst_turn_s = std::max(worst_turn_s, std::chrono::duration<double>(Clock::now() - turn_start).count());
    next += period;
  }
  const double loop_s = std::chrono::duration<double>(Clock::now() - start).count();
  stall_check.join();
  ::close(stalled);
  stop = true;
  for (std::thread& t : clients) t.join();
  server.stop();

  MESSAGE("frame loop: " << turns << " turns in " << loop_s << " s, worst publication " << 1e3 * worst_turn_s
                         << " ms, latest start " << 1e3 * late_s << " ms; events read " << event_bytes[0].load() << "/"
                         << event_bytes[1].load() << "/" << event_bytes[2].load() << " bytes, " << polls.load()
                         << " polls; the stalled client had " << stalled_bytes << " bytes waiting");
  CHECK(test::count_probe_allocations() == 2);  // the counter works
  CHECK(allocations == 0);
  CHECK(cal.active());        // the calibration ran in the loop too
  CHECK(loop_s < 6.0 + 0.3);  // kept its pace
  // No publication waits on a client: one that did would take the server's 5 s write timeout.
  // (Scheduling noise on a loaded machine under the sanitizers reached 17 ms; the time a
  // publication costs is a benchmark's figure, not this test's.)
  CHECK(worst_turn_s < 0.25);
  for (auto& b : event_bytes) CHECK(b.load() > 20000);  // each reader got a stream of snapshots
  CHECK(polls.load() > 5);
  CHECK(eof);  // the stalled client was dropped
}

TEST_CASE("the fuzz corpus's connections are answered from memory, each with a status line") {
  console::ConsolePublisher publisher;
  console::ConsoleServer server;
  console::ConsoleServerOptions options;
  options.token = "fuzz-token-0123456789";
  options.take_folder = "/nonexistent-sparsecap-takes";
  const std::filesystem::path corpus = std::filesystem::path(SPARSECAP_SOURCE_DIR) / "tests/fuzz/corpus/console";
  int inputs = 0;
  for (const auto& entry : std::filesystem::directory_iterator(corpus)) {
    std::ifstream in(entry.path(), std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string answer = server.serve_bytes(options, &publisher, bytes);
    CHECK_MESSAGE(answer.rfind("HTTP/1.1 ", 0) == 0, entry.path().filename().string());
    ++inputs;
  }
  CHECK(inputs >= 5);
  // What a few of them must get.
  auto status = [&](const std::string& request) {
    return server.serve_bytes(options, &publisher, request).substr(0, 12);
  };
  CHECK(status("GET /takes/..%2f..%2fetc%2fpasswd HTTP/1.1\r\n\r\n") == "HTTP/1.1 404");
  CHECK(status("POST /api/calibrate HTTP/1.1\r\nContent-Length: 0\r\n\r\n") == "HTTP/1.1 401");
  CHECK(
      status(
          "POST /api/calibrate HTTP/1.1\r\nAuthorization: Bearer fuzz-token-0123456789\r\nContent-Length: 0\r\n\r\n") ==
      "HTTP/1.1 200");
  CHECK(publisher.take_requests().calibrate);
  CHECK(status("GARBAGE\r\n\r\n") == "HTTP/1.1 400");
}

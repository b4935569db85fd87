// The IS-900 emulator on a real pseudo-terminal: the loop runs in a thread, the test opens the
// link like a serial port with plain POSIX termios, sends the bring-up of is900.md and decodes
// what arrives in about a second with the hal parser.
#include <doctest/doctest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <string_view>
#include <thread>

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include "is900_emulator_test_support.h"
#include "is900_test_support.h"
#include "sparsecap/hal/is900_source.h"
#include "sparsecap/hal/serial_transport.h"
#include "sparsecap/is900_emulator/pty_link.h"

namespace sparsecap {
namespace {

using Clock = std::chrono::steady_clock;

void write_all(int fd, std::string_view text) {
  while (!text.empty()) {
    const ssize_t n = ::write(fd, text.data(), text.size());
    REQUIRE(n > 0);
    text.remove_prefix(static_cast<std::size_t>(n));
  }
}

/// Reads for seconds, feeding everything to parser (when given).
std::size_t read_for(int fd, double seconds, hal::Is900Parser* parser, test::CollectingSink* sink) {
  std::array<std::uint8_t, 1024> buffer{};
  std::size_t total = 0;
  const Clock::time_point end =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  while (Clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 10) <= 0) continue;
    const ssize_t n = ::read(fd, buffer.data(), buffer.size());
    if (n <= 0) continue;
    total += static_cast<std::size_t>(n);
    if (parser != nullptr) parser->feed({buffer.data(), static_cast<std::size_t>(n)}, *sink);
  }
  return total;
}

}  // namespace

TEST_CASE("a driver on the pty link gets the configured stream at the expected rate") {
  const std::filesystem::path link =
      std::filesystem::temp_directory_path() / ("sparsecap-is900-test-" + std::to_string(::getpid()));
  emu::Is900EmulatorOptions options;
  options.update_rate_hz = 50.0;  // 5 x 38-byte records at 50 Hz: 9500 of the 11520 bytes/s
  options.seed = 5;
  emu::Is900Emulator emulator(test::is900_emulator_playback().frames, options);
  std::atomic<bool> stop{false};
  emu::LoopStats loop_stats;
  {
    emu::PtyLink pty(link);
    REQUIRE(std::filesystem::is_symlink(link));
    std::thread loop([&] { loop_stats = emu::run_emulator_loop(emulator, pty, stop); });

    const int fd = ::open(link.c_str(), O_RDWR | O_NOCTTY);
    REQUIRE(fd >= 0);
    termios tio{};
    REQUIRE(tcgetattr(fd, &tio) == 0);
    cfmakeraw(&tio);
    cfsetispeed(&tio, B115200);
    cfsetospeed(&tio, B115200);
    REQUIRE(tcsetattr(fd, TCSANOW, &tio) == 0);

    // The box streams ASCII at power-up: stop it, wait, flush, check the status record.
    CHECK(read_for(fd, 0.3, nullptr, nullptr) > 1000);
    write_all(fd, "c");
    read_for(fd, 0.2, nullptr, nullptr);
    tcflush(fd, TCIFLUSH);
    hal::Is900Parser parser;
    test::CollectingSink sink;
    write_all(fd, "S");
    read_for(fd, 0.2, &parser, &sink);
    REQUIRE(sink.status.size() == 1);
    CHECK_FALSE(sink.status[0].binary);
    CHECK_FALSE(sink.status[0].continuous);
    CHECK(sink.data.empty());

    write_all(fd, "u");
    for (int i = 1; i <= 5; ++i) write_all(fd, "O" + std::to_string(i) + ",2,11,21,40,1\r\n");
    write_all(fd, "fMT\rMZ\rS");
    read_for(fd, 0.2, &parser, &sink);
    REQUIRE(sink.status.size() == 2);
    CHECK(sink.status[1].binary);
    CHECK(sink.status[1].centimetres);

    parser.reset();
    REQUIRE(parser.configure(test::is900_recommended_config()) == Result::ok);
    sink = {};
    write_all(fd, "C");
    const Clock::time_point start = Clock::now();
    const std::size_t bytes = read_for(fd, 1.2, &parser, &sink);
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    ::close(fd);
    stop = true;
    loop.join();

    MESSAGE("pty: ", bytes, " bytes, ", sink.data.size(), " records in ", seconds, " s; loop wrote ",
            loop_stats.bytes_written, ", dropped ", loop_stats.bytes_dropped);
    const hal::Is900Counters& c = parser.counters();
    CHECK(c.rejected_total() == 0);
    CHECK(c.bytes_skipped == 0);
    const double expected = 5 * 50.0 * seconds;
    CHECK(static_cast<double>(sink.data.size()) == doctest::Approx(expected).epsilon(0.08));
    CHECK(static_cast<double>(bytes) <= 11520.0 * seconds + 38.0 * 5);
    std::array<int, 5> per_station{};
    for (const auto& d : sink.data) {
      CHECK(test::is900_data_event_sane(d.event, parser.config()));
      ++per_station[static_cast<std::size_t>(d.event.sensor_index)];
    }
    for (int n : per_station) CHECK(n >= static_cast<int>(50.0 * seconds * 0.9));
  }
  CHECK_FALSE(std::filesystem::exists(std::filesystem::symlink_status(link)));
}

TEST_CASE("the product's driver with VRPN's output list 2,11,21,0 (no CR LF) on 4 stations: frames, no resync") {
  const std::filesystem::path link =
      std::filesystem::temp_directory_path() / ("sparsecap-is900-vrpn-" + std::to_string(::getpid()));
  emu::Is900EmulatorOptions options;
  options.update_rate_hz = 60.0;
  options.stations = 4;
  emu::Is900Emulator emulator(test::is900_emulator_playback().frames, options);
  std::atomic<bool> stop{false};
  {
    emu::PtyLink pty(link);
    std::thread loop([&] { (void)emu::run_emulator_loop(emulator, pty, stop); });
    hal::Is900SerialSourceConfig config;
    const char stations[] = {'1', '2', '3', '4'};
    REQUIRE(config.link.stations.set(stations) == Result::ok);
    const int codes[] = {2, 11, 21, 0};
    REQUIRE(config.link.output_list.set(codes) == Result::ok);
    REQUIRE(config.serial.set_path(link.string()) == Result::ok);
    hal::PosixTtyTransport transport;
    hal::SteadyClock clock;
    hal::Is900SerialSource source(config, transport, clock);
    REQUIRE(source.open() == Result::ok);
    REQUIRE(source.start() == Result::ok);
    hal::SourceFrame frame;
    int frames = 0, complete = 0;
    const double end = clock.now_s() + 4.0;
    while (clock.now_s() < end) {
      if (source.read_frame(0.1, &frame) != Result::ok) continue;
      ++frames;
      bool all = frame.frame.sensor_count == 4;
      for (int i = 0; i < frame.frame.sensor_count; ++i) all = all && frame.updated[static_cast<std::size_t>(i)];
      complete += all ? 1 : 0;
    }
    const hal::SourceStats stats = source.stats();
    source.close();
    stop = true;
    loop.join();
    MESSAGE("driver, VRPN's list: " << frames << " frames (" << complete << " with all 4 stations), " << stats.records
                                    << " records, resyncs " << stats.resyncs << ", rejected " << stats.rejected);
    CHECK(source.state() == hal::SourceState::closed);
    CHECK(frames > 60);
    CHECK(complete >= frames - 1);
    CHECK(stats.rejected == 0);
    CHECK(stats.output_list_mismatches == 0);
  }
}

}  // namespace sparsecap

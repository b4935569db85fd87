// What asks the daemon to calibrate (control_input.h) and where its takes go (live_calibration.h
// TakeNames): the VMC calibration request parsed from OSC messages and bundles, garbage counted
// and dropped, a real UDP control port, and the take numbering of docs/run.md.
#include <doctest/doctest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "socket_test_support.h"
#include "sparsecap/live/control_input.h"
#include "sparsecap/live/live_calibration.h"
#include "sparsecap/live/run_config.h"

namespace sparsecap {
namespace {

/// An OSC string: the text, NUL, padding to 4 bytes.
void put_string(std::vector<std::uint8_t>* out, const std::string& text) {
  out->insert(out->end(), text.begin(), text.end());
  out->push_back(0);
  while (out->size() % 4 != 0) out->push_back(0);
}
void put_i32(std::vector<std::uint8_t>* out, std::int32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8)
    out->push_back(static_cast<std::uint8_t>((static_cast<std::uint32_t>(v) >> shift) & 0xFF));
}
std::vector<std::uint8_t> message(const std::string& address, const std::string& tags,
                                  const std::vector<std::int32_t>& ints = {}) {
  std::vector<std::uint8_t> m;
  put_string(&m, address);
  put_string(&m, tags);
  for (std::int32_t v : ints) put_i32(&m, v);
  return m;
}
std::vector<std::uint8_t> bundle(const std::vector<std::vector<std::uint8_t>>& elements) {
  std::vector<std::uint8_t> b;
  put_string(&b, "#bundle");
  put_i32(&b, 0);
  put_i32(&b, 1);  // time tag: immediately
  for (const auto& e : elements) {
    put_i32(&b, static_cast<std::int32_t>(e.size()));
    b.insert(b.end(), e.begin(), e.end());
  }
  return b;
}

}  // namespace

TEST_CASE(
    "the VMC calibration request: Ready, then Exec i, alone or in bundles; everything else is ignored or garbage") {
  using live::parse_vmc_control;
  const auto ready = message("/VMC/Ext/Set/Calib/Ready", ",");
  const auto exec = message("/VMC/Ext/Set/Calib/Exec", ",i", {0});
  live::ControlParse p = parse_vmc_control(ready);
  CHECK_FALSE(p.garbage);
  CHECK(p.ready == 1);
  CHECK(p.exec == 0);
  p = parse_vmc_control(exec);
  CHECK(p.exec == 1);
  // A bundle, nested, with another message beside.
  p = parse_vmc_control(bundle({ready, bundle({exec, message("/VMC/Ext/OK", ",i", {1})})}));
  CHECK_FALSE(p.garbage);
  CHECK(p.ready == 1);
  CHECK(p.exec == 1);
  CHECK(p.other == 1);
  // Exec without its int, or with a float, is malformed.
  CHECK(parse_vmc_control(message("/VMC/Ext/Set/Calib/Exec", ",")).garbage);
  CHECK(parse_vmc_control(message("/VMC/Ext/Set/Calib/Exec", ",f", {0})).garbage);
  CHECK(parse_vmc_control(message("/VMC/Ext/Set/Calib/Exec", ",i")).garbage);  // the int is missing
  // Not OSC at all: text, an empty datagram, an unterminated address, a bundle element too long.
  const std::string text = "calibrate please";
  CHECK(parse_vmc_control({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}).garbage);
  CHECK(parse_vmc_control({}).garbage);
  std::vector<std::uint8_t> unterminated(8, 'a');
  unterminated[0] = '/';
  CHECK(parse_vmc_control(unterminated).garbage);
  auto bad = bundle({exec});
  bad[19] = 0x7F;  // the element's size
  CHECK(parse_vmc_control(bad).garbage);
  // Garbage inside a bundle spoils the bundle: its Exec is not used either.
  auto mixed = bundle({exec, std::vector<std::uint8_t>{'x', 'y', 'z', 0}});
  p = parse_vmc_control(mixed);
  CHECK(p.garbage);
  CHECK(p.exec == 0);
  // Deep nesting stops at the limit.
  std::vector<std::uint8_t> deep = exec;
  for (int i = 0; i < 12; ++i) deep = bundle({deep});
  CHECK(parse_vmc_control(deep).garbage);
  // Every truncation of a valid bundle is refused or read without reading past its end.
  const auto full = bundle({ready, exec});
  for (std::size_t n = 0; n < full.size(); ++n) (void)parse_vmc_control({full.data(), n});
}

TEST_CASE("a UDP control port counts requests and garbage, never blocks") {
  live::ControlPort port;
  REQUIRE(port.open("127.0.0.1", 0) == "");
  REQUIRE(port.port() > 0);
  CHECK(port.poll() == 0);  // nothing waiting: returns at once
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  REQUIRE(fd >= 0);
  const sockaddr_in to = test::loopback_address(port.port());
  auto send = [&](const std::vector<std::uint8_t>& bytes) {
    REQUIRE(::sendto(fd, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to) ==
            static_cast<ssize_t>(bytes.size()));
  };
  send(message("/VMC/Ext/Set/Calib/Ready", ","));
  send(message("/VMC/Ext/Set/Calib/Exec", ",i", {0}));
  send(std::vector<std::uint8_t>(7, 0xFF));
  send(std::vector<std::uint8_t>(live::ControlPort::kMaxDatagramBytes + 100, 0));  // too long to read whole
  send(message("/VMC/Ext/Blend/Val", ",i", {3}));
  usleep(20000);
  CHECK(port.poll() == 1);
  CHECK(port.counters().datagrams == 5);
  CHECK(port.counters().ready == 1);
  CHECK(port.counters().exec == 1);
  CHECK(port.counters().garbage == 2);
  CHECK(port.counters().ignored == 1);
  // A flood is read a bounded number per poll.
  for (int i = 0; i < 3 * live::ControlPort::kMaxDatagramsPerPoll; ++i) send(std::vector<std::uint8_t>(4, 'x'));
  usleep(20000);
  (void)port.poll();
  CHECK(port.counters().datagrams == 5 + live::ControlPort::kMaxDatagramsPerPoll);
  ::close(fd);
  // A port in use is an error with the reason.
  live::ControlPort second;
  CHECK(second.open("127.0.0.1", port.port()).find("in use") != std::string::npos);
}

TEST_CASE("take names: NAME.bvh then NAME-002.bvh; a folder gets take-NNN.bvh numbered on after what it holds") {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("sparsecap-takes-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  live::TakeNames names;
  REQUIRE(names.init((dir / "show.bvh").string()) == "");
  CHECK(names.path(1) == (dir / "show.bvh").string());
  CHECK(names.path(2) == (dir / "show-002.bvh").string());
  CHECK(names.path(12) == (dir / "show-012.bvh").string());
  // A folder path ending in '/' is created.
  REQUIRE(names.init(dir.string() + "/takes/") == "");
  CHECK(std::filesystem::is_directory(dir / "takes"));
  CHECK(std::filesystem::path(names.path(1)).filename() == "take-001.bvh");
  CHECK(std::filesystem::path(names.path(3)).filename() == "take-003.bvh");
  // An existing folder with takes in it: numbered on, nothing replaced.
  std::ofstream(dir / "takes" / "take-001.bvh") << "x";
  std::ofstream(dir / "takes" / "take-007.bvh") << "x";
  std::ofstream(dir / "takes" / "take-099.txt") << "x";
  REQUIRE(names.init((dir / "takes").string()) == "");
  CHECK(std::filesystem::path(names.path(1)).filename() == "take-008.bvh");
  CHECK(std::filesystem::path(names.path(2)).filename() == "take-009.bvh");
  std::filesystem::remove_all(dir);
}

TEST_CASE("the show config's [calibration]: countdown and control port, checked") {
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("sparsecap-cal-" + std::to_string(::getpid()) + ".toml");
  auto load = [&](const std::string& text, live::RunConfig* config) {
    std::ofstream(path) << text;
    const std::string e = live::load_run_config(path.string(), config);
    return e.empty() ? e : e.substr(path.string().size());
  };
  live::RunConfig config;
  CHECK(config.calibration_countdown_s == 3.0);
  CHECK(config.control.empty());  // the default port, kDefaultControl
  REQUIRE(load("[calibration]\ncountdown_s = 5.5\ncontrol = \"0.0.0.0:39541\"\n", &config) == "");
  CHECK(config.calibration_countdown_s == 5.5);
  CHECK(config.control == "0.0.0.0:39541");
  config.db = "db";
  config.port = "/dev/ttyUSB0";
  CHECK(live::check_run_config(config) == "");
  config.control = "off";
  CHECK(live::check_run_config(config) == "");
  config.control = "nowhere";
  CHECK(live::check_run_config(config).find("control port") != std::string::npos);
  live::RunConfig other;
  CHECK(load("[calibration]\ncountdown_s = 61\n", &other).rfind(":2: 'countdown_s' must be a number in", 0) == 0);
  CHECK(load("[calibration]\ncontrol = 39540\n", &other) == ":2: 'control' must be a string");
  CHECK(load("[calibration]\nwait = 1\n", &other) == ":2: unknown key 'wait' in [calibration]");
  std::filesystem::remove(path);
}

}  // namespace sparsecap

// The show config of `sparsecap run` (platform/live/run_config.h): a full file read into the
// settings, and every kind of mistake reported with the file and line.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <sys/stat.h>
#include <unistd.h>

#include "sparsecap/live/run_config.h"
#include "sparsecap/platform/calibration_report.h"

using namespace sparsecap;

namespace {

std::string write_config(const std::string& name, const std::string& text) {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("sparsecap_" + std::to_string(::getpid()) + "_" + name + ".toml"))
          .string();
  std::ofstream(path) << text;
  return path;
}

std::string load_error(const std::string& name, const std::string& text) {
  const std::string path = write_config(name, text);
  live::RunConfig config;
  std::string error = live::load_run_config(path, &config);
  std::filesystem::remove(path);
  if (error.rfind(path, 0) == 0) error = error.substr(path.size());  // ":LINE: message"
  return error;
}

}  // namespace

TEST_CASE("a show config sets every field it names and leaves the others") {
  const std::string path = write_config("full", R"(db = "/srv/db.blob"
[tracker]
port = "/dev/ttyUSB1"
baud = 57600
stations = "1,2,3,4,6"
[reconstruction]
method = "blend"
k = 12
ik = false
mark = [90, 1.5, 0, -0.5]
[vmc]
target = "10.0.0.2:39540"
[vmc.bones]
lToe = "LeftToes"
[record]
path = "take.bvh"
sync_s = 0.25
[run]
seconds = 12.5
status = "off"
http = "0.0.0.0:8080"
http_token_file = "/etc/sparsecap/token"
[board]
sched_fifo = 80
cpu = 2
)");
  live::RunConfig c;
  REQUIRE(live::load_run_config(path, &c) == "");
  std::filesystem::remove(path);
  CHECK(c.db == "/srv/db.blob");
  CHECK(c.port == "/dev/ttyUSB1");
  CHECK(c.baud == 57600);
  CHECK(c.stations == "1,2,3,4,6");
  CHECK(c.method == "blend");
  CHECK(c.k == 12);
  CHECK_FALSE(c.ik);
  CHECK(c.temporal_filter);  // not in the file: default kept
  REQUIRE(c.mark.size() == 4);
  CHECK(c.mark[1] == 1.5f);
  CHECK(c.vmc == "10.0.0.2:39540");
  REQUIRE(c.vmc_bones.size() == 1);
  CHECK(c.vmc_bones[0].second == "LeftToes");
  CHECK(c.record == "take.bvh");
  CHECK(c.record_sync_s == 0.25);
  CHECK(c.seconds == 12.5);
  CHECK(c.status == live::StatusMode::never);
  CHECK(c.http == "0.0.0.0:8080");
  CHECK(c.http_token_file == "/etc/sparsecap/token");
  CHECK(c.lock_memory);
  CHECK(c.sched_fifo == 80);
  CHECK(c.cpu == 2);
  CHECK(live::check_run_config(c) == "");
}

TEST_CASE("config mistakes are reported with their line") {
  CHECK(load_error("syntax", "db = \"a\"\n[tracker\nport = 1\n").rfind(":2:", 0) == 0);
  CHECK(load_error("unknown", "db = \"a\"\n\n[tracker]\nprot = \"/dev/x\"\n") == ":4: unknown key 'prot' in [tracker]");
  CHECK(load_error("section", "[trackers]\nport = \"x\"\n").rfind(":1: unknown section [trackers]", 0) == 0);
  CHECK(load_error("type", "[tracker]\nbaud = \"fast\"\n") == ":2: 'baud' must be an integer in [1, 4000000]");
  CHECK(load_error("range", "[board]\n\nsched_fifo = 120\n") == ":3: 'sched_fifo' must be an integer in [0, 99]");
  CHECK(load_error("mark", "[reconstruction]\nmark = [1, 2]\n").rfind(":2: 'mark' must be", 0) == 0);
  CHECK(load_error("status", "[run]\nstatus = \"loud\"\n") == ":2: 'status' must be \"auto\", \"on\" or \"off\"");
  CHECK(load_error("missing", "").empty());
  live::RunConfig c;
  CHECK(live::load_run_config("/nonexistent/show.toml", &c).rfind("/nonexistent/show.toml:", 0) == 0);
}

TEST_CASE("the daemon's settings are checked before it starts") {
  live::RunConfig c;
  CHECK(live::check_run_config(c).find("no database") == 0);
  c.db = "db.blob";
  CHECK(live::check_run_config(c).find("no tracker port") == 0);
  c.port = "/dev/ttyUSB0";
  CHECK(live::check_run_config(c) == "");
  c.vmc = "host-without-port";
  CHECK(live::check_run_config(c).find("not HOST:PORT") != std::string::npos);
  std::string host;
  int port = 0;
  CHECK(live::parse_host_port("127.0.0.1:39539", &host, &port));
  CHECK(host == "127.0.0.1");
  CHECK(port == 39539);
  CHECK_FALSE(live::parse_host_port("h:0", &host, &port));
  CHECK_FALSE(live::parse_host_port("h:70000", &host, &port));
  CHECK_FALSE(live::parse_host_port(":5", &host, &port));
}

TEST_CASE("the arms-down line the daemon prints at calibration: used, not used and why, or none seen") {
  CalibrationQuality quality;
  // No arms-down hold at all: still a line saying so (docs/run.md promises the why).
  const std::string none = platform::describe_arms_down_hold(quality);
  CHECK(none.rfind("arms-down hold not used: none was seen before the T-pose", 0) == 0);
  quality.arms_down_note = "the left arm swung 12 deg (40 needed)";
  CHECK(platform::describe_arms_down_hold(quality) == "arms-down hold not used: the left arm swung 12 deg (40 needed)");
  quality.arm_pivots = 2;
  CHECK(platform::describe_arms_down_hold(quality).rfind("arms-down hold: 2 shoulder pivots", 0) == 0);
}

TEST_CASE("out-of-range values in a config file are reported with FILE:LINE") {
  CHECK(load_error("baud", "[tracker]\nbaud = 12345\n") ==
        ":2: baud 12345 is not an IS-900 rate (9600, 19200, 38400, 57600, 115200)");
  CHECK(load_error("stations", "[tracker]\n\nstations = \"1,22,3\"\n").rfind(":3: stations '1,22,3'", 0) == 0);
  CHECK(load_error("stations0", "[tracker]\nstations = \"1,0,3\"\n").rfind(":2: stations", 0) == 0);
  CHECK(load_error("transport", "[tracker]\ntransport = \"usb\"\n") ==
        ":2: transport must be auto, termios or libserialport, not 'usb'");
  CHECK(load_error("method", "[reconstruction]\nmethod = \"magic\"\n").rfind(":2: unknown method 'magic'", 0) == 0);
  CHECK(load_error("target", "[vmc]\ntarget = \"host\"\n").rfind(":2: the VMC target 'host' is not HOST:PORT", 0) == 0);
  CHECK(load_error("vmcport", "[vmc]\ntarget = \"host:70000\"\n").rfind(":2: the VMC target", 0) == 0);
  CHECK(load_error("emptytarget", "[vmc]\ntarget = \"\"\n").rfind(":2: 'target' must not be empty", 0) == 0);
  CHECK(load_error("emptyport", "[tracker]\nport = \"\"\n") == ":2: 'port' must not be empty");
  CHECK(load_error("emptydb", "\ndb = \"\"\n") == ":2: 'db' must not be empty");
  CHECK(load_error("nanmark", "[reconstruction]\nmark = [nan, 0, 0, 0]\n").rfind(":2: 'mark' must be", 0) == 0);
  CHECK(load_error("negscale", "[reconstruction]\nmark = [0, 0, 0, 0, -1]\n") ==
        ":2: the mark's SCALE must be positive");
  CHECK(load_error("bone", "[vmc.bones]\nhip = \"Hips\"\nlToe = \"LeftToez\"\n")
            .rfind(":3: 'LeftToez' is not a Unity HumanBodyBones name", 0) == 0);
  CHECK(load_error("dropbone", "[vmc.bones]\nlToe = \"\"\n") == "");
}

TEST_CASE("the bones' lines are kept for the daemon's check against the skeleton") {
  const std::string path = write_config("bones", "[vmc.bones]\n\nnoSuchJoint = \"Hips\"\n");
  live::RunConfig c;
  REQUIRE(live::load_run_config(path, &c) == "");
  REQUIRE(c.vmc_bone_sources.size() == 1);
  CHECK(c.vmc_bone_sources[0] == path + ":3");
  std::filesystem::remove(path);
}

TEST_CASE("--config on a directory, /dev/zero or a FIFO is refused, not read as an empty table") {
  live::RunConfig c;
  const std::string dir = std::filesystem::temp_directory_path().string();
  CHECK(live::load_run_config(dir, &c) == dir + ": is a directory: not read");
  CHECK(live::load_run_config("/dev/zero", &c) == "/dev/zero: is a character device: not read");
  const std::string fifo = dir + "/sparsecap_config_fifo_" + std::to_string(::getpid());
  REQUIRE(::mkfifo(fifo.c_str(), 0644) == 0);
  CHECK(live::load_run_config(fifo, &c) == fifo + ": is a FIFO: not read");
  std::filesystem::remove(fifo);
  const std::string big = write_config("big", std::string(2 << 20, '#'));
  CHECK(live::load_run_config(big, &c).find("more than the limit of 1048576") != std::string::npos);
  std::filesystem::remove(big);
}

TEST_CASE("command-line values get the same checks: a NaN mark, a negative scale, a bad baud") {
  live::RunConfig c;
  c.db = "db.blob";
  c.port = "/dev/ttyUSB0";
  c.mark = {std::nanf(""), 0, 0, 0};
  CHECK(live::check_run_config(c) == "the mark's values must be finite numbers");
  c.mark = {0, 0, 0, 0, -0.5f};
  CHECK(live::check_run_config(c) == "the mark's SCALE must be positive");
  c.mark = {0, 0, 0, 0, 1.1f};
  CHECK(live::check_run_config(c) == "");
  c.baud = 1200;
  CHECK(live::check_run_config(c).rfind("baud 1200", 0) == 0);
  c.baud = 115200;
  c.stations = "1,2,,3";
  CHECK(live::check_run_config(c).rfind("stations", 0) == 0);
  c.stations = "1,2,3,4,5";
  c.method = "nope";
  CHECK(live::check_run_config(c).rfind("unknown method", 0) == 0);
}

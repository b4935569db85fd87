// The show config of `sparsecap run` (platform/live/run_config.h): a full file read into the
// settings, and every kind of mistake reported with the file and line.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include "sparsecap/live/run_config.h"
#include "sparsecap/platform/calibration_report.h"

using namespace sparsecap;

namespace {

std::string write_config(const std::string& name, const std::string& text) {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("sparsecap_" + std::to_string(::getpid()) + "_" + name + ".toml")).string();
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

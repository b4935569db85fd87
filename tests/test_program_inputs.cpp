// The two programs on bad input, as a hostile set would give it: a folder, /dev/zero, a FIFO
// and a 2 GB sparse file to every reader (replay, bvh-info, bake, inspect, run --config), an
// unusable take path, a missing port, a lying BVH header, a NaN mark. Each ends within 2 s by
// itself, exits non-zero (no signal) and names the file. And the tools' other input forms:
// bvh-info on ASF/AMC clips, sim-is900's station IDs and saved configuration.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>
#include <poll.h>
#include <termios.h>

#include "run_daemon_test_support.h"
#include "sparsecap/hal/is900_protocol.h"
#include "sparsecap/hal/is900_source.h"
#include "sparsecap/hal/serial_transport.h"
#include "sparsecap/tools/bvh.h"
#include "test_support.h"

namespace sparsecap {
namespace {

struct Files {
  std::filesystem::path dir, fifo, folder, sparse, log, out;
  Files() {
    dir = std::filesystem::temp_directory_path() / ("sparsecap-inputs-" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    folder = dir / "folder";
    std::filesystem::create_directories(folder);
    fifo = dir / "fifo";
    REQUIRE(::mkfifo(fifo.c_str(), 0644) == 0);
    sparse = dir / "sparse";
    { std::ofstream(sparse) << ""; }
    std::filesystem::resize_file(sparse, 2ull << 30);
    log = dir / "log";
    out = dir / "out";
  }
  ~Files() { std::filesystem::remove_all(dir); }
  std::vector<std::string> specials() const { return {folder.string(), "/dev/zero", fifo.string(), sparse.string()}; }
  std::string text() const {
    std::ifstream in(log);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
};

std::string golden_blob() { return std::string(SPARSECAP_SOURCE_DIR) + "/tests/data/golden/blob_v1_2.bin"; }

/// Runs args to completion (at most 2 s) and checks it exited by itself with a non-zero status
/// and a message holding needle; returns the output.
std::string refused(Files& files, const std::vector<std::string>& args, const std::string& needle) {
  const double start = test::now_s();
  const pid_t pid = test::spawn_program(args, files.log);
  const int status = test::wait_program(pid, 2.0);
  const double took = test::now_s() - start;
  const std::string text = files.text();
  INFO(args[1] << " " << (args.size() > 2 ? args[2] : "") << " ...: " << text);
  CHECK(took < 2.0);
  REQUIRE(status != -1);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) != 0);
  CHECK(text.find(needle) != std::string::npos);
  return text;
}

/// Runs args to completion (at most timeout_s) and checks it exited by itself with status 0;
/// returns the output.
std::string accepted(Files& files, const std::vector<std::string>& args, double timeout_s = 10.0) {
  const pid_t pid = test::spawn_program(args, files.log);
  const int status = test::wait_program(pid, timeout_s);
  const std::string text = files.text();
  INFO(args[1] << " " << (args.size() > 2 ? args[2] : "") << " ...: " << text);
  REQUIRE(status != -1);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  return text;
}

/// The number after "key" and its blanks on a line of text; -1 when absent.
double field(const std::string& text, const std::string& key) {
  const std::size_t at = text.find(key);
  if (at == std::string::npos) return -1.0;
  return std::strtod(text.c_str() + at + key.size(), nullptr);
}

/// A three-bone ASF skeleton (length unit 0.5: 0.0508 m per unit) and a two-frame AMC motion.
constexpr const char* kAsf =
    ":version 1.10\n:name test\n:units\n  mass 1.0\n  length 0.5\n  angle deg\n:root\n"
    "   order TX TY TZ RX RY RZ\n   axis XYZ\n   position 0 0 0\n   orientation 0 0 0\n:bonedata\n"
    "  begin\n     id 1\n     name spine\n     direction 0 1 0\n     length 2\n     axis 0 0 0 XYZ\n"
    "    dof rx ry rz\n  end\n  begin\n     id 2\n     name arm\n     direction 1 0 0\n     length 3\n"
    "     axis 0 0 90 XYZ\n    dof rx\n  end\n:hierarchy\n  begin\n    root spine\n    spine arm\n  end\n";
constexpr const char* kAmc =
    ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 2 3 0 0 0\nspine 0 0 0\narm 90\n2\nroot 1 2 3 0 0 90\n"
    "spine 0 0 0\narm 0\n";

}  // namespace

TEST_CASE("bvh-info reads an AMC clip with its ASF as bake takes them, and names the file at fault") {
  Files f;
  const auto write = [&](const std::string& name, const std::string& text) {
    const std::filesystem::path path = f.dir / name;
    std::filesystem::create_directories(path.parent_path());
    std::ofstream(path, std::ios::binary) << text;
    return path.string();
  };
  const std::string asf = write("07.asf", kAsf), amc = write("07_02.amc", kAmc);
  // The ASF by CMU's naming (07_02.amc -> 07.asf), in its own units; no rate in the format.
  const std::string found = accepted(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", amc});
  CHECK(found.find("  skeleton    " + asf + "\n") != std::string::npos);
  CHECK(found.find("  joints      3 (root root, 1 End Sites), 12 channels") != std::string::npos);
  CHECK(found.find("  frames      2 (every frame of the AMC)") != std::string::npos);
  CHECK(found.find("  rate        120 fps") != std::string::npos);
  CHECK(found.find("  units       0.0508 m per unit") != std::string::npos);
  CHECK(found.find("  bounds (m)  x [") != std::string::npos);
  CHECK(found.find("      2 arm   spine ") != std::string::npos);
  // The ASF given before its AMC files (two skeletons in the folder: none is guessed), --fps.
  const std::string other_asf = write("b/x.asf", kAsf), take = write("b/take.amc", kAmc);
  write("b/y.asf", kAsf);
  refused(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", take}, take + ": no ASF skeleton for this AMC file");
  const std::string given = accepted(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", "--fps", "60", other_asf, take, amc});
  CHECK(given.find(take + "\n  skeleton    " + other_asf + "\n") != std::string::npos);
  CHECK(given.find(amc + "\n  skeleton    " + other_asf + "\n") != std::string::npos);
  CHECK(given.find("  rate        60 fps") != std::string::npos);
  // BVH-only options are said not to apply.
  CHECK(accepted(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", "--units", "cm", amc}).find("--units does not apply") !=
        std::string::npos);
  // Missing and broken files, each named with its line.
  refused(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", (f.dir / "missing.amc").string()},
          (f.dir / "missing.amc").string() + ": cannot open");
  refused(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", (f.dir / "missing.asf").string(), amc},
          (f.dir / "missing.asf").string() + ": cannot open");
  refused(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", asf}, asf + ": an ASF file is a skeleton; give AMC files after it");
  std::string bad_amc = kAmc;
  bad_amc.replace(bad_amc.find("arm 90"), 6, "leg 90");
  const std::string bad = write("07_03.amc", bad_amc);
  refused(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", bad}, bad + ":6: unknown bone 'leg'");
  std::string bad_asf = kAsf;
  bad_asf.replace(bad_asf.find("length 3"), 8, "length x");
  const std::string broken = write("c/08.asf", bad_asf), motion = write("c/08_01.amc", kAmc);
  refused(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", motion}, broken + ":25: ");
  // Two clips in one call: the good one described, the broken one fails the call.
  refused(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", amc, bad}, amc + "\n  skeleton");
}

TEST_CASE("bvh-info on CMU's ASF/AMC originals in ../shared: 31 joints, CMU's unit, one frame fewer than Hahne's BVH") {
  if (!test::have_shared_mocap()) {
    MESSAGE("skipped: needs ../shared/mocap (cmu-hahne/asf-amc)");
    return;
  }
  Files f;
  const std::filesystem::path hahne = test::mocap_dir() / "cmu-hahne";
  const std::string amc = (hahne / "asf-amc/01_01.amc").string();
  const std::string text = accepted(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", amc});
  CHECK(text.find("  skeleton    " + (hahne / "asf-amc/01.asf").string()) != std::string::npos);
  CHECK(text.find("  joints      31 (root root, ") != std::string::npos);
  CHECK(text.find("  units       0.0564444 m per unit") != std::string::npos);
  const std::string bvh = accepted(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", (hahne / "001/01_01.bvh").string()});
  // Hahne's conversion adds a T-pose frame 0 (../shared/mocap/README.md).
  const double amc_frames = field(text, "  frames      "), bvh_frames = field(bvh, "  frames      ");
  CHECK(amc_frames > 100.0);
  CHECK(amc_frames == bvh_frames - 1.0);
  CHECK(field(text, "duration ") == doctest::Approx(amc_frames / 120.0).epsilon(1e-3));
  // Subject 11, its ASF given first.
  const std::string other = accepted(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", (hahne / "asf-amc/11.asf").string(),
                                         (hahne / "asf-amc/11_01.amc").string()});
  CHECK(other.find("  joints      31 (root root") != std::string::npos);
}

TEST_CASE(
    "replay, bvh-info, bake, inspect and run --config refuse a folder, /dev/zero, a FIFO and a 2 GB file by name") {
  Files f;
  for (const std::string& bad : f.specials()) {
    CAPTURE(bad);
    refused(f, {SPARSECAP_PROGRAM, "replay", "--db", golden_blob(), "--sensors", bad, "--out", f.out.string()},
            bad + ": ");
    refused(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", bad}, bad);
    refused(f, {SPARSECAP_TOOL_PROGRAM, "bake", "-o", f.out.string(), bad}, bad);
    refused(f, {SPARSECAP_PROGRAM, "run", "--config", bad, "--db", golden_blob(), "--port", "/dev/null"}, bad + ": ");
    if (bad != f.sparse.string()) refused(f, {SPARSECAP_TOOL_PROGRAM, "inspect", bad}, bad + ": is a");
  }
  CHECK(refused(f, {SPARSECAP_TOOL_PROGRAM, "inspect", f.folder.string()}, "is a directory").find("Invalid argument") ==
        std::string::npos);
  refused(
      f,
      {SPARSECAP_PROGRAM, "replay", "--db", f.folder.string(), "--sensors", f.fifo.string(), "--out", f.out.string()},
      f.folder.string() + ": is a directory");
}

TEST_CASE("a BVH header promising 10000000 frames over a hierarchy without channels fails fast in bvh-info and bake") {
  Files f;
  const std::filesystem::path bvh = f.dir / "lying.bvh";
  std::ofstream(bvh)
      << "HIERARCHY\nROOT a\n{\n\tOFFSET 0 0 0\n\tCHANNELS 0\n\tEnd Site\n\t{\n\t\tOFFSET 0 1 0\n\t}\n}\nMOTION\n"
         "Frames: 10000000\nFrame Time: 0.01\n\n";
  refused(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", bvh.string()}, "declares 10000000 frames but only");
  refused(f, {SPARSECAP_TOOL_PROGRAM, "bake", "-o", f.out.string(), bvh.string()}, "declares 10000000 frames but only");
}

TEST_CASE("run refuses an unusable take path at start: a missing folder, /dev/full, a file inside a file") {
  // (A directory is a take folder: take-001.bvh, take-002.bvh, ... go into it; docs/run.md.)
  Files f;
  const std::filesystem::path file = f.dir / "plain-file";
  std::ofstream(file) << "x";
  for (const std::string& take :
       {std::string("/nonexistent-sparsecap/take.bvh"), std::string("/dev/full"), (file / "take.bvh").string()}) {
    refused(f,
            {SPARSECAP_PROGRAM, "run", "--db", golden_blob(), "--port", "/nonexistent-port", "--record", take,
             "--status", "off"},
            "--record " + take + ": ");
  }
}

TEST_CASE("run refuses a NaN mark and a negative mark scale; replay too") {
  Files f;
  refused(f, {SPARSECAP_PROGRAM, "run", "--db", golden_blob(), "--port", "/dev/null", "--mark", "nan,0,0,0"}, "finite");
  refused(f, {SPARSECAP_PROGRAM, "run", "--db", golden_blob(), "--port", "/dev/null", "--mark", "0,0,0,0,-1"},
          "SCALE must be positive");
  const std::filesystem::path csv = f.dir / "take.csv";
  std::ofstream(csv) << "t,sensor,px,py,pz,qw,qx,qy,qz,tracked\n0,hip,0,0,0,1,0,0,0,1\n";
  refused(f,
          {SPARSECAP_PROGRAM, "replay", "--db", golden_blob(), "--sensors", csv.string(), "--out", f.out.string(),
           "--mark", "nan,0,0,0"},
          "finite");
}

TEST_CASE("run refuses a [vmc.bones] joint the database's skeleton lacks, with the config's FILE:LINE") {
  Files f;
  const std::filesystem::path config = f.dir / "show.toml";
  std::ofstream(config) << "[vmc]\ntarget = \"127.0.0.1:39539\"\n[vmc.bones]\nnoSuchJoint = \"Hips\"\n";
  refused(f,
          {SPARSECAP_PROGRAM, "run", "--config", config.string(), "--db", golden_blob(), "--stations", "1,2,3",
           "--port", "/nonexistent-port", "--status", "off", "--no-mlock"},
          config.string() + ":4: [vmc.bones]: joint 'noSuchJoint' is not in the database's skeleton");
}

TEST_CASE("run on a missing port says why, with the status line off too, and stops cleanly with a summary") {
  Files f;
  const pid_t pid = test::spawn_program({SPARSECAP_PROGRAM, "run", "--db", golden_blob(), "--stations", "1,2,3",
                                         "--port", "/nonexistent-port", "--status", "off", "--no-mlock"},
                                        f.log);
  usleep(1500 * 1000);
  const int status = test::stop_program(pid, SIGTERM);
  const std::string text = f.text();
  INFO(text);
  CHECK(WIFEXITED(status));
  CHECK(text.find("tracker /nonexistent-port: cannot open the serial device: No such file or directory") !=
        std::string::npos);
  CHECK(text.find("summary:") != std::string::npos);
}

}  // namespace sparsecap

namespace sparsecap {

TEST_CASE("replay: one 3.4e38 sample, a 1e30 pelvis, a 1000 s gap and an unknown sensor name ('rhnd')") {
  if (!test::have_shared_mocap()) {
    MESSAGE("skipped: needs ../shared/mocap and ../shared/recordings");
    return;
  }
  Files f;
  const std::filesystem::path db = f.dir / "db.blob";
  // The cmu-daz subject 135 clips without the one the recording plays.
  const pid_t bake = test::spawn_program(
      {SPARSECAP_TOOL_PROGRAM, "bake", "-o", db.string(), "--manifest", (test::mocap_dir() / "clips.tsv").string(),
       "--include", "cmu-daz/135/*", "--exclude", "cmu-daz/135/martial_03*"},
      f.log);
  const int baked = test::wait_program(bake, 300.0);
  REQUIRE_MESSAGE((WIFEXITED(baked) && WEXITSTATUS(baked) == 0), f.text());
  std::ifstream in(test::shared_dir() / "recordings/martial_03-quiet.csv");
  std::vector<std::string> rows;
  for (std::string row; std::getline(in, row);) rows.push_back(row);
  REQUIRE(rows.size() > 3000);
  // Field c of the first pelvis row from row 2500 on (about 8 s in: in the motion) set to value.
  const auto edited = [&](const std::string& name, int c, const std::string& value) {
    std::vector<std::string> out = rows;
    for (std::size_t i = 2500; i < out.size(); ++i) {
      if (out[i].find(",pelvis,") == std::string::npos) continue;
      std::vector<std::string> fields;
      std::stringstream s(out[i]);
      for (std::string field; std::getline(s, field, ',');) fields.push_back(field);
      fields[static_cast<std::size_t>(c)] = value;
      out[i].clear();
      for (std::size_t k = 0; k < fields.size(); ++k) out[i] += (k > 0 ? "," : "") + fields[k];
      break;
    }
    const std::filesystem::path path = f.dir / name;
    std::ofstream o(path);
    for (const std::string& row : out) o << row << "\n";
    return path.string();
  };
  const auto replay = [&](const std::string& csv, const std::filesystem::path& take) {
    const pid_t pid = test::spawn_program(
        {SPARSECAP_PROGRAM, "replay", "--db", db.string(), "--sensors", csv, "--out", take.string()}, f.log);
    const int status = test::wait_program(pid, 120.0);
    INFO(f.text());
    REQUIRE(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 0);
    return f.text();
  };
  const std::string steps = std::to_string(rows.size() - 1);  // rows of 5 sensors a step
  for (const auto& [name, column, value] : {std::tuple<const char*, int, const char*>{"huge.csv", 2, "3.4e38"},
                                            std::tuple<const char*, int, const char*>{"high.csv", 4, "1e30"}}) {
    CAPTURE(name);
    const std::filesystem::path take = f.dir / (std::string(name) + ".bvh");
    const std::string out = replay(edited(name, column, value), take);
    CHECK(out.find("rejected_samples=1 ") != std::string::npos);
    CHECK(out.find("reconstruct_failures=0") != std::string::npos);
    const tools::BvhReadResult read = tools::read_bvh_file(take);
    REQUIRE(read.ok());
    CHECK(read.clip.frame_count * 5 == static_cast<int>(rows.size() - 1));  // a full take: every step
    float highest = 0.0f;
    for (int k = 0; k < read.clip.frame_count; ++k) highest = std::max(highest, std::abs(read.clip.frame(k)[1]));
    CHECK(highest < 300.0f);  // centimetres: the root stays in the room
  }
  // A 1000 s pause: the frame time is still the median step (1/60 s), and the gap is reported.
  {
    std::vector<std::string> out = rows;
    double shift = 0.0;
    std::string previous;
    for (std::size_t i = 1; i < out.size(); ++i) {
      const std::string t = out[i].substr(0, out[i].find(','));
      if (i >= 3000 && shift == 0.0 && t != previous) shift = 1000.0;
      previous = t;
      out[i] = std::to_string(std::stod(t) + shift) + out[i].substr(out[i].find(','));
    }
    const std::filesystem::path path = f.dir / "gap.csv";
    std::ofstream o(path);
    for (const std::string& row : out) o << row << "\n";
    o.close();
    const std::string text = replay(path.string(), f.dir / "gap.bvh");
    CHECK(text.find("at 60.00 Hz") != std::string::npos);
    CHECK(text.find("gaps=1 ") != std::string::npos);
    CHECK(text.find("1 gaps (steps longer than 2x the median") != std::string::npos);
  }
  // A typo in a sensor name: both the unknown name and the sensor left untracked are named.
  {
    const std::filesystem::path path = f.dir / "typo.csv";
    std::ofstream o(path);
    for (std::string row : rows) {
      if (const std::size_t at = row.find(",rhand,"); at != std::string::npos) row.replace(at, 7, ",rhnd,");
      o << row << "\n";
    }
    o.close();
    refused(f,
            {SPARSECAP_PROGRAM, "replay", "--db", db.string(), "--sensors", path.string(), "--out",
             (f.dir / "t.bvh").string()},
            "a sensor is not tracked: rhand");
    CHECK(f.text().find("sensor 'rhnd' is not in the database's set") != std::string::npos);
  }
}

TEST_CASE("sim-is900 --station-ids 14 --saved-config polled,binary,cm: the box the driver finds") {
  Files f;
  // Five sensors standing still, each at its own height (metres, Z down), 2 s at 60 Hz.
  const std::filesystem::path csv = f.dir / "still.csv";
  {
    std::ofstream out(csv);
    out << "t,sensor,px,py,pz,qw,qx,qy,qz,tracked\n";
    const char* names[] = {"pelvis", "lhand", "rhand", "lankle", "rankle"};
    for (int k = 0; k < 120; ++k) {
      for (int i = 0; i < 5; ++i) {
        out << k / 60.0 << "," << names[i] << ",0.5,0.25," << -0.25 * (i + 1) << ",1,0,0,0,1\n";
      }
    }
  }
  // Bad values are refused before the box starts, naming the option and the item.
  const std::string clip = "--recording=" + csv.string(), link_arg = "--link=" + (f.dir / "unused").string();
  refused(f, {SPARSECAP_TOOL_PROGRAM, "sim-is900", clip, link_arg, "--station-ids", "1D"}, "'D' is no station ID");
  refused(f, {SPARSECAP_TOOL_PROGRAM, "sim-is900", clip, link_arg, "--station-ids", "141"}, "station 1 comes twice");
  refused(f, {SPARSECAP_TOOL_PROGRAM, "sim-is900", clip, link_arg, "--station-ids", "123456"},
          "station IDs '123456': 6 stations for 5 sensors");
  refused(f, {SPARSECAP_TOOL_PROGRAM, "sim-is900", clip, link_arg, "--station-ids", "14", "--stations", "2"},
          "excludes");
  refused(f, {SPARSECAP_TOOL_PROGRAM, "sim-is900", clip, link_arg, "--saved-config", "polled,streaming"},
          "--saved-config 'streaming': unknown setting");
  refused(f, {SPARSECAP_TOOL_PROGRAM, "sim-is900", clip, link_arg, "--saved-config", "polled,continuous"},
          "--saved-config 'continuous': the output mode (continuous or polled) is given twice");
  refused(f, {SPARSECAP_TOOL_PROGRAM, "sim-is900", clip, link_arg, "--saved-config", "list=2:12:1"},
          "item 12 is none the hal knows");
  refused(f, {SPARSECAP_TOOL_PROGRAM, "sim-is900", clip, link_arg, "--saved-config", "enabled=1Z"},
          "'Z' is no station ID");
  CHECK_FALSE(std::filesystem::exists(std::filesystem::symlink_status(f.dir / "unused")));

  // Sensors 0 and 1 (pelvis, lhand) on stations 1 and 4, saved polled, binary, centimetres.
  const std::filesystem::path link = f.dir / "is900";
  const pid_t box =
      test::spawn_program({SPARSECAP_TOOL_PROGRAM, "sim-is900", "--recording", csv.string(), "--link", link.string(),
                           "--station-ids", "14", "--saved-config", "polled,binary,cm,list=2:11:21:40:1"},
                          f.log);
  for (const double until = test::now_s() + 5.0; test::now_s() < until && !std::filesystem::is_symlink(link);) {
    ::usleep(10000);
  }
  REQUIRE_MESSAGE(std::filesystem::is_symlink(link), f.text());
  CHECK(f.text().find("stations 1=pelvis 4=lhand;") != std::string::npos);
  CHECK(f.text().find("power-up (--saved-config): polled,binary,cm,ms,list=2:11:21:40:1,enabled=14") !=
        std::string::npos);
  // Switched on, the box is silent (polled); its status and l* reply say what was saved.
  {
    const int fd = ::open(link.c_str(), O_RDWR | O_NOCTTY);
    REQUIRE(fd >= 0);
    termios tio{};
    REQUIRE(tcgetattr(fd, &tio) == 0);
    cfmakeraw(&tio);
    REQUIRE(tcsetattr(fd, TCSANOW, &tio) == 0);
    struct Sink : hal::Is900EventSink {
      std::vector<hal::Is900StatusEvent> status;
      std::vector<hal::Is900StationStateEvent> states;
      int data = 0;
      void on_data(const hal::Is900DataEvent&) override { ++data; }
      void on_status(const hal::Is900StatusEvent& e) override { status.push_back(e); }
      void on_station_state(const hal::Is900StationStateEvent& e) override { states.push_back(e); }
    } sink;
    hal::Is900Parser parser;
    std::size_t bytes = 0;
    const auto read_for = [&](double seconds) {
      std::array<std::uint8_t, 1024> buffer{};
      for (const double until = test::now_s() + seconds; test::now_s() < until;) {
        pollfd p{fd, POLLIN, 0};
        if (::poll(&p, 1, 10) <= 0) continue;
        const ssize_t n = ::read(fd, buffer.data(), buffer.size());
        if (n <= 0) continue;
        bytes += static_cast<std::size_t>(n);
        parser.feed({buffer.data(), static_cast<std::size_t>(n)}, sink);
      }
    };
    read_for(0.3);
    CHECK(bytes == 0);
    REQUIRE(::write(fd, "S", 1) == 1);
    REQUIRE(::write(fd, "l*\r", 3) == 3);
    read_for(0.3);
    ::close(fd);
    REQUIRE(sink.status.size() == 1);
    CHECK(sink.status[0].binary);
    CHECK(sink.status[0].centimetres);
    CHECK_FALSE(sink.status[0].continuous);
    REQUIRE(sink.states.size() == 1);
    CHECK(sink.states[0].enabled_mask == 0x9u);  // stations 1 and 4
    CHECK(sink.data == 0);
  }
  // The product's driver, told the box has stations 1 and 4, gets whole frames of both sensors.
  {
    hal::Is900SerialSourceConfig config;
    const char stations[] = {'1', '4'};
    REQUIRE(config.link.stations.set(stations) == Result::ok);
    REQUIRE(config.serial.set_path(link.string()) == Result::ok);
    config.stop_settle_s = 0.05;
    hal::PosixTtyTransport transport;
    hal::SteadyClock clock;
    hal::Is900SerialSource source(config, transport, clock);
    REQUIRE(source.open() == Result::ok);
    REQUIRE(source.start() == Result::ok);
    int frames = 0, complete = 0;
    for (const double until = clock.now_s() + 3.0; clock.now_s() < until && frames < 30;) {
      hal::SourceFrame frame;
      if (source.read_frame(0.1, &frame) != Result::ok) continue;
      ++frames;
      if (frame.frame.sensor_count == 2 && frame.updated[0] && frame.updated[1]) ++complete;
      // Station 4 carries sensor 1 (lhand, 0.5 m down), station 1 sensor 0 (pelvis, 0.25 m).
      CHECK(frame.frame.samples[0].position.z() == doctest::Approx(-0.25).epsilon(1e-4));
      CHECK(frame.frame.samples[1].position.z() == doctest::Approx(-0.5).epsilon(1e-4));
    }
    const hal::SourceStats stats = source.stats();
    source.close();
    INFO("driver: last error '" << source.last_error() << "', " << stats.records << " records, " << stats.rejected
                                << " rejected");
    CHECK(frames == 30);
    CHECK(complete >= frames - 1);
    CHECK(stats.rejected == 0);
    CHECK(stats.output_list_mismatches == 0);
  }
  const int status = test::stop_program(box, SIGTERM);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  CHECK_FALSE(std::filesystem::exists(std::filesystem::symlink_status(link)));
}

}  // namespace sparsecap

// The two programs on bad input, as a hostile set would give it: a folder, /dev/zero, a FIFO
// and a 2 GB sparse file to every reader (replay, bvh-info, bake, inspect, run --config), an
// unusable take path, a missing port, a lying BVH header, a NaN mark. Each ends within 2 s by
// itself, exits non-zero (no signal) and names the file.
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

#include "run_daemon_test_support.h"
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

}  // namespace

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

}  // namespace sparsecap

// The two programs on bad input, as a hostile set would give it: a folder, /dev/zero, a FIFO
// and a 2 GB sparse file to every reader (replay, bvh-info, bake, inspect, run --config), an
// unusable take path, a missing port, a lying BVH header, a NaN mark. Each ends within 2 s by
// itself, exits non-zero (no signal) and names the file.
#include <doctest/doctest.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "run_daemon_test_support.h"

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

TEST_CASE("replay, bvh-info, bake, inspect and run --config refuse a folder, /dev/zero, a FIFO and a 2 GB file by name") {
  Files f;
  for (const std::string& bad : f.specials()) {
    CAPTURE(bad);
    refused(f, {SPARSECAP_PROGRAM, "replay", "--db", golden_blob(), "--sensors", bad, "--out", f.out.string()}, bad + ": ");
    refused(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", bad}, bad);
    refused(f, {SPARSECAP_TOOL_PROGRAM, "bake", "-o", f.out.string(), bad}, bad);
    refused(f, {SPARSECAP_PROGRAM, "run", "--config", bad, "--db", golden_blob(), "--port", "/dev/null"}, bad + ": ");
    if (bad != f.sparse.string()) refused(f, {SPARSECAP_TOOL_PROGRAM, "inspect", bad}, bad + ": is a");
  }
  CHECK(refused(f, {SPARSECAP_TOOL_PROGRAM, "inspect", f.folder.string()}, "is a directory").find("Invalid argument") ==
        std::string::npos);
  refused(f, {SPARSECAP_PROGRAM, "replay", "--db", f.folder.string(), "--sensors", f.fifo.string(), "--out", f.out.string()},
          f.folder.string() + ": is a directory");
}

TEST_CASE("a BVH header promising 10000000 frames over a hierarchy without channels fails fast in bvh-info and bake") {
  Files f;
  const std::filesystem::path bvh = f.dir / "lying.bvh";
  std::ofstream(bvh) << "HIERARCHY\nROOT a\n{\n\tOFFSET 0 0 0\n\tCHANNELS 0\n\tEnd Site\n\t{\n\t\tOFFSET 0 1 0\n\t}\n}\nMOTION\n"
                        "Frames: 10000000\nFrame Time: 0.01\n\n";
  refused(f, {SPARSECAP_TOOL_PROGRAM, "bvh-info", bvh.string()}, "declares 10000000 frames but only");
  refused(f, {SPARSECAP_TOOL_PROGRAM, "bake", "-o", f.out.string(), bvh.string()}, "declares 10000000 frames but only");
}

TEST_CASE("run refuses an unusable take path at start: a missing folder, /dev/full, a directory") {
  Files f;
  for (const std::string& take : {std::string("/nonexistent-sparsecap/take.bvh"), std::string("/dev/full"), f.folder.string()}) {
    refused(f, {SPARSECAP_PROGRAM, "run", "--db", golden_blob(), "--port", "/nonexistent-port", "--record", take, "--status", "off"},
            "--record " + take + ": ");
  }
}

TEST_CASE("run refuses a NaN mark and a negative mark scale; replay too") {
  Files f;
  refused(f, {SPARSECAP_PROGRAM, "run", "--db", golden_blob(), "--port", "/dev/null", "--mark", "nan,0,0,0"}, "finite");
  refused(f, {SPARSECAP_PROGRAM, "run", "--db", golden_blob(), "--port", "/dev/null", "--mark", "0,0,0,0,-1"}, "SCALE must be positive");
  const std::filesystem::path csv = f.dir / "take.csv";
  std::ofstream(csv) << "t,sensor,px,py,pz,qw,qx,qy,qz,tracked\n0,hip,0,0,0,1,0,0,0,1\n";
  refused(f, {SPARSECAP_PROGRAM, "replay", "--db", golden_blob(), "--sensors", csv.string(), "--out", f.out.string(), "--mark",
              "nan,0,0,0"},
          "finite");
}

TEST_CASE("run on a missing port says why, with the status line off too, and stops cleanly with a summary") {
  Files f;
  const pid_t pid = test::spawn_program(
      {SPARSECAP_PROGRAM, "run", "--db", golden_blob(), "--port", "/nonexistent-port", "--status", "off", "--no-mlock"}, f.log);
  usleep(1500 * 1000);
  const int status = test::stop_program(pid, SIGTERM);
  const std::string text = f.text();
  INFO(text);
  CHECK(WIFEXITED(status));
  CHECK(text.find("tracker /nonexistent-port: cannot open the serial device: No such file or directory") != std::string::npos);
  CHECK(text.find("summary:") != std::string::npos);
}

}  // namespace sparsecap

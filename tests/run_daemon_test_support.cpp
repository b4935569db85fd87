#include "run_daemon_test_support.h"

#include <doctest/doctest.h>

#include <chrono>
#include <csignal>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

#include <fcntl.h>
#include <lo/lo.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "sparsecap/live/vmc_sender.h"

extern char** environ;

namespace sparsecap::test {

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

pid_t spawn_program(const std::vector<std::string>& args, const std::filesystem::path& log,
                    const std::filesystem::path& stdin_path) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  // Not the test's terminal: a daemon reading keys would change its mode.
  posix_spawn_file_actions_addopen(&actions, 0, stdin_path.c_str(), O_RDWR | O_NOCTTY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = -1;
  const int e = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  REQUIRE_MESSAGE(e == 0, "cannot start " << args[0]);
  return pid;
}

int stop_program(pid_t pid, int signal) {
  ::kill(pid, signal);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return status;
}

int wait_program(pid_t pid, double timeout_s) {
  const double end = now_s() + timeout_s;
  int status = 0;
  while (now_s() < end) {
    if (::waitpid(pid, &status, WNOHANG) == pid) return status;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  stop_program(pid, SIGKILL);
  return -1;
}

double summary_value(const std::filesystem::path& log, const std::string& key) {
  std::ifstream in(log);
  std::string line;
  while (std::getline(in, line)) {
    if (line.find("summary:") == std::string::npos) continue;
    const std::size_t at = line.find(" " + key + "=");
    if (at != std::string::npos) return std::stod(line.substr(at + key.size() + 2));
  }
  return -1;
}

namespace {

VmcReceiver* as_receiver(void* data) { return static_cast<VmcReceiver*>(data); }

/// liblo's argument pointers are 4-byte aligned, its lo_arg union 8: copy the bytes out.
float arg_float(const lo_arg* a) {
  float v;
  std::memcpy(&v, static_cast<const void*>(a), sizeof v);
  return v;
}
std::int32_t arg_int(const lo_arg* a) {
  std::int32_t v;
  std::memcpy(&v, static_cast<const void*>(a), sizeof v);
  return v;
}

int on_time(const char*, const char*, lo_arg** argv, int, lo_message, void* data) {
  auto& frames = as_receiver(data)->frames;
  const float t = arg_float(argv[0]);
  ++as_receiver(data)->bundles;
  if (!frames.empty() && frames.back().time_s == t) return 0;  // another bundle of the same frame
  VmcFrame f;
  f.received_s = now_s();
  f.time_s = t;
  frames.push_back(f);
  return 0;
}
int on_ok(const char*, const char*, lo_arg** argv, int, lo_message, void* data) {
  auto& frames = as_receiver(data)->frames;
  if (!frames.empty()) {
    frames.back().loaded = arg_int(argv[0]);
    frames.back().calibration_state = arg_int(argv[1]);
    frames.back().tracking = arg_int(argv[3]);
  }
  return 0;
}
int on_bone(const char*, const char*, lo_arg** argv, int, lo_message, void* data) {
  auto& frames = as_receiver(data)->frames;
  if (frames.empty()) return 0;
  float v[8];
  for (int i = 1; i < 8; ++i) v[i] = arg_float(argv[i]);
  const Vec3 p = live::to_unity_position(Vec3(v[1], v[2], v[3]));
  const Quat q = live::to_unity_rotation(Quat(v[7], v[4], v[5], v[6]));
  frames.back().bones[reinterpret_cast<const char*>(static_cast<const void*>(argv[0]))] = Transform{q.normalized(), p};
  return 0;
}
void on_error(int, const char* message, const char* where) {
  std::fprintf(stderr, "liblo: %s (%s)\n", message, where != nullptr ? where : "");
}

}  // namespace

VmcReceiver::VmcReceiver() {
  lo_server s = lo_server_new(nullptr, on_error);
  REQUIRE(s != nullptr);
  server_ = s;
  port_ = lo_server_get_port(s);
  lo_server_add_method(s, "/VMC/Ext/T", "f", on_time, this);
  lo_server_add_method(s, "/VMC/Ext/OK", "iiii", on_ok, this);
  lo_server_add_method(s, "/VMC/Ext/Bone/Pos", "sfffffff", on_bone, this);
}

int VmcReceiver::pump_until_exit(pid_t pid, double timeout_s) {
  const double end = now_s() + timeout_s;
  int status = 0;
  while (now_s() < end) {
    if (::waitpid(pid, &status, WNOHANG) == pid) {
      pump_until(now_s() + 0.1);  // what is still in the socket
      return status;
    }
    (void)lo_server_recv_noblock(static_cast<lo_server>(server_), 5);
  }
  stop_program(pid, SIGKILL);
  return -1;
}

VmcReceiver::~VmcReceiver() { lo_server_free(static_cast<lo_server>(server_)); }

void VmcReceiver::pump_until(double until_s) {
  while (now_s() < until_s) (void)lo_server_recv_noblock(static_cast<lo_server>(server_), 5);
}

bool positions_of_vmc(const take_check::BodyJoints& joints, const VmcFrame& frame,
                      take_check::PelvisFramePositions* out) {
  std::vector<Transform> world;
  for (std::size_t b = 0; b < joints.bones.size(); ++b) {
    const auto it = frame.bones.find(joints.bones[b]);
    if (it == frame.bones.end()) return false;
    world.push_back(joints.parent[b] < 0 ? it->second : world[static_cast<std::size_t>(joints.parent[b])] * it->second);
  }
  *out = take_check::in_pelvis_frame(world);
  return true;
}

}  // namespace sparsecap::test

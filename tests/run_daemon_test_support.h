// What the `sparsecap run` suites share: child processes (the daemon and the emulator, spawned
// as the programs a crew runs), a VMC receiver on a real liblo server (no server thread: the
// test pumps it), and the accuracy of received poses against the clip the emulator played.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <sys/types.h>

#include "sparsecap/core/math.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/take_check/take_accuracy.h"

namespace sparsecap::test {

/// Monotonic seconds.
double now_s();
/// Starts program args[0] with stdout and stderr into log and stdin from stdin_path (not the
/// test's terminal); returns its pid (REQUIREs success).
pid_t spawn_program(const std::vector<std::string>& args, const std::filesystem::path& log,
                    const std::filesystem::path& stdin_path = "/dev/null");
/// Sends signal and waits; returns the wait status.
int stop_program(pid_t pid, int signal);
/// Waits up to timeout_s for the process to exit by itself; -1 on timeout (then killed).
int wait_program(pid_t pid, double timeout_s);
/// The value of key=NUMBER in the daemon's summary line of log; -1 when absent.
double summary_value(const std::filesystem::path& log, const std::string& key);

/// One received VMC bundle.
struct VmcFrame {
  double received_s = 0.0;  ///< now_s() at arrival
  float time_s = 0.0f;
  int loaded = -1;  ///< /VMC/Ext/OK's first argument (of the frame's last bundle)
  int calibration_state = -1;
  int tracking = -1;
  /// Bone name -> parent-relative transform, converted back to our axes.
  std::map<std::string, Transform> bones;
};

/// A liblo server on a free UDP port collecting /VMC/Ext/* bundles; bundles with the same T
/// (a frame split over several datagrams) make one frame.
class VmcReceiver {
 public:
  VmcReceiver();
  ~VmcReceiver();
  int port() const { return port_; }
  /// Receives until now_s() reaches until_s.
  void pump_until(double until_s);
  /// Receives until process pid exits (its wait status) or timeout_s passes (-1; then killed).
  int pump_until_exit(pid_t pid, double timeout_s);
  std::vector<VmcFrame> frames;
  long bundles = 0;  ///< datagrams received

 private:
  void* server_ = nullptr;
  int port_ = 0;
};

/// Pelvis-frame positions of the body joints (parents first, as take_check::body_joints) from
/// the bones of one frame; false when a bone is missing.
bool positions_of_vmc(const take_check::BodyJoints& joints, const VmcFrame& frame,
                      take_check::PelvisFramePositions* out);

}  // namespace sparsecap::test

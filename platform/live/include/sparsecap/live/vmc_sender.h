// VMC over UDP (../shared/docs/interop.md): one OSC bundle per frame to a "Marionette" receiver,
//   /VMC/Ext/T s, /VMC/Ext/OK 1 calibration_state 0 tracking, /VMC/Ext/Root/Pos, and one
//   /VMC/Ext/Bone/Pos per mapped joint (Unity HumanBodyBones name, parent-relative, Unity axes).
//
// The messages are liblo's: built once by init() with their final type tags, and per frame only
// their float arguments are rewritten in place (lo_message_get_argv) and the bundle serialised by
// liblo into a buffer sized at init (lo_bundle_serialise). liblo's own send calls allocate a
// buffer per message, so the bytes go out through a plain UDP socket (sendto) instead: send()
// allocates nothing. No liblo server or thread is started.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <sys/socket.h>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap::live {

/// VMC calibration_state values.
enum class VmcCalibrationState : int { uncalibrated = 0, waiting = 1, calibrating = 2, calibrated = 3 };

/// The built-in joint -> HumanBodyBones map of the cmu-daz skeleton (interop.md); joints between
/// two mapped joints (lButtock, ...) fold into the child's transform.
std::vector<std::pair<std::string, std::string>> default_vmc_bone_map();

/// Our right-handed Y-up frame to Unity's left-handed one: p' = (x, y, -z); the quaternion
/// (w, x, y, z) -> (w, -x, -y, z). Its own inverse.
Vec3 to_unity_position(const Vec3& p);
Quat to_unity_rotation(const Quat& q);

class VmcSender {
 public:
  VmcSender() = default;
  ~VmcSender();
  VmcSender(const VmcSender&) = delete;
  VmcSender& operator=(const VmcSender&) = delete;

  /// Maps the skeleton's joints to bones (default_vmc_bone_map() with overrides applied in order;
  /// an override to "" drops the joint; joints the skeleton lacks are skipped), builds the
  /// messages and the two bundles (status only; status and pose), resolves host:port and opens
  /// the socket. Allocates. Returns "" or why it failed (no bone mapped, host unknown, socket).
  std::string init(const Skeleton& skeleton, const std::vector<std::pair<std::string, std::string>>& overrides,
                   const std::string& host, int port);

  /// Sends one bundle: T (time_s, seconds since the daemon started: a float keeps ms for days) and OK always, the root and every bone when pose is given (a pose of
  /// the init skeleton). ok, io_error when the socket refused the datagram (counted in
  /// send_errors; the next frame tries again), invalid_argument before init(). Never allocates.
  [[nodiscard]] Result send(double time_s, VmcCalibrationState state, bool tracking_ok, const Pose* pose);

  int bone_count() const { return bone_count_; }
  /// The skeleton joint of bone i and its HumanBodyBones name.
  JointIndex bone_joint(int i) const { return bones_[static_cast<std::size_t>(i)].joint; }
  const char* bone_name(int i) const { return bones_[static_cast<std::size_t>(i)].name.c_str(); }
  std::uint64_t bundles_sent() const { return bundles_sent_; }
  std::uint64_t send_errors() const { return send_errors_; }

 private:
  struct Bone {
    JointIndex joint = -1;
    std::string name;
    /// Joints whose local transforms compose the bone's parent-relative transform, outermost
    /// first (the joints after the nearest mapped ancestor, down to joint).
    std::vector<JointIndex> chain;
    void* message = nullptr;  ///< lo_message
  };
  Result send_bundle(void* bundle, std::size_t length);
  void release();

  std::vector<Bone> bones_;
  int bone_count_ = 0;
  void* time_message_ = nullptr;  ///< lo_message
  void* ok_message_ = nullptr;
  void* root_message_ = nullptr;
  void* status_bundle_ = nullptr;  ///< lo_bundle: T, OK
  void* pose_bundle_ = nullptr;    ///< lo_bundle: T, OK, root, bones
  std::size_t status_length_ = 0, pose_length_ = 0;
  std::vector<std::uint8_t> buffer_;
  int socket_ = -1;
  sockaddr_storage address_{};
  socklen_t address_length_ = 0;
  std::uint64_t bundles_sent_ = 0, send_errors_ = 0;
};

}  // namespace sparsecap::live

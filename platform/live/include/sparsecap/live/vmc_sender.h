// VMC over UDP (../shared/docs/interop.md) to a "Marionette" receiver: per frame
//   /VMC/Ext/T s, /VMC/Ext/OK loaded calibration_state 0 tracking, /VMC/Ext/Root/Pos, and one
//   /VMC/Ext/Bone/Pos per mapped joint (Unity HumanBodyBones name, parent-relative, Unity axes),
// in bundles of at most kVmcMaxBundleBytes, each opening with the frame's T and OK.
//
// The convention of VRM-normalised receivers (EVMC4U, VMC4B): the rest pose is the skeleton's
// T-pose (the database's calibration T-pose, not the skeleton's zero pose), facing +Z in Unity,
// every bone's local rotation the identity in it. So a bone's world rotation is sent relative
// to its T-pose world rotation, G_b = W_b(pose) W_b(T-pose)^-1, its local rotation as
// G_a^-1 G_b (a: the nearest mapped ancestor; Hips: G_b itself), its local position as
// G_a^-1 (P_b - P_a) (Hips: its world position), all mirrored through x = 0 into Unity's axes.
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

/// Largest VMC datagram: under a 1,500-byte Ethernet MTU with room for IP and UDP headers.
inline constexpr std::size_t kVmcMaxBundleBytes = 1400;

/// Our right-handed Y-up +Z-facing frame to Unity's left-handed one, keeping the facing: the
/// mirror through x = 0, p' = (-x, y, z); the quaternion (w, x, y, z) -> (w, x, -y, -z). Its
/// own inverse. (Negating z instead would turn the avatar to face -Z.)
Vec3 to_unity_position(const Vec3& p);
Quat to_unity_rotation(const Quat& q);

class VmcSender {
 public:
  VmcSender() = default;
  ~VmcSender();
  VmcSender(const VmcSender&) = delete;
  VmcSender& operator=(const VmcSender&) = delete;

  /// Maps the skeleton's joints to bones (the family map that fits it, platform/humanoid_bone_map.h: cmu-daz's
  /// default_vmc_bone_map(), cmu-iclone's or cmu-hahne's; with overrides applied in order;
  /// an override to "" drops the joint; joints the skeleton lacks are skipped), takes tpose (a
  /// pose of skeleton: the rest every rotation is sent relative to), builds the messages and
  /// the bundles (status only; the pose split into bundles of at most kVmcMaxBundleBytes),
  /// resolves host:port and opens the socket. Allocates. Returns "" or why it failed (no bone
  /// mapped, a T-pose of another skeleton, host unknown, socket).
  std::string init(const Skeleton& skeleton, const Pose& tpose,
                   const std::vector<std::pair<std::string, std::string>>& overrides, const std::string& host,
                   int port);

  /// Sends one frame: T (time_s, seconds since the daemon started: a float keeps ms for days)
  /// and OK always; with pose (a pose of the init skeleton) the root and every bone too, spread
  /// over pose_bundle_count() bundles that each open with T and OK. OK's loaded is 1 only in
  /// bundles that carry bones. ok, io_error when the socket refused a datagram (counted in
  /// send_errors; the next frame tries again), invalid_argument before init(). Never allocates.
  [[nodiscard]] Result send(double time_s, VmcCalibrationState state, bool tracking_ok, const Pose* pose);

  int bone_count() const { return bone_count_; }
  /// Datagrams a frame with a pose takes.
  int pose_bundle_count() const { return static_cast<int>(pose_bundles_.size()); }
  /// The skeleton joint of bone i and its HumanBodyBones name.
  JointIndex bone_joint(int i) const { return bones_[static_cast<std::size_t>(i)].joint; }
  const char* bone_name(int i) const { return bones_[static_cast<std::size_t>(i)].name.c_str(); }
  std::uint64_t bundles_sent() const { return bundles_sent_; }
  std::uint64_t send_errors() const { return send_errors_; }

 private:
  struct Bone {
    JointIndex joint = -1;
    std::string name;
    int parent = -1;                              ///< index in bones_ of the nearest mapped ancestor, -1 for none
    Quat tpose_world_inverse = Quat::Identity();  ///< W_b(T-pose)^-1
    void* message = nullptr;                      ///< lo_message
  };
  struct Bundle {
    void* bundle = nullptr;  ///< lo_bundle
    std::size_t length = 0;
  };
  Result send_bundle(const Bundle& bundle);
  void release();

  std::vector<Bone> bones_;
  int bone_count_ = 0;
  const Skeleton* skeleton_ = nullptr;
  std::vector<Transform> world_;     ///< per joint, of the frame being sent
  std::vector<Quat> bone_rotation_;  ///< per bone, G_b of the frame being sent
  void* time_message_ = nullptr;     ///< lo_message
  void* ok_message_ = nullptr;
  void* root_message_ = nullptr;
  Bundle status_bundle_;              ///< T, OK
  std::vector<Bundle> pose_bundles_;  ///< T, OK, then the root and the bones, in order
  std::vector<std::uint8_t> buffer_;
  int socket_ = -1;
  sockaddr_storage address_{};
  socklen_t address_length_ = 0;
  std::uint64_t bundles_sent_ = 0, send_errors_ = 0;
};

}  // namespace sparsecap::live

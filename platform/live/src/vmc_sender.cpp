#include "sparsecap/live/vmc_sender.h"

#include <algorithm>
#include <cerrno>
#include <cstring>

#include <lo/lo.h>

#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>
#include "sparsecap/platform/humanoid_bone_map.h"

namespace sparsecap::live {
namespace {

lo_message as_message(void* m) { return static_cast<lo_message>(m); }

/// Writes one 32-bit argument in place. liblo's argument pointers are only 4-byte aligned
/// while its lo_arg union asks for 8, so the bytes are copied rather than a member assigned.
template <class T>
void set_arg(lo_arg* arg, T value) {
  static_assert(sizeof(T) == 4);
  std::memcpy(static_cast<void*>(arg), &value, sizeof value);
}
lo_bundle as_bundle(void* b) { return static_cast<lo_bundle>(b); }

/// Writes a position and a rotation (Unity axes, x y z w) into the float arguments first..first+6.
void set_transform_args(void* message, int first, const Vec3& p, const Quat& q) {
  lo_arg** argv = lo_message_get_argv(as_message(message));
  const Vec3 up = to_unity_position(p);
  const Quat uq = to_unity_rotation(q);
  const float values[7] = {up.x(), up.y(), up.z(), uq.x(), uq.y(), uq.z(), uq.w()};
  for (int i = 0; i < 7; ++i) set_arg(argv[first + i], values[i]);
}

lo_message transform_message(const char* name) {
  lo_message m = lo_message_new();
  lo_message_add_string(m, name);
  for (int i = 0; i < 6; ++i) lo_message_add_float(m, 0.0f);
  lo_message_add_float(m, 1.0f);
  return m;
}

}  // namespace

std::vector<std::pair<std::string, std::string>> default_vmc_bone_map() {
  return platform::family_bone_maps().front().bones;
}

Vec3 to_unity_position(const Vec3& p) { return {-p.x(), p.y(), p.z()}; }
Quat to_unity_rotation(const Quat& q) { return Quat(q.w(), q.x(), -q.y(), -q.z()); }

VmcSender::~VmcSender() { release(); }

void VmcSender::release() {
  // A bundle holds a reference to each of its messages and a copy of each path:
  // lo_bundle_free_recursive drops both, and frees a message with its last reference.
  for (const Bundle& b : pose_bundles_) lo_bundle_free_recursive(as_bundle(b.bundle));
  if (status_bundle_.bundle != nullptr) lo_bundle_free_recursive(as_bundle(status_bundle_.bundle));
  if (socket_ >= 0) ::close(socket_);
  bones_.clear();
  bone_count_ = 0;
  pose_bundles_.clear();
  status_bundle_ = {};
  time_message_ = ok_message_ = root_message_ = nullptr;
  skeleton_ = nullptr;
  socket_ = -1;
}

std::string VmcSender::init(const Skeleton& skeleton, const Pose& tpose,
                            const std::vector<std::pair<std::string, std::string>>& overrides, const std::string& host,
                            int port) {
  release();
  if (tpose.joint_count != skeleton.joint_count()) return "the VMC rest T-pose is not a pose of the skeleton";
  std::vector<std::pair<std::string, std::string>> map = platform::bone_map_for(skeleton).bones;
  for (const auto& [joint, bone] : overrides) {
    bool replaced = false;
    for (auto& entry : map) {
      if (entry.first == joint) {
        entry.second = bone;
        replaced = true;
      }
    }
    if (!replaced) map.emplace_back(joint, bone);
  }
  // World rotations of the T-pose (parents come before their children).
  std::vector<Quat> tpose_world(static_cast<std::size_t>(skeleton.joint_count()));
  for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {
    const Quat local = tpose.local_rotations[static_cast<std::size_t>(j)].normalized();
    tpose_world[static_cast<std::size_t>(j)] =
        skeleton.parent(j) < 0 ? local
                               : (tpose_world[static_cast<std::size_t>(skeleton.parent(j))] * local).normalized();
  }
  std::vector<int> bone_of_joint(static_cast<std::size_t>(skeleton.joint_count()), -1);
  for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {  // skeleton order: parents first
    for (const auto& [joint, bone] : map) {
      if (bone.empty() || skeleton.name(j) != joint) continue;
      Bone b;
      b.joint = j;
      b.name = bone;
      for (JointIndex a = skeleton.parent(j); a >= 0 && b.parent < 0; a = skeleton.parent(a)) {
        b.parent = bone_of_joint[static_cast<std::size_t>(a)];
      }
      b.tpose_world_inverse = tpose_world[static_cast<std::size_t>(j)].conjugate();
      bone_of_joint[static_cast<std::size_t>(j)] = static_cast<int>(bones_.size());
      bones_.push_back(std::move(b));
      break;
    }
  }
  if (bones_.empty()) return "no joint of the skeleton maps to a VMC bone (set [vmc.bones] in the config file)";
  bone_count_ = static_cast<int>(bones_.size());
  skeleton_ = &skeleton;
  world_.assign(static_cast<std::size_t>(skeleton.joint_count()), Transform{});
  bone_rotation_.assign(bones_.size(), Quat::Identity());

  time_message_ = lo_message_new();
  lo_message_add_float(as_message(time_message_), 0.0f);
  ok_message_ = lo_message_new();
  for (int v : {0, 0, 0, 1}) lo_message_add_int32(as_message(ok_message_), v);
  root_message_ = transform_message("root");
  for (Bone& b : bones_) b.message = transform_message(b.name.c_str());
  // Cache the argument arrays now (liblo allocates them at the first lo_message_get_argv).
  for (void* m : {time_message_, ok_message_, root_message_}) (void)lo_message_get_argv(as_message(m));
  for (Bone& b : bones_) (void)lo_message_get_argv(as_message(b.message));

  const auto new_bundle = [this] {
    // LO_TT_IMMEDIATE's value ({0, 1}), spelled without the macro's C compound literal.
    lo_bundle bundle = lo_bundle_new(lo_timetag{0U, 1U});
    lo_bundle_add_message(bundle, "/VMC/Ext/T", as_message(time_message_));
    lo_bundle_add_message(bundle, "/VMC/Ext/OK", as_message(ok_message_));
    return bundle;
  };
  status_bundle_.bundle = new_bundle();
  status_bundle_.length = lo_bundle_length(as_bundle(status_bundle_.bundle));
  // The root, then the bones in skeleton order, packed greedily into bundles that stay within
  // kVmcMaxBundleBytes; every bundle opens with T and OK.
  std::vector<std::pair<const char*, void*>> pose_messages = {{"/VMC/Ext/Root/Pos", root_message_}};
  for (Bone& b : bones_) pose_messages.emplace_back("/VMC/Ext/Bone/Pos", b.message);
  lo_bundle current = nullptr;
  std::size_t in_current = 0;
  for (const auto& [path, message] : pose_messages) {
    if (current == nullptr) current = new_bundle();
    // A message costs its length and a 4-byte size in the bundle.
    const std::size_t cost = lo_message_length(as_message(message), path) + 4;
    if (in_current > 0 && lo_bundle_length(current) + cost > kVmcMaxBundleBytes) {
      pose_bundles_.push_back({current, lo_bundle_length(current)});
      current = new_bundle();
      in_current = 0;
    }
    lo_bundle_add_message(current, path, as_message(message));
    ++in_current;
  }
  pose_bundles_.push_back({current, lo_bundle_length(current)});
  std::size_t longest = status_bundle_.length;
  for (const Bundle& b : pose_bundles_) longest = std::max(longest, b.length);
  if (longest > kVmcMaxBundleBytes)
    return "a VMC bone message does not fit a bundle of " + std::to_string(kVmcMaxBundleBytes) + " bytes";
  buffer_.assign(longest + 64, 0);

  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* found = nullptr;
  const std::string service = std::to_string(port);
  if (const int e = ::getaddrinfo(host.c_str(), service.c_str(), &hints, &found); e != 0 || found == nullptr) {
    return "VMC target " + host + ":" + service + ": " + ::gai_strerror(e);
  }
  socket_ = ::socket(found->ai_family, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (socket_ < 0 || found->ai_addrlen > sizeof address_) {
    ::freeaddrinfo(found);
    return std::string("VMC socket: ") + std::strerror(errno);
  }
  std::memcpy(&address_, found->ai_addr, found->ai_addrlen);
  address_length_ = found->ai_addrlen;
  ::freeaddrinfo(found);
  return "";
}

Result VmcSender::send(double time_s, VmcCalibrationState state, bool tracking_ok, const Pose* pose) {
  if (socket_ < 0) return Result::invalid_argument;
  set_arg(lo_message_get_argv(as_message(time_message_))[0], static_cast<float>(time_s));
  lo_arg** ok = lo_message_get_argv(as_message(ok_message_));
  set_arg(ok[0], static_cast<std::int32_t>(pose != nullptr ? 1 : 0));  // loaded: bones are being sent
  set_arg(ok[1], static_cast<std::int32_t>(state));
  set_arg(ok[3], static_cast<std::int32_t>(tracking_ok ? 1 : 0));
  if (pose == nullptr) return send_bundle(status_bundle_);
  set_transform_args(root_message_, 1, Vec3::Zero(), Quat::Identity());
  for (JointIndex j = 0; j < skeleton_->joint_count(); ++j) {
    const JointIndex parent = skeleton_->parent(j);
    const Transform local{pose->local_rotations[static_cast<std::size_t>(j)].normalized(),
                          pose->local_translations[static_cast<std::size_t>(j)]};
    world_[static_cast<std::size_t>(j)] = parent < 0 ? local : world_[static_cast<std::size_t>(parent)] * local;
  }
  for (std::size_t i = 0; i < bones_.size(); ++i) {
    const Bone& b = bones_[i];
    const Transform& world = world_[static_cast<std::size_t>(b.joint)];
    bone_rotation_[i] = (world.rotation * b.tpose_world_inverse).normalized();  // G_b
    if (b.parent < 0) {
      set_transform_args(b.message, 1, world.translation, bone_rotation_[i]);
    } else {
      const Quat parent_inverse = bone_rotation_[static_cast<std::size_t>(b.parent)].conjugate();
      const Vec3 parent_position =
          world_[static_cast<std::size_t>(bones_[static_cast<std::size_t>(b.parent)].joint)].translation;
      set_transform_args(b.message, 1, parent_inverse * (world.translation - parent_position),
                         (parent_inverse * bone_rotation_[i]).normalized());
    }
  }
  Result result = Result::ok;
  for (const Bundle& b : pose_bundles_) {
    if (const Result r = send_bundle(b); r != Result::ok) result = r;
  }
  return result;
}

Result VmcSender::send_bundle(const Bundle& bundle) {
  std::size_t size = buffer_.size();
  if (bundle.length > buffer_.size() ||
      lo_bundle_serialise(as_bundle(bundle.bundle), buffer_.data(), &size) == nullptr) {
    ++send_errors_;
    return Result::io_error;
  }
  const ssize_t sent = ::sendto(socket_, buffer_.data(), size, MSG_DONTWAIT,
                                reinterpret_cast<const sockaddr*>(&address_), address_length_);
  if (sent != static_cast<ssize_t>(size)) {
    ++send_errors_;
    return Result::io_error;
  }
  ++bundles_sent_;
  return Result::ok;
}

}  // namespace sparsecap::live

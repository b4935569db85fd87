#include "sparsecap/live/vmc_sender.h"

#include <cerrno>
#include <cstring>

#include <lo/lo.h>
#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>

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
  return {{"hip", "Hips"},           {"abdomen", "Spine"},         {"chest", "Chest"},
          {"neck", "Neck"},          {"head", "Head"},             {"lCollar", "LeftShoulder"},
          {"lShldr", "LeftUpperArm"}, {"lForeArm", "LeftLowerArm"}, {"lHand", "LeftHand"},
          {"rCollar", "RightShoulder"}, {"rShldr", "RightUpperArm"}, {"rForeArm", "RightLowerArm"},
          {"rHand", "RightHand"},    {"lThigh", "LeftUpperLeg"},   {"lShin", "LeftLowerLeg"},
          {"lFoot", "LeftFoot"},     {"rThigh", "RightUpperLeg"},  {"rShin", "RightLowerLeg"},
          {"rFoot", "RightFoot"}};
}

Vec3 to_unity_position(const Vec3& p) { return {p.x(), p.y(), -p.z()}; }
Quat to_unity_rotation(const Quat& q) { return Quat(q.w(), -q.x(), -q.y(), q.z()); }

VmcSender::~VmcSender() { release(); }

void VmcSender::release() {
  // A bundle holds a reference to each of its messages and a copy of each path:
  // lo_bundle_free_recursive drops both, and frees a message with its last reference.
  for (void* bundle : {pose_bundle_, status_bundle_}) {
    if (bundle != nullptr) lo_bundle_free_recursive(as_bundle(bundle));
  }
  if (socket_ >= 0) ::close(socket_);
  bones_.clear();
  bone_count_ = 0;
  pose_bundle_ = status_bundle_ = time_message_ = ok_message_ = root_message_ = nullptr;
  socket_ = -1;
}

std::string VmcSender::init(const Skeleton& skeleton, const std::vector<std::pair<std::string, std::string>>& overrides,
                            const std::string& host, int port) {
  release();
  std::vector<std::pair<std::string, std::string>> map = default_vmc_bone_map();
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
  std::vector<int> bone_of_joint(static_cast<std::size_t>(skeleton.joint_count()), -1);
  for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {  // skeleton order: parents first
    for (const auto& [joint, bone] : map) {
      if (bone.empty() || skeleton.name(j) != joint) continue;
      Bone b;
      b.joint = j;
      b.name = bone;
      for (JointIndex a = j; a >= 0 && (a == j || bone_of_joint[static_cast<std::size_t>(a)] < 0); a = skeleton.parent(a)) {
        b.chain.insert(b.chain.begin(), a);
      }
      bone_of_joint[static_cast<std::size_t>(j)] = static_cast<int>(bones_.size());
      bones_.push_back(std::move(b));
      break;
    }
  }
  if (bones_.empty()) return "no joint of the skeleton maps to a VMC bone (set [vmc.bones] in the config file)";
  bone_count_ = static_cast<int>(bones_.size());

  time_message_ = lo_message_new();
  lo_message_add_float(as_message(time_message_), 0.0f);
  ok_message_ = lo_message_new();
  for (int v : {1, 0, 0, 1}) lo_message_add_int32(as_message(ok_message_), v);
  root_message_ = transform_message("root");
  for (Bone& b : bones_) b.message = transform_message(b.name.c_str());
  // Cache the argument arrays now (liblo allocates them at the first lo_message_get_argv).
  for (void* m : {time_message_, ok_message_, root_message_}) (void)lo_message_get_argv(as_message(m));
  for (Bone& b : bones_) (void)lo_message_get_argv(as_message(b.message));

  status_bundle_ = lo_bundle_new(LO_TT_IMMEDIATE);
  pose_bundle_ = lo_bundle_new(LO_TT_IMMEDIATE);
  for (void* bundle : {status_bundle_, pose_bundle_}) {
    lo_bundle_add_message(as_bundle(bundle), "/VMC/Ext/T", as_message(time_message_));
    lo_bundle_add_message(as_bundle(bundle), "/VMC/Ext/OK", as_message(ok_message_));
  }
  lo_bundle_add_message(as_bundle(pose_bundle_), "/VMC/Ext/Root/Pos", as_message(root_message_));
  for (Bone& b : bones_) lo_bundle_add_message(as_bundle(pose_bundle_), "/VMC/Ext/Bone/Pos", as_message(b.message));
  status_length_ = lo_bundle_length(as_bundle(status_bundle_));
  pose_length_ = lo_bundle_length(as_bundle(pose_bundle_));
  buffer_.assign(pose_length_ + 64, 0);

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
  set_arg(ok[1], static_cast<std::int32_t>(state));
  set_arg(ok[3], static_cast<std::int32_t>(tracking_ok ? 1 : 0));
  if (pose == nullptr) return send_bundle(status_bundle_, status_length_);
  set_transform_args(root_message_, 1, Vec3::Zero(), Quat::Identity());
  for (const Bone& b : bones_) {
    Transform t = pose->local(b.chain.front());
    for (std::size_t i = 1; i < b.chain.size(); ++i) t = t * pose->local(b.chain[i]);
    set_transform_args(b.message, 1, t.translation, t.rotation);
  }
  return send_bundle(pose_bundle_, pose_length_);
}

Result VmcSender::send_bundle(void* bundle, std::size_t length) {
  std::size_t size = buffer_.size();
  if (length > buffer_.size() || lo_bundle_serialise(as_bundle(bundle), buffer_.data(), &size) == nullptr) {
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

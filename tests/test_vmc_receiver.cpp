// The VMC stream as a VRM receiver applies it (../shared/docs/interop.md): EVMC4U assigns each
// /VMC/Ext/Bone/Pos rotation to the localRotation of its humanoid's bone, a humanoid standing in
// a T-pose facing +Z in Unity with every local rotation the identity at rest, and with its own
// bone lengths. The stream of a cmu-daz clip, received from a real UDP socket and decoded from
// the OSC bytes, must point that humanoid's bones where the clip's bones point (converted to
// Unity), within 1 degree; the same stream turned by 180 degrees about the vertical must not.
#include <doctest/doctest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/live/vmc_sender.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"
#include "test_support.h"

namespace sparsecap {
namespace {

// --- OSC decoding (the 1.0 spec: big-endian, strings NUL-padded to 4 bytes) ------------------

struct OscMessage {
  std::string path, types;
  std::vector<float> floats;
  std::vector<std::int32_t> ints;
  std::vector<std::string> strings;
};

std::uint32_t be32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
}

bool osc_string(const std::uint8_t* data, std::size_t size, std::size_t* at, std::string* out) {
  const std::size_t start = *at;
  std::size_t end = start;
  while (end < size && data[end] != 0) ++end;
  if (end >= size) return false;
  out->assign(reinterpret_cast<const char*>(data + start), end - start);
  *at = (end + 4) & ~std::size_t{3};
  return *at <= size;
}

bool osc_message(const std::uint8_t* data, std::size_t size, OscMessage* out) {
  std::size_t at = 0;
  if (!osc_string(data, size, &at, &out->path) || !osc_string(data, size, &at, &out->types)) return false;
  if (out->types.empty() || out->types[0] != ',') return false;
  for (const char t : out->types.substr(1)) {
    if (t == 's') {
      std::string s;
      if (!osc_string(data, size, &at, &s)) return false;
      out->strings.push_back(s);
    } else if (t == 'f' || t == 'i') {
      if (at + 4 > size) return false;
      const std::uint32_t bits = be32(data + at);
      at += 4;
      if (t == 'i') {
        out->ints.push_back(static_cast<std::int32_t>(bits));
      } else {
        float f;
        std::memcpy(&f, &bits, 4);
        out->floats.push_back(f);
      }
    } else {
      return false;
    }
  }
  return at == size;
}

bool osc_bundle(const std::uint8_t* data, std::size_t size, std::vector<OscMessage>* out) {
  if (size < 16 || std::memcmp(data, "#bundle\0", 8) != 0) return false;
  std::size_t at = 16;  // tag and time tag
  while (at < size) {
    if (at + 4 > size) return false;
    const std::size_t n = be32(data + at);
    at += 4;
    if (n > size - at || n % 4 != 0) return false;
    OscMessage m;
    if (!osc_message(data + at, n, &m)) return false;
    out->push_back(m);
    at += n;
  }
  return true;
}

/// A UDP socket on 127.0.0.1 collecting the datagrams of one frame.
struct UdpReceiver {
  int fd = -1;
  int port = 0;
  UdpReceiver() {
    fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    REQUIRE(fd >= 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    socklen_t length = sizeof a;
    REQUIRE(::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &length) == 0);
    port = ntohs(a.sin_port);
  }
  ~UdpReceiver() { ::close(fd); }
  /// Datagrams until none arrives for timeout_ms.
  std::vector<std::vector<std::uint8_t>> receive(int timeout_ms = 200) {
    std::vector<std::vector<std::uint8_t>> out;
    for (;;) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, timeout_ms) <= 0) return out;
      std::vector<std::uint8_t> d(65536);
      const ssize_t n = ::recv(fd, d.data(), d.size(), 0);
      if (n <= 0) return out;
      d.resize(static_cast<std::size_t>(n));
      out.push_back(std::move(d));
      timeout_ms = 20;
    }
  }
};

// --- The receiver's humanoid -----------------------------------------------------------------

/// HumanBodyBones of the stream and their parents in a Unity humanoid.
const std::vector<std::pair<std::string, std::string>> kHumanoid = {
    {"Hips", ""},
    {"Spine", "Hips"},
    {"Chest", "Spine"},
    {"Neck", "Chest"},
    {"Head", "Neck"},
    {"LeftShoulder", "Chest"},
    {"LeftUpperArm", "LeftShoulder"},
    {"LeftLowerArm", "LeftUpperArm"},
    {"LeftHand", "LeftLowerArm"},
    {"RightShoulder", "Chest"},
    {"RightUpperArm", "RightShoulder"},
    {"RightLowerArm", "RightUpperArm"},
    {"RightHand", "RightLowerArm"},
    {"LeftUpperLeg", "Hips"},
    {"LeftLowerLeg", "LeftUpperLeg"},
    {"LeftFoot", "LeftLowerLeg"},
    {"RightUpperLeg", "Hips"},
    {"RightLowerLeg", "RightUpperLeg"},
    {"RightFoot", "RightLowerLeg"},
};

/// The receiver's side, in Unity coordinates: our right-handed +Z-facing model frame mirrored
/// through x = 0 (interop.md), so a humanoid facing +Z in Unity stands like our T-pose.
Vec3 unity(const Vec3& p) { return {-p.x(), p.y(), p.z()}; }

float angle_deg(const Vec3& a, const Vec3& b) {
  const float c = a.normalized().dot(b.normalized());
  return radians_to_degrees(std::acos(std::clamp(c, -1.0f, 1.0f)));
}

/// One bone direction the check compares: from bone `from` towards `to` (a child bone directly
/// below it in the skeleton) or towards the joint's first child or End Site (to = "").
struct Segment {
  std::string from, to;
  JointIndex joint = kNoJoint, tip_joint = kNoJoint;  ///< skeleton joints of from and of the tip (kNoJoint: End Site)
  Vec3 rest = Vec3::Zero();  ///< the receiver's own rest vector, parent-bone frame = world at rest
};

struct Fixture {
  tools::BvhClip clip;
  Skeleton skeleton;
  Pose tpose;
  std::map<std::string, JointIndex> joint_of;  ///< HumanBodyBones -> skeleton joint
  std::map<std::string, Vec3> rest_local;      ///< receiver's rest localPosition of each bone (own lengths)
  std::vector<Segment> segments;

  Fixture() {
    const tools::BvhReadResult r = tools::read_bvh_file(test::mocap_dir() / "cmu-daz/088/88_11.bvh");
    REQUIRE(r.ok());
    clip = r.clip;
    REQUIRE(tools::bvh_to_skeleton(clip, 0.01f, skeleton) == Result::ok);
    REQUIRE(tools::bvh_frame_to_pose(clip, 0, 0.01f, tpose) == Result::ok);  // frame 0: the T-pose (clips.tsv)
    for (const auto& [joint, bone] : live::default_vmc_bone_map()) joint_of[bone] = skeleton.find(joint);
    const std::vector<Transform> world = world_of(tpose);
    // Own bone lengths: each rest offset scaled by its own factor (0.8 to 1.25).
    int k = 0;
    for (const auto& [bone, parent] : kHumanoid) {
      const float own = 0.8f + 0.45f * static_cast<float>((k++ * 7) % 10) / 9.0f;
      const Vec3 offset =
          parent.empty() ? Vec3(0.0f, 1.0f, 0.0f)
                         : unity(world[idx(joint_of[bone])].translation - world[idx(joint_of[parent])].translation);
      rest_local[bone] = own * offset;
    }
    for (const auto& [bone, parent] : kHumanoid) {
      bool has_child = false;
      for (const auto& [child, child_parent] : kHumanoid) {
        if (child_parent != bone) continue;
        has_child = true;
        if (skeleton.parent(joint_of[child]) != joint_of[bone]) continue;  // Hips -> thighs: lButtock between
        segments.push_back({bone, child, joint_of[bone], joint_of[child], rest_local[child]});
      }
      if (has_child) continue;
      // A leaf (Head, hands, feet): towards its first child joint, or its End Site.
      const JointIndex j = joint_of[bone];
      Segment s{bone, "", j, kNoJoint, Vec3::Zero()};
      for (JointIndex c = j + 1; c < skeleton.joint_count() && s.tip_joint == kNoJoint; ++c) {
        if (skeleton.parent(c) == j) s.tip_joint = c;
      }
      REQUIRE((s.tip_joint != kNoJoint || skeleton.has_end_site(j)));
      s.rest = 0.9f * unity(tip(world, s) - world[idx(j)].translation);
      segments.push_back(s);
    }
    REQUIRE(segments.size() >= 18);
  }
  static std::size_t idx(JointIndex j) { return static_cast<std::size_t>(j); }
  std::vector<Transform> world_of(const Pose& pose) const {
    std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
    const ForwardKinematicsJob fk{&skeleton, &pose, world};
    REQUIRE(fk.run() == Result::ok);
    return world;
  }
  Vec3 tip(const std::vector<Transform>& world, const Segment& s) const {
    if (s.tip_joint != kNoJoint) return world[idx(s.tip_joint)].translation;
    return world[idx(s.joint)] * skeleton.end_site_offset(s.joint);
  }
};

/// The world rotations a receiver gets from one frame's local rotations (Unity's values, the
/// quaternion algebra is the same): R_b = R_parent(b) * localRotation_b; turn_rad turns the
/// whole avatar about the vertical (a stream facing the other way).
std::map<std::string, Quat> receiver_world(const std::map<std::string, Quat>& local, float turn_rad) {
  std::map<std::string, Quat> world;
  for (const auto& [bone, parent] : kHumanoid) {
    const Quat q = local.at(bone);
    world[bone] = parent.empty() ? Quat(Eigen::AngleAxisf(turn_rad, Vec3::UnitY())) * q : world[parent] * q;
  }
  return world;
}

}  // namespace

TEST_CASE("VMC applied as EVMC4U applies it: the humanoid's bones point where the take's do, within 1 degree") {
  const Fixture fx;
  UdpReceiver receiver;
  live::VmcSender sender;
  REQUIRE(sender.init(fx.skeleton, fx.tpose, {}, "127.0.0.1", receiver.port) == "");
  REQUIRE(sender.bone_count() == 19);
  CHECK(sender.pose_bundle_count() >= 2);  // 19 bones do not fit 1,400 bytes

  // Before a pose: one bundle, T and OK, loaded 0.
  REQUIRE(sender.send(0.5, live::VmcCalibrationState::waiting, false, nullptr) == Result::ok);
  {
    const auto datagrams = receiver.receive();
    REQUIRE(datagrams.size() == 1);
    std::vector<OscMessage> m;
    REQUIRE(osc_bundle(datagrams[0].data(), datagrams[0].size(), &m));
    REQUIRE(m.size() == 2);
    CHECK(m[1].path == "/VMC/Ext/OK");
    CHECK(m[1].ints == std::vector<std::int32_t>{0, 1, 0, 0});
  }

  // For the record: a humanoid with a canonical T-pose of its own (arms along x, legs and spine
  // vertical) instead of the database's shows the difference of the two T-poses.
  const std::map<std::pair<std::string, std::string>, Vec3> canonical = {
      {{"LeftUpperArm", "LeftLowerArm"}, Vec3(-1, 0, 0)},
      {{"LeftLowerArm", "LeftHand"}, Vec3(-1, 0, 0)},
      {{"RightUpperArm", "RightLowerArm"}, Vec3(1, 0, 0)},
      {{"RightLowerArm", "RightHand"}, Vec3(1, 0, 0)},
      {{"LeftUpperLeg", "LeftLowerLeg"}, Vec3(0, -1, 0)},
      {{"LeftLowerLeg", "LeftFoot"}, Vec3(0, -1, 0)},
      {{"RightUpperLeg", "RightLowerLeg"}, Vec3(0, -1, 0)},
      {{"RightLowerLeg", "RightFoot"}, Vec3(0, -1, 0)},
      {{"Spine", "Chest"}, Vec3(0, 1, 0)},
      {{"Chest", "Neck"}, Vec3(0, 1, 0)},
      {{"Neck", "Head"}, Vec3(0, 1, 0)}};
  double canonical_sum = 0.0;
  int canonical_count = 0;
  // And the stream as it was before the convention: each bone's zero-pose-relative local
  // rotation (its skeleton chain from the nearest mapped ancestor), z negated: it must fail.
  double old_sum = 0.0;
  double worst = 0.0, sum = 0.0, turned_sum = 0.0, turned_worst = 0.0;
  int count = 0;
  std::size_t largest = 0;
  for (int f = 1; f < fx.clip.frame_count; f += 13) {
    Pose pose;
    REQUIRE(tools::bvh_frame_to_pose(fx.clip, f, 0.01f, pose) == Result::ok);
    const float t = 1.0f + static_cast<float>(f) / 60.0f;
    REQUIRE(sender.send(t, live::VmcCalibrationState::calibrated, true, &pose) == Result::ok);
    std::map<std::string, Quat> local;
    const auto datagrams = receiver.receive();
    REQUIRE(static_cast<int>(datagrams.size()) == sender.pose_bundle_count());
    for (const auto& d : datagrams) {
      largest = std::max(largest, d.size());
      CHECK(d.size() <= live::kVmcMaxBundleBytes);
      std::vector<OscMessage> messages;
      REQUIRE(osc_bundle(d.data(), d.size(), &messages));
      // Every bundle opens with the frame's T and OK (loaded: bones are being sent).
      REQUIRE(messages.size() >= 3);
      CHECK(messages[0].path == "/VMC/Ext/T");
      CHECK(messages[0].floats == std::vector<float>{t});
      CHECK(messages[1].path == "/VMC/Ext/OK");
      CHECK(messages[1].ints == std::vector<std::int32_t>{1, 3, 0, 1});
      for (std::size_t i = 2; i < messages.size(); ++i) {
        const OscMessage& m = messages[i];
        REQUIRE(m.types == ",sfffffff");
        if (m.path == "/VMC/Ext/Root/Pos") continue;
        REQUIRE(m.path == "/VMC/Ext/Bone/Pos");
        const auto& v = m.floats;
        local[m.strings[0]] = Quat(v[6], v[3], v[4], v[5]).normalized();  // sent x y z w
      }
    }
    REQUIRE(local.size() == 19);
    const std::vector<Transform> world = fx.world_of(pose);
    const std::map<std::string, Quat> r = receiver_world(local, 0.0f);
    const std::map<std::string, Quat> turned = receiver_world(local, kPi);
    std::map<std::string, Quat> old_local;
    for (const auto& [bone, parent] : kHumanoid) {
      Quat q = Quat::Identity();
      const JointIndex stop = parent.empty() ? kNoJoint : fx.joint_of.at(parent);
      for (JointIndex j = fx.joint_of.at(bone); j != stop; j = fx.skeleton.parent(j))
        q = pose.local_rotations[Fixture::idx(j)] * q;
      old_local[bone] = Quat(q.w(), -q.x(), -q.y(), q.z());
    }
    const std::map<std::string, Quat> old = receiver_world(old_local, 0.0f);
    for (const Segment& s : fx.segments) {
      const Vec3 take = unity(fx.tip(world, s) - world[Fixture::idx(s.joint)].translation);
      const float error = angle_deg(r.at(s.from) * s.rest, take);
      const float turned_error = angle_deg(turned.at(s.from) * s.rest, take);
      worst = std::max(worst, double{error});
      turned_worst = std::max(turned_worst, double{turned_error});
      sum += error;
      turned_sum += turned_error;
      ++count;
      old_sum += angle_deg(old.at(s.from) * s.rest, take);
      if (const auto c = canonical.find({s.from, s.to}); c != canonical.end()) {
        canonical_sum += angle_deg(r.at(s.from) * c->second, take);
        ++canonical_count;
      }
    }
  }
  REQUIRE(count > 1000);
  MESSAGE("bone directions of the receiver's humanoid against the take's (Unity axes), "
          << count << " bone-frames: mean " << sum / count << " deg, max " << worst
          << " deg; the stream turned by 180 deg: mean " << turned_sum / count << " deg, max " << turned_worst
          << " deg; largest datagram " << largest << " bytes; limb bones "
          << "on a canonical T-pose humanoid: mean " << canonical_sum / canonical_count << " deg; "
          << "the former stream (zero-pose rotations, z "
          << "negated): mean " << old_sum / count << " deg");
  CHECK(worst < 1.0);
  CHECK(turned_worst > 1.0);  // a stream facing the other way fails the same check
  CHECK(turned_sum / count > 30.0);
  CHECK(old_sum / count > 30.0);  // and so does the stream before this convention
}

}  // namespace sparsecap

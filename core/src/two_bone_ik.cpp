#include "sparsecap/core/two_bone_ik.h"

#include <algorithm>
#include <cmath>

#include "sparsecap/core/forward_kinematics.h"

namespace sparsecap {

namespace {

// Lengths below this are treated as zero, metres.
constexpr float kTinyLength = 1e-7f;
// A bone shorter than this fraction of the chain cannot bend the chain: the chain is rigid.
constexpr float kTinyBoneFraction = 1e-4f;
// A direction whose perpendicular part is below this fraction of its length has no side.
constexpr float kTinySide = 1e-4f;
// Sine of the bend angle below which a chain counts as straight (or fully folded).
constexpr float kStraightSine = 1e-5f;
// Shortest distance the solve aims for, as a fraction of l1 + l2: keeps the root-target axis
// defined when the target sits on the root joint.
constexpr float kMinReachFraction = 1e-3f;

std::size_t at(JointIndex j) { return static_cast<std::size_t>(j); }

bool is_finite(float x) { return std::isfinite(x); }
bool is_finite(const Vec3& v) { return is_finite(v.x()) && is_finite(v.y()) && is_finite(v.z()); }
bool is_finite(const Quat& q) { return is_finite(q.w()) && is_finite(q.x()) && is_finite(q.y()) && is_finite(q.z()); }

bool is_proper_ancestor(const Skeleton& skeleton, JointIndex ancestor, JointIndex j) {
  // Parents precede children, so the walk ends.
  for (JointIndex p = skeleton.parent(j); p != kNoJoint; p = skeleton.parent(p)) {
    if (p == ancestor) return true;
  }
  return false;
}

bool options_in_range(const TwoBoneIkOptions& o) {
  return is_finite(o.max_reach) && o.max_reach > 0.0f && o.max_reach <= 1.0f && is_finite(o.soften_start) &&
         o.soften_start > 0.0f && is_finite(o.pole) && is_finite(o.fallback_pole_in_parent) &&
         is_finite(o.reached_tolerance_m) && o.reached_tolerance_m >= 0.0f &&
         (o.swivel == SwivelSource::kKeepCurrent || o.swivel == SwivelSource::kPoleDirection ||
          o.swivel == SwivelSource::kPolePoint);
}

bool validate_limb(const Skeleton* skeleton, const Pose* pose, std::size_t world_size, const LimbChain& chain,
                   const Vec3& position, const Quat& rotation, const TwoBoneIkOptions& options) {
  if (skeleton == nullptr || pose == nullptr) return false;
  if (pose->joint_count != skeleton->joint_count()) return false;
  if (world_size < static_cast<std::size_t>(skeleton->joint_count())) return false;
  if (!is_valid_limb_chain(*skeleton, chain)) return false;
  if (!is_finite(position) || !is_finite(rotation) || !(rotation.norm() > 1e-6f)) return false;
  return options_in_range(options);
}

// The unit direction of v's part perpendicular to the unit axis u, when v has one.
bool side_of(const Vec3& v, const Vec3& u, Vec3* out_side) {
  const Vec3 p = v - u * u.dot(v);
  const float len = p.norm();
  if (!(len > kTinySide * v.norm()) || !(len > kTinyLength)) return false;
  *out_side = p / len;
  return true;
}

// A unit vector perpendicular to the unit vector u: u crossed with the axis of `frame` least
// aligned with u. Deterministic for a given frame.
Vec3 any_perpendicular(const Vec3& u, const Quat& frame) {
  const Vec3 local = (frame.conjugate() * u).cwiseAbs();
  int axis = 0;
  if (local.y() < local[axis]) axis = 1;
  if (local.z() < local[axis]) axis = 2;
  return u.cross(frame * Vec3::Unit(axis)).normalized();
}

// A rotation taking the unit vector from onto the unit vector to. For angles up to 90 degrees it
// is the shortest arc; beyond, it is a half turn about half_turn_axis (made perpendicular to
// from) followed by the shortest arc from -from, which maps from onto to to full precision where
// the shortest arc's axis (from x to) is ill-conditioned.
Quat arc_between(const Vec3& from, const Vec3& to, const Vec3& half_turn_axis) {
  auto shortest = [](const Vec3& f, const Vec3& t) {
    const Vec3 axis = f.cross(t);
    return Quat(1.0f + f.dot(t), axis.x(), axis.y(), axis.z()).normalized();
  };
  if (from.dot(to) >= 0.0f) return shortest(from, to);
  Vec3 k;
  if (!side_of(half_turn_axis, from, &k)) k = any_perpendicular(from, Quat::Identity());
  const Quat half_turn(0.0f, k.x(), k.y(), k.z());
  return (shortest(-from, to) * half_turn).normalized();
}

// Where the chain bends in its rest pose (identity local rotations), as a unit direction in the
// root joint's frame, perpendicular to the rest root-end axis; false for a straight rest chain.
bool rest_bend_direction(const Skeleton& skeleton, const LimbChain& chain, Vec3* out_direction) {
  Vec3 mid = Vec3::Zero();
  for (JointIndex j = chain.mid; j != chain.root; j = skeleton.parent(j)) mid += skeleton.rest_offset(j);
  Vec3 end = mid;
  for (JointIndex j = chain.end; j != chain.mid; j = skeleton.parent(j)) end += skeleton.rest_offset(j);
  const float len = end.norm();
  if (!(len > kTinyLength)) return false;
  return side_of(mid, end / len, out_direction);
}

}  // namespace

Result limb_chain_from_end(const Skeleton& skeleton, JointIndex end, LimbChain* out_chain) {
  if (out_chain == nullptr || end < 0 || end >= skeleton.joint_count()) return Result::invalid_argument;
  const JointIndex mid = skeleton.parent(end);
  if (mid == kNoJoint) return Result::bad_hierarchy;
  const JointIndex root = skeleton.parent(mid);
  if (root == kNoJoint) return Result::bad_hierarchy;
  *out_chain = LimbChain{root, mid, end};
  return Result::ok;
}

Result limb_chain_from_end(const Skeleton& skeleton, std::string_view end_name, LimbChain* out_chain) {
  if (out_chain == nullptr) return Result::invalid_argument;
  const JointIndex end = skeleton.find(end_name);
  if (end == kNoJoint) return Result::not_found;
  return limb_chain_from_end(skeleton, end, out_chain);
}

bool is_valid_limb_chain(const Skeleton& skeleton, const LimbChain& chain) {
  const int n = skeleton.joint_count();
  for (JointIndex j : {chain.root, chain.mid, chain.end}) {
    if (j < 0 || j >= n) return false;
  }
  return is_proper_ancestor(skeleton, chain.root, chain.mid) && is_proper_ancestor(skeleton, chain.mid, chain.end);
}

bool TwoBoneIkJob::validate() const {
  return validate_limb(skeleton, pose, world_from_joint.size(), chain, target_position, target_rotation, options);
}

namespace {

// The world-space rotations one solve applies: aim and swivel about the root joint A (to the
// root's subtree), hinge about the mid joint B (to the mid joint's subtree).
struct ChainTurn {
  Quat hinge = Quat::Identity();
  Quat aim = Quat::Identity();
  Quat swivel = Quat::Identity();
};

// The chain's current geometry: A root, B mid, C end, with the root-target axis u.
struct ChainGeometry {
  Vec3 a, ab, bc, ac, u;
  float l1 = 0.0f, l2 = 0.0f, full = 0.0f;
  float target_distance = 0.0f;
};

ChainGeometry chain_geometry(std::span<const Transform> world, const LimbChain& chain, const Vec3& t,
                             const Quat& parent_rotation) {
  ChainGeometry g;
  g.a = world[at(chain.root)].translation;
  const Vec3 b = world[at(chain.mid)].translation;
  const Vec3 c = world[at(chain.end)].translation;
  g.ab = b - g.a;
  g.bc = c - b;
  g.ac = c - g.a;
  const Vec3 at_target = t - g.a;
  g.l1 = g.ab.norm();
  g.l2 = g.bc.norm();
  g.full = g.l1 + g.l2;
  g.target_distance = at_target.norm();
  // The root-target axis u; a target on the root keeps the current direction of the chain.
  if (g.target_distance > kTinyLength) {
    g.u = at_target / g.target_distance;
  } else if (g.ac.norm() > kTinyLength) {
    g.u = g.ac.normalized();
  } else if (g.l1 > kTinyLength) {
    g.u = g.ab / g.l1;
  } else {
    g.u = parent_rotation * Vec3::UnitY();
  }
  return g;
}

// The solve's distance from the root to the end: the target's, softened near full reach and
// clamped to what the bones can reach.
float reach_distance(const ChainGeometry& g, const TwoBoneIkOptions& options) {
  const float lower = std::max(std::abs(g.l1 - g.l2), kMinReachFraction * g.full);
  const float upper = std::max(options.max_reach * g.full, lower);
  const float soft = options.soften_start * g.full;
  float d = g.target_distance;
  if (soft < upper && d > soft) {
    const float band = upper - soft;
    d = soft + band * (1.0f - std::exp(-(d - soft) / band));
  }
  return std::clamp(d, lower, upper);
}

// The side n of the root-target axis where the mid joint goes: from the options' swivel source,
// else (report.used_fallback_pole) the chain's own side, its bend, the fallback pole, the rest
// bend, or any perpendicular.
Vec3 pole_side(const Skeleton& skeleton, std::span<const Transform> world, const LimbChain& chain,
               const ChainGeometry& g, const TwoBoneIkOptions& options, const Quat& parent_rotation,
               TwoBoneIkReport* report) {
  const Vec3 e1 = g.ab / g.l1, e2 = g.bc / g.l2;
  const Vec3 bend_cross = e1.cross(e2);
  const float bend_sine = bend_cross.norm();
  const bool bent = bend_sine > kStraightSine;
  const Vec3& u = g.u;
  Vec3 n;
  bool have_pole = false;
  switch (options.swivel) {
    case SwivelSource::kKeepCurrent: have_pole = side_of(g.ab, u, &n); break;
    case SwivelSource::kPoleDirection: have_pole = side_of(options.pole, u, &n); break;
    case SwivelSource::kPolePoint: have_pole = side_of(options.pole - g.a, u, &n); break;
  }
  if (have_pole) return n;
  report->used_fallback_pole = true;
  if (options.swivel != SwivelSource::kKeepCurrent) have_pole = side_of(g.ab, u, &n);
  // A bent chain whose mid joint lies on the axis: the side its bend axis k implies (the mid
  // joint of a chain bent about k lies along u x k from the root-end axis).
  if (!have_pole && bent) have_pole = side_of(u.cross(bend_cross / bend_sine), u, &n);
  if (!have_pole && options.fallback_pole_in_parent.squaredNorm() > 0.0f) {
    have_pole = side_of(parent_rotation * options.fallback_pole_in_parent, u, &n);
  }
  if (!have_pole) {
    Vec3 rest;
    if (rest_bend_direction(skeleton, chain, &rest)) {
      have_pole = side_of(world[at(chain.root)].rotation * rest, u, &n);
    }
  }
  if (!have_pole) n = any_perpendicular(u, parent_rotation);
  return n;
}

// Hinge, aim and swivel of a chain that can bend, for the solve distance d and the pole side n.
ChainTurn bend_chain(const ChainGeometry& g, float d, const Vec3& n, const Quat& parent_rotation) {
  ChainTurn turn;
  const Vec3 e1 = g.ab / g.l1, e2 = g.bc / g.l2;
  const Vec3 bend_cross = e1.cross(e2);
  const float bend_sine = bend_cross.norm();
  const Vec3& u = g.u;
  // 3. Hinge: the bend axis k of the current pose, or for a straight chain one that bends the
  //    mid joint toward n; rotate the mid joint about it to the law-of-cosines bend angle.
  Vec3 k;
  float bend_now;
  if (bend_sine > kStraightSine) {
    k = bend_cross / bend_sine;
    bend_now = std::atan2(bend_sine, e1.dot(e2));
  } else {
    const Vec3 toward_pole = n.cross(e1);
    const Vec3 toward_target = u.cross(e1);
    if (toward_pole.norm() > kTinySide) {
      k = toward_pole.normalized();
    } else if (toward_target.norm() > kTinySide) {
      k = toward_target.normalized();
    } else {
      k = any_perpendicular(e1, parent_rotation);
    }
    bend_now = e1.dot(e2) >= 0.0f ? 0.0f : kPi;
  }
  const float l1 = g.l1, l2 = g.l2;
  const float cos_bend = std::clamp((d * d - l1 * l1 - l2 * l2) / (2.0f * l1 * l2), -1.0f, 1.0f);
  turn.hinge = Quat(Eigen::AngleAxisf(std::acos(cos_bend) - bend_now, k));

  // 4. Aim the bent chain at the target.
  const Vec3 ac_bent = g.ab + turn.hinge * g.bc;
  const float reach = ac_bent.norm();
  if (reach > kTinyLength) turn.aim = arc_between(ac_bent / reach, u, k);

  // 5. Swivel about the root-target axis until the mid joint lies on the n side.
  const Vec3 ab_aimed = turn.aim * g.ab;
  const Vec3 m = ab_aimed - u * u.dot(ab_aimed);
  if (m.norm() > kTinySide * l1) {
    turn.swivel = Quat(Eigen::AngleAxisf(std::atan2(u.dot(m.cross(n)), m.dot(n)), u));
  }
  return turn;
}

// Rewrites the local rotations. A world-space delta D applied to joint j's subtree changes its
// local rotation from P^-1 R to P^-1 D R (P, R the old world rotations of parent and joint);
// the end joint's parent turns by (swivel aim hinge) but the end is given its target directly
// (unless position_only).
void apply_turn(const Skeleton& skeleton, std::span<const Transform> world, const LimbChain& chain,
                const ChainTurn& turn, const Quat& parent_rotation, const Quat& target_rotation, bool position_only,
                Pose* pose) {
  const Quat root_delta = (turn.swivel * turn.aim).normalized();
  const Quat mid_parent_rotation = world[at(skeleton.parent(chain.mid))].rotation;
  const Quat end_parent_rotation = world[at(skeleton.parent(chain.end))].rotation;
  pose->local_rotations[at(chain.root)] =
      (parent_rotation.conjugate() * root_delta * world[at(chain.root)].rotation).normalized();
  pose->local_rotations[at(chain.mid)] =
      (mid_parent_rotation.conjugate() * turn.hinge * world[at(chain.mid)].rotation).normalized();
  if (!position_only) {
    const Quat new_end_parent = root_delta * turn.hinge * end_parent_rotation;
    pose->local_rotations[at(chain.end)] = (new_end_parent.conjugate() * target_rotation.normalized()).normalized();
  }
}

// Forward kinematics of the subtree of `root` (parents precede children).
void update_subtree(const Skeleton& skeleton, const Pose& pose, JointIndex root, std::span<Transform> world) {
  const JointIndex root_parent = skeleton.parent(root);
  std::array<bool, kMaxJoints> in_subtree{};
  in_subtree[at(root)] = true;
  world[at(root)] = root_parent == kNoJoint ? pose.local(root) : world[at(root_parent)] * pose.local(root);
  for (int j = root + 1; j < skeleton.joint_count(); ++j) {
    const auto joint = static_cast<JointIndex>(j);
    const JointIndex p = skeleton.parent(joint);
    if (p == kNoJoint || !in_subtree[at(p)]) continue;
    in_subtree[at(joint)] = true;
    world[at(joint)] = world[at(p)] * pose.local(joint);
  }
}

}  // namespace

Result TwoBoneIkJob::run() const {
  if (!validate()) return Result::invalid_argument;
  if (!world_is_current) {
    const ForwardKinematicsJob fk{skeleton, pose, world_from_joint};
    const Result r = fk.run();
    if (failed(r)) return r;
  }
  const std::span<Transform> world = world_from_joint;
  const JointIndex root_parent = skeleton->parent(chain.root);
  const Quat parent_rotation = root_parent == kNoJoint ? Quat::Identity() : world[at(root_parent)].rotation;
  const ChainGeometry g = chain_geometry(world, chain, target_position, parent_rotation);
  const bool rigid = !(g.l1 > kTinyBoneFraction * g.full && g.l2 > kTinyBoneFraction * g.full && g.full > kTinyLength);

  TwoBoneIkReport report;
  report.target_distance_m = g.target_distance;
  ChainTurn turn;
  if (rigid) {
    // A zero-length bone: the chain cannot change its reach, only point it at the target.
    report.solved_distance_m = g.ac.norm();
    report.clamped = std::abs(report.solved_distance_m - g.target_distance) > options.reached_tolerance_m;
    if (report.solved_distance_m > kTinyLength) turn.aim = arc_between(g.ac / report.solved_distance_m, g.u, g.ab);
  } else {
    // 1. Reach; 2. the pole side; 3-5. hinge, aim and swivel.
    const float d = reach_distance(g, options);
    report.clamped = d != g.target_distance;
    report.solved_distance_m = d;
    const Vec3 n = pole_side(*skeleton, world, chain, g, options, parent_rotation, &report);
    turn = bend_chain(g, d, n, parent_rotation);
  }
  apply_turn(*skeleton, world, chain, turn, parent_rotation, target_rotation, options.position_only, pose);
  update_subtree(*skeleton, *pose, chain.root, world);

  report.position_error_m = (world[at(chain.end)].translation - target_position).norm();
  report.reached = report.position_error_m <= options.reached_tolerance_m;
  if (out_report != nullptr) *out_report = report;
  return Result::ok;
}

Result LimbTargetList::add(const LimbTarget& target) {
  if (count >= kMaxSensors) return Result::capacity_exceeded;
  targets[static_cast<std::size_t>(count++)] = target;
  return Result::ok;
}

bool MultiLimbIkJob::validate() const {
  if (skeleton == nullptr || pose == nullptr || targets == nullptr) return false;
  if (targets->count < 0 || targets->count > kMaxSensors) return false;
  if (!out_reports.empty() && out_reports.size() < static_cast<std::size_t>(targets->count)) return false;
  for (const LimbTarget& target : targets->view()) {
    if (!validate_limb(skeleton, pose, world_from_joint.size(), target.chain, target.position, target.rotation,
                       target.options)) {
      return false;
    }
  }
  // A skeleton and pose that disagree fail even with no targets.
  return pose->joint_count == skeleton->joint_count() &&
         world_from_joint.size() >= static_cast<std::size_t>(skeleton->joint_count());
}

Result MultiLimbIkJob::run() const {
  if (!validate()) return Result::invalid_argument;
  if (!world_is_current) {
    const ForwardKinematicsJob fk{skeleton, pose, world_from_joint};
    const Result r = fk.run();
    if (failed(r)) return r;
  }
  std::size_t i = 0;
  for (const LimbTarget& target : targets->view()) {
    TwoBoneIkJob job;
    job.skeleton = skeleton;
    job.pose = pose;
    job.chain = target.chain;
    job.world_from_joint = world_from_joint;
    job.world_is_current = true;  // each solve leaves the span matching the pose
    job.target_position = target.position;
    job.target_rotation = target.rotation;
    job.options = target.options;
    job.out_report = out_reports.empty() ? nullptr : &out_reports[i];
    const Result r = job.run();
    if (failed(r)) return r;
    ++i;
  }
  return Result::ok;
}

}  // namespace sparsecap

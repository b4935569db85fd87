#include <cinttypes>
#include <cstdio>
#include <cstring>

#include "sparsecap/core/blob.h"

namespace sparsecap {
namespace {

const float* as_floats(const std::byte* p) { return static_cast<const float*>(static_cast<const void*>(p)); }

Quat quat_at(const float* wxyz) { return Quat(wxyz[0], wxyz[1], wxyz[2], wxyz[3]); }

std::string_view field_view(const char* field, std::size_t size) {
  std::size_t length = 0;
  while (length < size && field[length] != '\0') ++length;
  return {field, length};
}

}  // namespace

std::size_t format_blob_error(const BlobErrorDetail& detail, std::span<char> out) {
  if (out.empty()) return 0;
  char name[5];
  const char* where = detail.section == 0 ? "header" : blob::section_name(detail.section, name);
  const int n = std::snprintf(
      out.data(), out.size(),
      "%s in %s%s at offset %" PRIu64 ": %s (expected %" PRIu64 " / 0x%" PRIx64 ", found %" PRIu64 " / 0x%" PRIx64 ")",
      describe(detail.code), detail.section == 0 ? "" : "section ", where, detail.offset,
      detail.what != nullptr ? detail.what : "", detail.expected, detail.expected, detail.found, detail.found);
  if (n < 0) {
    out[0] = '\0';
    return 0;
  }
  return static_cast<std::size_t>(n) < out.size() ? static_cast<std::size_t>(n) : out.size() - 1;
}

const blob::SectionEntry* BlobView::find_section(blob::SectionId id) const {
  for (const blob::SectionEntry& e : layout_.sections) {
    if (e.id == static_cast<std::uint32_t>(id)) return &e;
  }
  return nullptr;
}

Vec3 BlobView::root_translation(std::uint32_t pose) const {
  const float* f = as_floats(layout_.poses + std::size_t{pose} * pose_record_size());
  return Vec3(f[0], f[1], f[2]);
}

Quat BlobView::joint_rotation(std::uint32_t pose, JointIndex j) const {
  const blob::AnimatedJointRecord& a = layout_.animated[static_cast<std::size_t>(j)];
  if (a.slot < 0) return quat_at(a.constant_rotation.data());
  const float* f = as_floats(layout_.poses + std::size_t{pose} * pose_record_size());
  return quat_at(f + 3 + 4 * a.slot);
}

Result BlobView::load_skeleton(Skeleton* out_skeleton) const {
  if (out_skeleton == nullptr || !valid()) return Result::invalid_argument;
  *out_skeleton = Skeleton{};
  for (const blob::JointRecord& r : layout_.joints) {
    const Vec3 offset(r.rest_offset[0], r.rest_offset[1], r.rest_offset[2]);
    JointIndex index = kNoJoint;
    const Result added = out_skeleton->add_joint(field_view(r.name.data(), r.name.size()), r.parent, offset, &index);
    if (failed(added)) return added;
    if (r.has_end_site != 0) {
      const Vec3 end(r.end_site_offset[0], r.end_site_offset[1], r.end_site_offset[2]);
      const Result set = out_skeleton->set_end_site(index, end);
      if (failed(set)) return set;
    }
  }
  return Result::ok;
}

Result BlobView::load_sensor_set(SensorSet* out_sensor_set) const {
  if (out_sensor_set == nullptr || !valid()) return Result::invalid_argument;
  const blob::SensorSetRecord& s = *layout_.sensor_set;
  *out_sensor_set = SensorSet{};
  for (std::uint32_t i = 0; i < s.sensor_count; ++i) {
    const blob::SensorRecord& r = s.sensors[i];
    const Result added = out_sensor_set->add(field_view(r.name.data(), r.name.size()), r.joint);
    if (failed(added)) return added;
  }
  for (std::size_t t = 0; t < s.weights.size(); ++t) out_sensor_set->weights.c[t] = s.weights[t];
  out_sensor_set->pelvis_forward_local =
      Vec3(s.pelvis_forward_local[0], s.pelvis_forward_local[1], s.pelvis_forward_local[2]);
  return Result::ok;
}

Result BlobView::load_pose(std::uint32_t pose, Pose* out_pose) const {
  if (out_pose == nullptr || !valid() || pose >= pose_count()) return Result::invalid_argument;
  const int joints = joint_count();
  out_pose->joint_count = joints;
  for (int j = 0; j < joints; ++j) {
    const auto i = static_cast<std::size_t>(j);
    const blob::JointRecord& r = layout_.joints[i];
    out_pose->local_rotations[i] = joint_rotation(pose, static_cast<JointIndex>(j));
    out_pose->local_translations[i] = Vec3(r.rest_offset[0], r.rest_offset[1], r.rest_offset[2]);
  }
  out_pose->local_translations[0] = root_translation(pose);
  return Result::ok;
}

Result BlobView::load_calibration_pose(Pose* out_pose) const { return load_calibration_pose(0, out_pose); }

int BlobView::calibration_pose_count() const {
  if (!valid() || layout_.calibration == nullptr) return 0;
  return 1 + static_cast<int>(layout_.more_calibration_count);
}

Result BlobView::load_calibration_pose(int index, Pose* out_pose) const {
  if (out_pose == nullptr || !valid()) return Result::invalid_argument;
  if (index < 0 || index >= calibration_pose_count()) return Result::not_found;
  const float* f =
      index == 0 ? as_floats(layout_.calibration)
                 : as_floats(layout_.more_calibration +
                             std::size_t{blob::calibration_record_size(static_cast<std::uint32_t>(joint_count()))} *
                                 static_cast<std::size_t>(index - 1));
  const int joints = joint_count();
  out_pose->joint_count = joints;
  for (int j = 0; j < joints; ++j) {
    const auto i = static_cast<std::size_t>(j);
    const blob::JointRecord& r = layout_.joints[i];
    out_pose->local_rotations[i] = quat_at(f + 4 + 4 * i);
    out_pose->local_translations[i] = Vec3(r.rest_offset[0], r.rest_offset[1], r.rest_offset[2]);
  }
  out_pose->local_translations[0] = Vec3(f[0], f[1], f[2]);
  return Result::ok;
}

int BlobView::clip_of_pose(std::uint32_t pose) const {
  if (!valid() || pose >= pose_count()) return -1;
  // Clips tile [0, N) in order (verified): find the last clip with first_pose <= pose.
  std::size_t lo = 0, hi = layout_.clips.size();
  while (hi - lo > 1) {
    const std::size_t mid = lo + (hi - lo) / 2;
    if (layout_.clips[mid].first_pose <= pose) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return static_cast<int>(lo);
}

Result BlobView::pose_in_same_clip(std::uint32_t pose, std::int32_t delta, std::uint32_t* out_pose) const {
  const int c = clip_of_pose(pose);
  if (c < 0 || out_pose == nullptr) return Result::invalid_argument;
  const blob::ClipRecord& clip = layout_.clips[static_cast<std::size_t>(c)];
  const std::int64_t target = std::int64_t{pose} + delta;
  if (target < clip.first_pose || target >= std::int64_t{clip.first_pose} + clip.pose_count) return Result::not_found;
  *out_pose = static_cast<std::uint32_t>(target);
  return Result::ok;
}

Result BlobView::standardise(std::span<const float> raw, std::span<float> out_standardised) const {
  if (!valid()) return Result::invalid_argument;
  const std::size_t dim = layout_.info->feature_dimension;
  if (raw.size() < dim || out_standardised.size() < dim) return Result::invalid_argument;
  const std::span<const float> mean = normalisation_mean(), scale = normalisation_scale();
  for (std::size_t i = 0; i < dim; ++i) out_standardised[i] = (raw[i] - mean[i]) * scale[i];
  return Result::ok;
}

}  // namespace sparsecap

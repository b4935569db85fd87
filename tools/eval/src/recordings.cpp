#include "sparsecap/eval/recordings.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/replay/recording.h"
#include "sparsecap/replay/session.h"
#include "sparsecap/sim/sensor_simulator.h"
#include "sparsecap/tools/clip_manifest.h"

namespace sparsecap::eval {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::vector<std::string> split_tabs(const std::string& line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t tab = line.find('\t', start);
    out.push_back(line.substr(start, tab == std::string::npos ? std::string::npos : tab - start));
    if (tab == std::string::npos) break;
    start = tab + 1;
  }
  if (!out.empty() && !out.back().empty() && out.back().back() == '\r') out.back().pop_back();
  return out;
}

double parse_number(const std::string& text, const std::string& where) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty() || !std::isfinite(v) || v < 0.0) {
    throw std::runtime_error(where + ": '" + text + "' is not a non-negative number");
  }
  return v;
}

// Yaw (about +Y) of a horizontal direction, radians.
double heading_of(const Vec3& v) { return std::atan2(static_cast<double>(v.x()), static_cast<double>(v.z())); }

double wrap(double a) {
  while (a > kPi) a -= 2.0 * kPi;
  while (a < -kPi) a += 2.0 * kPi;
  return a;
}

// Per frame: world positions (room metres) and local rotations of the database skeleton.
FrameJoints room_joints(const Skeleton& skeleton, const Pose& pose, float scale) {
  FrameJoints joints = frame_joints(skeleton, pose);
  for (Vec3& p : joints.world_positions) p *= scale;
  return joints;
}

}  // namespace

std::vector<ConformanceRecording> read_conformance_recordings(const std::filesystem::path& tsv,
                                                              const std::filesystem::path& mocap_folder) {
  std::ifstream in(tsv);
  if (!in) throw std::runtime_error(tsv.string() + ": cannot be read");
  const std::filesystem::path folder = tsv.parent_path();
  const std::filesystem::path mocap = mocap_folder.empty() ? folder / ".." / "mocap" : mocap_folder;
  std::string line;
  int line_number = 0;
  std::map<std::string, std::size_t> column;
  std::vector<ConformanceRecording> out;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty() || line == "\r") continue;
    const std::vector<std::string> fields = split_tabs(line);
    const std::string where = tsv.string() + ":" + std::to_string(line_number);
    if (column.empty()) {
      for (std::size_t i = 0; i < fields.size(); ++i) column[fields[i]] = i;
      for (const char* required : {"file", "gt_clip", "gt_fps", "motion_start_s"}) {
        if (column.count(required) == 0) throw std::runtime_error(where + ": no '" + required + "' column");
      }
      continue;
    }
    if (fields.size() != column.size()) {
      throw std::runtime_error(where + ": " + std::to_string(fields.size()) + " fields, the header has " +
                               std::to_string(column.size()));
    }
    const auto field = [&](const char* name) -> const std::string& { return fields[column.at(name)]; };
    ConformanceRecording r;
    r.file = folder / field("file");
    r.name = std::filesystem::path(field("file")).stem().string();
    r.clip_path = field("gt_clip");
    r.clip = mocap / r.clip_path;
    r.mocap_folder = mocap;
    r.gt_fps = parse_number(field("gt_fps"), where);
    r.motion_start_s = parse_number(field("motion_start_s"), where);
    if (!(r.gt_fps > 0.0)) throw std::runtime_error(where + ": gt_fps must be positive");
    std::string conditions;
    for (const char* name : {"pos_noise_mm", "sway_mm", "tpose_var_deg", "arms_down_s"}) {
      if (column.count(name) == 0) continue;
      if (!conditions.empty()) conditions += " ";
      conditions += std::string(name) + "=" + field(name);
    }
    r.conditions = conditions;
    out.push_back(std::move(r));
  }
  if (column.empty()) throw std::runtime_error(tsv.string() + ": empty");
  return out;
}

namespace {

std::vector<EndEffectorBias> end_effector_bias(const Skeleton& skeleton, const std::vector<FrameJoints>& predicted,
                                               const std::vector<FrameJoints>& truth,
                                               const std::vector<JointIndex>& end_effectors) {
  std::vector<EndEffectorBias> out;
  if (truth.empty()) return out;
  for (const JointIndex j : end_effectors) {
    const auto k = static_cast<std::size_t>(j);
    Eigen::Vector3d mean_in_joint = Eigen::Vector3d::Zero();
    double squares = 0.0, lengths = 0.0;
    for (std::size_t s = 0; s < truth.size(); ++s) {
      Quat world = Quat::Identity();  // the true joint's world rotation: its chain of local rotations
      for (JointIndex c = j; c != kNoJoint; c = skeleton.parent(c))
        world = truth[s].local_rotations[static_cast<std::size_t>(c)] * world;
      const Vec3 e = predicted[s].world_positions[k] - truth[s].world_positions[k];
      mean_in_joint += (world.conjugate() * e).cast<double>();
      squares += e.squaredNorm();
      lengths += e.norm();
    }
    const auto n = static_cast<double>(truth.size());
    EndEffectorBias b;
    b.joint = std::string(skeleton.name(j));
    b.rms_cm = 100.0 * std::sqrt(squares / n);
    b.mean_length_cm = 100.0 * lengths / n;
    b.mean_in_joint_cm = (100.0 * mean_in_joint / n).cast<float>();
    out.push_back(std::move(b));
  }
  return out;
}

}  // namespace

RecordingResult evaluate_recording(const BlobView& blob, const ConformanceRecording& rec, const EvalRunOptions& options,
                                   const TPoseDetectorOptions& detector) {
  RecordingResult result;
  result.name = rec.name;
  result.conditions = rec.conditions;
  Skeleton skeleton;
  SensorSet set;
  if (blob.load_skeleton(&skeleton) != Result::ok || blob.load_sensor_set(&set) != Result::ok) {
    result.error = "the blob has no skeleton or sensor set";
    return result;
  }
  const replay::RecordingReadResult read = replay::read_recording_file(rec.file);
  if (!read.ok()) {
    result.error = read.error->format(rec.file.string());
    return result;
  }
  std::string why;
  const auto session = replay::calibrate_session(blob, replay::to_tracker_frames(read.recording, set), &why, detector);
  if (!session) {
    result.error = why;
    return result;
  }
  result.calibrated = true;
  result.calibrated_at_s = session->calibrated_at_s;
  result.scale = session->calibration.scale;
  result.arm_pivots = session->quality.arm_pivots;
  result.rms_offset_cm = 100.0f * session->quality.rms_offset_translation_m;

  // The clip, on its own skeleton, in its own frame (metres).
  const tools::ClipManifestResult manifest = tools::read_clip_manifest(rec.mocap_folder / "clips.tsv");
  float metres_per_unit = 0.01f;
  if (manifest.ok()) {
    if (const tools::ClipManifestEntry* e = manifest.manifest.find(rec.clip_path))
      metres_per_unit = e->metres_per_unit();
  }
  const sim::SimulationSource clip = sim::load_simulation_source(rec.clip, metres_per_unit, rec.gt_fps, true);
  std::vector<JointIndex> to_clip(static_cast<std::size_t>(skeleton.joint_count()), kNoJoint);
  for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {
    to_clip[static_cast<std::size_t>(j)] = clip.skeleton.find(skeleton.name(j));
    if (to_clip[static_cast<std::size_t>(j)] == kNoJoint) {
      throw std::runtime_error(rec.clip.string() + ": has no joint '" + std::string(skeleton.name(j)) +
                               "' of the database skeleton");
    }
  }
  // Scored steps: motion step k = recording step at motion_start_s + k / 60 against clip frame
  // 10 + round(k * gt_fps / 60), i.e. motion[round(k * gt_fps / 60)] (the source skips 10).
  const auto& steps = session->frames;
  std::size_t first = 0;
  while (first < steps.size() && steps[first].time_s < rec.motion_start_s - 1e-6) ++first;
  std::vector<FrameJoints> truth;
  std::vector<std::size_t> scored;
  for (std::size_t i = first; i < steps.size(); ++i) {
    const std::size_t k = i - first;
    const auto frame = static_cast<std::size_t>(std::llround(static_cast<double>(k) * rec.gt_fps / 60.0));
    if (frame >= clip.motion.size()) break;
    const FrameJoints own = frame_joints(clip.skeleton, clip.motion[frame]);
    FrameJoints mapped;
    mapped.world_positions.resize(to_clip.size());
    mapped.local_rotations.resize(to_clip.size());
    for (std::size_t j = 0; j < to_clip.size(); ++j) {
      mapped.world_positions[j] = own.world_positions[static_cast<std::size_t>(to_clip[j])];
      mapped.local_rotations[j] = own.local_rotations[static_cast<std::size_t>(to_clip[j])];
    }
    truth.push_back(std::move(mapped));
    scored.push_back(i);
  }
  if (scored.empty()) {
    result.error = "no motion step to score (motion_start_s beyond the recording, or the clip is too short)";
    return result;
  }

  std::vector<JointIndex> sensor_joints;
  for (int i = 0; i < set.count; ++i) sensor_joints.push_back(set.sensors[static_cast<std::size_t>(i)].joint);
  const MetricJoints joints = default_metric_joints(skeleton, sensor_joints);
  for (const ReconstructionMethod method : options.methods) {
    ReconstructorConfig config = options.base;
    config.method = method;
    Reconstructor reconstructor;
    if (reconstructor.init(blob, config) != Result::ok) {
      std::fprintf(stderr, "eval: %s: method %s cannot start on this blob\n", rec.name.c_str(), method_name(method));
      continue;
    }
    std::vector<FrameJoints> predicted(steps.size());
    std::vector<bool> have(steps.size(), false);
    ReconstructedFrame out;
    std::vector<float> times;
    for (std::size_t i = 0; i < steps.size(); ++i) {
      if (reconstructor.step(steps[i], &out) != Result::ok) continue;
      predicted[i] = room_joints(skeleton, out.pose, session->calibration.scale);
      have[i] = true;
      if (i >= first) times.push_back(out.times.total_us);
    }
    // The one rigid alignment: yaw from the root path (or the pelvis heading), then the mean
    // root offset.
    std::vector<FrameJoints> aligned_predicted, aligned_truth;
    Eigen::Vector2d mean_p = Eigen::Vector2d::Zero(), mean_g = Eigen::Vector2d::Zero();
    int n = 0;
    double heading_sin = 0.0, heading_cos = 0.0;
    for (std::size_t s = 0; s < scored.size(); ++s) {
      if (!have[scored[s]]) continue;
      const Vec3& p = predicted[scored[s]].world_positions[0];
      const Vec3& g = truth[s].world_positions[0];
      mean_p += Eigen::Vector2d(p.x(), p.z());
      mean_g += Eigen::Vector2d(g.x(), g.z());
      // Heading: the root's world rotation (its local rotation) turning +Z.
      const double dh = wrap(heading_of(truth[s].local_rotations[0] * Vec3::UnitZ()) -
                             heading_of(predicted[scored[s]].local_rotations[0] * Vec3::UnitZ()));
      heading_sin += std::sin(dh);
      heading_cos += std::cos(dh);
      ++n;
    }
    if (n == 0) continue;
    mean_p /= n;
    mean_g /= n;
    double a = 0.0, b = 0.0, travel = 0.0;
    for (std::size_t s = 0; s < scored.size(); ++s) {
      if (!have[scored[s]]) continue;
      const Vec3& p3 = predicted[scored[s]].world_positions[0];
      const Vec3& g3 = truth[s].world_positions[0];
      const Eigen::Vector2d p = Eigen::Vector2d(p3.x(), p3.z()) - mean_p, g = Eigen::Vector2d(g3.x(), g3.z()) - mean_g;
      // Rotation about +Y by psi maps (x, z) to (c x + s z, -s x + c z).
      a += g.x() * p.x() + g.y() * p.y();
      b += g.x() * p.y() - g.y() * p.x();
      travel += g.squaredNorm();
    }
    const double heading_yaw = std::atan2(heading_sin, heading_cos);
    const bool by_path = std::sqrt(travel / n) >= 0.2;
    const double path_yaw = std::atan2(b, a);
    const double yaw = by_path ? path_yaw : heading_yaw;
    result.aligned_by_path = by_path;
    result.align_yaw_deg = yaw * 180.0 / kPi;
    result.path_heading_deg = by_path ? std::abs(wrap(path_yaw - heading_yaw)) * 180.0 / kPi : 0.0;
    const Quat turn(Eigen::AngleAxisf(static_cast<float>(yaw), Vec3::UnitY()));
    Vec3 offset = Vec3::Zero();
    for (std::size_t s = 0; s < scored.size(); ++s) {
      if (!have[scored[s]]) continue;
      offset += truth[s].world_positions[0] - turn * predicted[scored[s]].world_positions[0];
    }
    offset /= static_cast<float>(n);
    for (std::size_t s = 0; s < scored.size(); ++s) {
      if (!have[scored[s]]) continue;
      FrameJoints f = predicted[scored[s]];
      for (Vec3& p : f.world_positions) p = turn * p + offset;
      f.local_rotations[0] = (turn * f.local_rotations[0]).normalized();
      aligned_predicted.push_back(std::move(f));
      aligned_truth.push_back(truth[s]);
    }
    if (result.end_effector_bias.empty())
      result.end_effector_bias = end_effector_bias(skeleton, aligned_predicted, aligned_truth, joints.end_effectors);
    MetricAccumulator acc;
    acc.add_take(aligned_predicted, aligned_truth, joints, 60.0);
    EvalRow row{method_name(method), set.count, "recordings", rec.name, acc.result(), 0.0, 0.0, {}, {}, {}, 0.0};
    if (!times.empty()) {
      std::sort(times.begin(), times.end());
      row.time_p50_us = times[times.size() / 2];
      row.time_p99_us = times[std::min(times.size() - 1, times.size() * 99 / 100)];
    }
    result.rows.push_back(std::move(row));
  }
  return result;
}

void print_recording_table(const std::vector<RecordingResult>& results, std::FILE* out) {
  std::fprintf(out,
               "| recording | conditions | calibrated | scale | pivots | method | MPJPE cm | MPJPE-rr cm | rot deg | "
               "EE cm | jitter m/s^3 | path-heading deg |\n");
  std::fprintf(out, "|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  std::map<std::string, std::vector<const EvalRow*>> per_method;
  int calibrated = 0;
  for (const RecordingResult& r : results) {
    if (!r.calibrated) {
      std::fprintf(out, "| %s | %s | no: %s | | | | | | | | | |\n", r.name.c_str(), r.conditions.c_str(),
                   r.error.c_str());
      continue;
    }
    ++calibrated;
    for (const EvalRow& row : r.rows) {
      const Metrics& m = row.metrics;
      char angle[32] = "-";
      if (r.aligned_by_path) std::snprintf(angle, sizeof angle, "%.2f", r.path_heading_deg);
      std::fprintf(out, "| %s | %s | at %.2f s | %.3f | %d | %s | %.2f | %.2f | %.1f | %.2f | %.0f | %s |\n",
                   r.name.c_str(), r.conditions.c_str(), r.calibrated_at_s, double{r.scale}, r.arm_pivots,
                   row.method.c_str(), m.mpjpe_cm, m.mpjpe_rr_cm, m.rot_deg, m.ee_cm, m.jitter, angle);
      per_method[row.method].push_back(&row);
    }
  }
  std::fprintf(out, "\ncalibrated: %d of %zu\n", calibrated, results.size());
  for (const auto& [method, rows] : per_method) {
    double mpjpe = 0, rr = 0, rot = 0, ee = 0, jitter = 0;
    for (const EvalRow* row : rows) {
      mpjpe += row->metrics.mpjpe_cm;
      rr += row->metrics.mpjpe_rr_cm;
      rot += row->metrics.rot_deg;
      ee += row->metrics.ee_cm;
      jitter += row->metrics.jitter;
    }
    const double k = static_cast<double>(rows.size());
    std::fprintf(
        out, "mean over recordings, %s: MPJPE %.2f cm, MPJPE-rr %.2f cm, rot %.1f deg, EE %.2f cm, jitter %.0f m/s^3\n",
        method.c_str(), mpjpe / k, rr / k, rot / k, ee / k, jitter / k);
  }
}

void print_end_effector_bias(const std::vector<RecordingResult>& results, std::FILE* out) {
  std::fprintf(out, "\n| recording | end effector | RMS cm | mean length cm | mean in joint frame cm (x, y, z) |\n");
  std::fprintf(out, "|---|---|---|---|---|\n");
  for (const RecordingResult& r : results) {
    for (const EndEffectorBias& b : r.end_effector_bias) {
      std::fprintf(out, "| %s | %s | %.2f | %.2f | %.2f, %.2f, %.2f |\n", r.name.c_str(), b.joint.c_str(), b.rms_cm,
                   b.mean_length_cm, double{b.mean_in_joint_cm.x()}, double{b.mean_in_joint_cm.y()},
                   double{b.mean_in_joint_cm.z()});
    }
  }
}

}  // namespace sparsecap::eval

// sparsecap-tool bvh-info FILE...: what a BVH file holds (joints, channels, frames, rate,
// duration, the bounding box of the motion in metres, the hierarchy).
#include <algorithm>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"

namespace sparsecap::cli {
namespace {

struct BvhInfoOptions {
  std::vector<std::string> files;
  double fps = 0.0;
  std::string units;
  bool drop_tpose = false;
  bool trust_frame_lines = true;
  bool strict = false;
};

/// "Xp Yp Zp Zr Xr Yr": the channels, two letters each.
std::string compact_channels(const tools::BvhJoint& joint) {
  std::string s;
  for (const tools::BvhChannel channel : joint.channels) {
    if (!s.empty()) s += ' ';
    s += tools::bvh_channel_name(channel)[0];
    s += tools::is_rotation(channel) ? 'r' : 'p';
  }
  return s.empty() ? "-" : s;
}

/// Prints the world bounding box of every joint over every frame; false when conversion fails.
bool print_bounds(const tools::BvhClip& clip, float metres_per_unit) {
  if (clip.frame_count == 0) {
    std::printf("  bounds      no frames\n");
    return true;
  }
  Skeleton skeleton;
  if (failed(tools::bvh_to_skeleton(clip, metres_per_unit, skeleton))) return false;
  Pose pose;
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  const ForwardKinematicsJob fk{&skeleton, &pose, world};
  Vec3 low = Vec3::Constant(std::numeric_limits<float>::max());
  Vec3 high = Vec3::Constant(std::numeric_limits<float>::lowest());
  for (int f = 0; f < clip.frame_count; ++f) {
    if (failed(tools::bvh_frame_to_pose(clip, f, metres_per_unit, pose)) || failed(fk.run())) return false;
    for (const Transform& t : world) {
      low = low.cwiseMin(t.translation);
      high = high.cwiseMax(t.translation);
    }
  }
  const Vec3 size = high - low;
  std::printf("  bounds (m)  x [%.3f, %.3f]  y [%.3f, %.3f]  z [%.3f, %.3f]  size %.3f x %.3f x %.3f\n", low.x(),
              high.x(), low.y(), high.y(), low.z(), high.z(), size.x(), size.y(), size.z());
  return true;
}

void print_hierarchy(const tools::BvhClip& clip) {
  std::size_t width = 4;
  for (const tools::BvhJoint& joint : clip.joints) width = std::max(width, joint.name.size());
  const int w = static_cast<int>(width);
  std::printf("  hierarchy   (index name parent channels; * = End Site)\n");
  for (std::size_t j = 0; j < clip.joints.size(); ++j) {
    const tools::BvhJoint& joint = clip.joints[j];
    const char* parent = joint.parent < 0 ? "-" : clip.joints[static_cast<std::size_t>(joint.parent)].name.c_str();
    std::printf("    %3zu %-*s %-*s %s%s\n", j, w, joint.name.c_str(), w, parent, compact_channels(joint).c_str(),
                joint.has_end_site ? " *" : "");
  }
}

/// Reads and describes one file; false (after printing "FILE:LINE: message") when it fails.
bool describe_file(const std::string& file, const BvhInfoOptions& options) {
  tools::BvhReadOptions read_options;
  read_options.fps_override = options.fps;
  read_options.drop_first_frame = options.drop_tpose;
  read_options.trust_frame_lines = options.trust_frame_lines && !options.strict;
  const tools::BvhReadResult read = tools::read_bvh_file(file, read_options);
  if (!read.ok()) {
    std::fprintf(stderr, "%s\n", read.error->format(file).c_str());
    return false;
  }
  const tools::BvhClip& clip = read.clip;
  const float metres_per_unit =
      options.units.empty() ? tools::guess_metres_per_unit(file) : *tools::parse_metres_per_unit(options.units);
  int end_sites = 0;
  for (const tools::BvhJoint& joint : clip.joints) end_sites += joint.has_end_site ? 1 : 0;
  const double fps = 1.0 / clip.frame_time_s;
  const double header_fps = 1.0 / read.header_frame_time_s;

  std::printf("%s\n", file.c_str());
  std::printf("  joints      %zu (root %s, %d End Sites), %d channels\n", clip.joints.size(),
              clip.joints[0].name.c_str(), end_sites, clip.channel_count());
  std::printf("  frames      %d (file frames %d to %lld of %lld)\n", clip.frame_count, clip.first_file_frame,
              static_cast<long long>(clip.first_file_frame) + clip.frame_count - 1,
              static_cast<long long>(read.header_frame_count));
  std::printf("  rate        %.6g fps (header %.6g fps), duration %.3f s\n", fps, header_fps,
              clip.frame_count * clip.frame_time_s);
  std::printf("  units       %.6g m per unit\n", static_cast<double>(metres_per_unit));
  for (const std::string& warning : read.warnings) {
    std::printf("  warning     %s\n", warning.c_str());
    std::fprintf(stderr, "%s: warning: %s\n", file.c_str(), warning.c_str());
  }
  if (read.header_frame_count != clip.frame_count + clip.first_file_frame) {
    std::fprintf(stderr, "%s: `sparsecap-tool repair-take %s` rewrites the count for other BVH readers\n", file.c_str(),
                 file.c_str());
  }
  if (!print_bounds(clip, metres_per_unit)) {
    std::fprintf(stderr, "%s: the hierarchy does not convert to a skeleton\n", file.c_str());
    return false;
  }
  print_hierarchy(clip);
  return true;
}

int run_bvh_info(const BvhInfoOptions& options) {
  int failures = 0;
  for (const std::string& file : options.files) failures += describe_file(file, options) ? 0 : 1;
  return failures == 0 ? 0 : 1;
}

}  // namespace

void add_bvh_info_command(CLI::App& app, int& exit_status) {
  auto options = std::make_shared<BvhInfoOptions>();
  CLI::App* command = app.add_subcommand("bvh-info", "Describe BVH files: joints, channels, frames, rate, bounds");
  command->add_option("files", options->files, "BVH files to describe")->required();
  command->add_option("--fps", options->fps, "Frame rate to use instead of the header's Frame Time")
      ->check(CLI::PositiveNumber);
  command
      ->add_option("--units", options->units,
                   "File units: cm, m, mm, in, cmu (0.0564 m) or metres per unit; default: cmu for paths "
                   "under cmu-hahne/, cm otherwise")
      ->check([](const std::string& text) {
        return tools::parse_metres_per_unit(text) ? std::string{} : "expected cm, m, mm, in, cmu or a positive number";
      });
  command->add_flag("--drop-tpose", options->drop_tpose, "Drop file frame 0 (a T-pose added by the converter)");
  command->add_flag("--trust-frame-lines", options->trust_frame_lines,
                    "Read the complete frame lines even when they disagree with Frames: (a cut recording), with a "
                    "warning; the default");
  command->add_flag("--strict", options->strict, "Fail when the frame lines disagree with Frames: instead");
  command->callback([options, &exit_status] { exit_status = run_bvh_info(*options); });
}

}  // namespace sparsecap::cli

// sparsecap-tool bvh-info FILE...: what a BVH file or an ASF/AMC clip holds (joints, channels,
// frames, rate, duration, the bounding box of the motion in metres, the hierarchy). The files
// are named as `bake` takes them: an AMC file's skeleton is the ASF file given before it, else
// the one CMU's naming finds beside it (tools/asf_amc.h find_asf_for_amc).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "commands.h"
#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/tools/asf_amc.h"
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

/// One clip as read, whatever its format.
struct ReadClip {
  tools::BvhClip clip;
  float metres_per_unit = 0.0f;
  std::vector<std::string> warnings;
  std::string asf;  ///< an AMC clip's skeleton file; empty for BVH
  // BVH only: what the header says.
  long long header_frame_count = 0;
  double header_frame_time_s = 0.0;
};

/// Reads a BVH file; nullopt (after printing "FILE:LINE: message") when it fails.
std::optional<ReadClip> read_bvh_clip(const std::string& file, const BvhInfoOptions& options) {
  tools::BvhReadOptions read_options;
  read_options.fps_override = options.fps;
  read_options.drop_first_frame = options.drop_tpose;
  read_options.trust_frame_lines = options.trust_frame_lines && !options.strict;
  tools::BvhReadResult read = tools::read_bvh_file(file, read_options);
  if (!read.ok()) {
    std::fprintf(stderr, "%s\n", read.error->format(file).c_str());
    return std::nullopt;
  }
  ReadClip out{std::move(read.clip),    0.0f, std::move(read.warnings), {}, read.header_frame_count,
               read.header_frame_time_s};
  out.metres_per_unit =
      options.units.empty() ? tools::guess_metres_per_unit(file) : *tools::parse_metres_per_unit(options.units);
  return out;
}

/// Reads an AMC motion with its ASF skeleton (asf, else found by CMU's naming, as bake does), in
/// the ASF's units; nullopt (after printing "FILE:LINE: message" for the file at fault) when it
/// fails.
std::optional<ReadClip> read_amc_clip(const std::string& file, const std::string& asf, const BvhInfoOptions& options) {
  std::string skeleton = asf;
  if (skeleton.empty()) {
    const std::optional<std::filesystem::path> found = tools::find_asf_for_amc(file);
    if (!found) {
      std::fprintf(stderr,
                   "%s: no ASF skeleton for this AMC file (looked for SUBJECT.asf, then the folder's only .asf); "
                   "give FILE.asf before it\n",
                   file.c_str());
      return std::nullopt;
    }
    skeleton = found->string();
  }
  tools::AsfAmcReadOptions read_options;
  read_options.fps = options.fps;
  tools::AsfAmcReadResult read = tools::read_asf_amc_files(skeleton, file, read_options);
  if (!read.ok()) {
    std::fprintf(stderr, "%s\n", read.error->format(read.error_in_amc ? file : skeleton).c_str());
    return std::nullopt;
  }
  ReadClip out{std::move(read.clip), read.metres_per_unit, {}, skeleton, 0, 0.0};
  if (!options.units.empty()) out.warnings.push_back("--units does not apply: an AMC clip is in its ASF's units");
  if (options.drop_tpose) out.warnings.push_back("--drop-tpose does not apply: the AMC's frames are all kept");
  return out;
}

/// Describes one clip read from file; false (after printing why) when it does not convert.
bool describe_clip(const std::string& file, const ReadClip& read) {
  const tools::BvhClip& clip = read.clip;
  int end_sites = 0;
  for (const tools::BvhJoint& joint : clip.joints) end_sites += joint.has_end_site ? 1 : 0;
  const double fps = 1.0 / clip.frame_time_s;
  const bool amc = !read.asf.empty();

  std::printf("%s\n", file.c_str());
  if (amc) std::printf("  skeleton    %s\n", read.asf.c_str());
  std::printf("  joints      %zu (root %s, %d End Sites), %d channels\n", clip.joints.size(),
              clip.joints[0].name.c_str(), end_sites, clip.channel_count());
  if (amc) {
    std::printf("  frames      %d (every frame of the AMC)\n", clip.frame_count);
    std::printf("  rate        %.6g fps (ASF/AMC stores none: CMU's 120 unless --fps), duration %.3f s\n", fps,
                clip.frame_count * clip.frame_time_s);
    std::printf("  units       %.6g m per unit (the ASF's :units length)\n", static_cast<double>(read.metres_per_unit));
  } else {
    std::printf("  frames      %d (file frames %d to %lld of %lld)\n", clip.frame_count, clip.first_file_frame,
                static_cast<long long>(clip.first_file_frame) + clip.frame_count - 1, read.header_frame_count);
    std::printf("  rate        %.6g fps (header %.6g fps), duration %.3f s\n", fps, 1.0 / read.header_frame_time_s,
                clip.frame_count * clip.frame_time_s);
    std::printf("  units       %.6g m per unit\n", static_cast<double>(read.metres_per_unit));
  }
  for (const std::string& warning : read.warnings) {
    std::printf("  warning     %s\n", warning.c_str());
    std::fprintf(stderr, "%s: warning: %s\n", file.c_str(), warning.c_str());
  }
  if (!amc && read.header_frame_count != clip.frame_count + clip.first_file_frame) {
    std::fprintf(stderr, "%s: `sparsecap-tool repair-take %s` rewrites the count for other BVH readers\n", file.c_str(),
                 file.c_str());
  }
  if (!print_bounds(clip, read.metres_per_unit)) {
    std::fprintf(stderr, "%s: the hierarchy does not convert to a skeleton\n", file.c_str());
    return false;
  }
  print_hierarchy(clip);
  return true;
}

/// Describes every clip of the file list: BVH files, and AMC files each after its ASF skeleton
/// (else SUBJECT.asf beside it). An ASF file with no AMC file after it is an error.
int run_bvh_info(const BvhInfoOptions& options) {
  int failures = 0;
  std::string asf;  // an ASF file names the skeleton of the AMC files after it
  bool asf_used = true;
  for (const std::string& file : options.files) {
    if (tools::is_asf_path(file)) {
      if (!asf_used) {
        std::fprintf(stderr, "%s: an ASF file is a skeleton; give AMC files after it\n", asf.c_str());
        ++failures;
      }
      asf = file;
      asf_used = false;
      continue;
    }
    const bool is_amc = tools::is_amc_path(file);
    asf_used = asf_used || is_amc;
    const std::optional<ReadClip> read = is_amc ? read_amc_clip(file, asf, options) : read_bvh_clip(file, options);
    failures += read && describe_clip(file, *read) ? 0 : 1;
  }
  if (!asf_used) {
    std::fprintf(stderr, "%s: an ASF file is a skeleton; give AMC files after it\n", asf.c_str());
    ++failures;
  }
  return failures == 0 ? 0 : 1;
}

}  // namespace

void add_bvh_info_command(CLI::App& app, int& exit_status) {
  auto options = std::make_shared<BvhInfoOptions>();
  CLI::App* command =
      app.add_subcommand("bvh-info", "Describe BVH files or ASF/AMC clips: joints, channels, frames, rate, bounds");
  command
      ->add_option("files", options->files,
                   "BVH files, or AMC files each after its ASF skeleton (else SUBJECT.asf beside it), as bake takes "
                   "them")
      ->required();
  command
      ->add_option("--fps", options->fps,
                   "Frame rate to use instead of the header's Frame Time (AMC files: instead of CMU's 120)")
      ->check(CLI::PositiveNumber);
  command
      ->add_option("--units", options->units,
                   "BVH files: units, cm, m, mm, in, cmu (0.0564 m) or metres per unit; default: cmu for paths "
                   "under cmu-hahne/, cm otherwise (an AMC clip is in its ASF's units)")
      ->check([](const std::string& text) {
        return tools::parse_metres_per_unit(text) ? std::string{} : "expected cm, m, mm, in, cmu or a positive number";
      });
  command->add_flag("--drop-tpose", options->drop_tpose,
                    "BVH files: drop file frame 0 (a T-pose added by the converter)");
  command->add_flag("--trust-frame-lines", options->trust_frame_lines,
                    "Read the complete frame lines even when they disagree with Frames: (a cut recording), with a "
                    "warning; the default");
  command->add_flag("--strict", options->strict, "Fail when the frame lines disagree with Frames: instead");
  command->callback([options, &exit_status] { exit_status = run_bvh_info(*options); });
}

}  // namespace sparsecap::cli

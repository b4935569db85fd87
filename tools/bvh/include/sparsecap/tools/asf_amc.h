// Acclaim ASF/AMC clips (CMU's original motion capture format): an ASF skeleton file and an AMC
// motion file, read into the same BvhClip the BVH reader gives, so that everything downstream
// (bvh_pose.h, the bake, the simulator) treats both formats alike.
//
// The conversion is the usual one (and Hahne's, whose BVH conversions are in cmu-hahne/):
//   - joint 0 is "root"; every ASF bone b becomes a joint named b at the *start* of the bone, its
//     OFFSET the parent bone's vector (direction x length; zero under the root), and a leaf
//     bone's own vector its End Site. Joints are in depth-first order of the :hierarchy.
//   - bone b's local rotation is C_b M_b C_b^-1: C_b the rotation of its `axis` angles, M_b that
//     of the frame's dof values, both composed in the order the axis field names ("XYZ": X
//     applied first, R = Rz Ry Rx); the root's is C_r M_r C_r^-1 with C_r its `orientation`
//     and M_r its RX RY RZ values, composed in its `axis` order. The rotations are stored as
//     "Zrotation Yrotation Xrotation" channels (degrees), the root's translation (its TX TY TZ
//     values plus its `position`) as "Xposition Yposition Zposition".
//   - units: angles per the AMC's :DEGREES / :RADIANS, else the ASF's `:units angle`; lengths
//     in file units, with metres_per_unit = 0.0254 / (the ASF's `:units length`) (CMU's rule:
//     lengths are inches times that factor; CMU's 0.45 gives 0.05644 m, the 0.0564 m per unit
//     of the shared data's README).
// Bones with translation or length dofs (tx, ty, tz, l) are refused. Every failure is returned
// as a TextError with its line; nothing is thrown.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "sparsecap/tools/bvh.h"

namespace sparsecap::tools {

/// How to read a clip.
struct AsfAmcReadOptions {
  /// Frame rate; 0 means 120 Hz, CMU's (the format stores none).
  double fps = 0.0;
};

/// What read_asf_amc returns: the clip, or the first error found and in which file.
struct [[nodiscard]] AsfAmcReadResult {
  /// The clip in file units and degrees (frame 0 is the AMC's first frame); meaningful only when
  /// ok().
  BvhClip clip;
  /// Metres per file unit, from the ASF's `:units length`.
  float metres_per_unit = 0.0f;
  /// The first error, with its line; nullopt on success.
  std::optional<TextError> error;
  /// True when the error is in the AMC text (else in the ASF, or in the options).
  bool error_in_amc = false;

  bool ok() const { return !error.has_value(); }
};

/// Parses an ASF skeleton and an AMC motion held in memory; fails on the first malformed
/// construct with its line: text that is not an ASF (no ':' keyword first) or an AMC, an
/// unknown keyword or section, a bone without name, direction or length, a non-numeric or
/// non-finite value, a length not in [0, 1e6] or a units length not positive, an unknown or
/// repeated dof, a translation or length dof, a duplicate or overlong (kMaxJointNameLength)
/// bone name, more than kMaxJoints - 1 bones, a hierarchy naming an unknown bone, giving a bone
/// two parents or leaving one unreachable from the root; in the AMC a bone line before the
/// first frame number, frame numbers not consecutive, an unknown bone, a value count unlike
/// its dofs, a bone with dofs missing from a frame, no frames, or more than kMaxBvhFrameCount.
AsfAmcReadResult read_asf_amc(std::string_view asf_text, std::string_view amc_text,
                              const AsfAmcReadOptions& options = {});

/// Reads both files (platform::read_text_file: regular files of at most kMaxTextFileBytes,
/// FIFOs, devices and folders refused unread) and parses them; an unreadable file fails with
/// error line 0.
AsfAmcReadResult read_asf_amc_files(const std::filesystem::path& asf, const std::filesystem::path& amc,
                                    const AsfAmcReadOptions& options = {});

/// True when the path names an AMC motion file (extension .amc, any case).
bool is_amc_path(const std::filesystem::path& path);
/// True when the path names an ASF skeleton file (extension .asf, any case).
bool is_asf_path(const std::filesystem::path& path);

/// The ASF skeleton of an AMC file by CMU's naming: "DIR/SS_TT.amc" -> "DIR/SS.asf", else the
/// folder's only .asf file; nullopt when neither exists (or the folder holds several).
std::optional<std::filesystem::path> find_asf_for_amc(const std::filesystem::path& amc);

}  // namespace sparsecap::tools

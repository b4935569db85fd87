// A BVH clip as tracker readings for the IS-900 emulator (clip_playback.h).
#include "sparsecap/is900_emulator/clip_playback.h"

#include <stdexcept>
#include <system_error>

#include "sparsecap/bake/bake.h"
#include "sparsecap/bake/calibration_tpose.h"
#include "sparsecap/bake/motion_ops.h"
#include "sparsecap/sim/recording.h"
#include "sparsecap/tools/bvh_pose.h"
#include "sparsecap/tools/clip_manifest.h"

namespace sparsecap::emu {
namespace {

/// The clips.tsv row of clip, from the first clips.tsv in its folder or above; nullopt when
/// there is none or it does not list the clip.
std::optional<tools::ClipManifestEntry> find_manifest_entry(const std::filesystem::path& clip) {
  std::error_code ec;
  const std::filesystem::path file = std::filesystem::weakly_canonical(clip, ec);
  if (ec) return std::nullopt;
  for (std::filesystem::path dir = file.parent_path(); !dir.empty(); dir = dir.parent_path()) {
    const std::filesystem::path manifest_path = dir / "clips.tsv";
    if (std::filesystem::exists(manifest_path, ec)) {
      const tools::ClipManifestResult m = tools::read_clip_manifest(manifest_path);
      if (!m.ok()) return std::nullopt;
      const tools::ClipManifestEntry* e = m.manifest.find(file.lexically_relative(dir).generic_string());
      return e != nullptr ? std::optional<tools::ClipManifestEntry>(*e) : std::nullopt;
    }
    if (dir == dir.parent_path()) break;
  }
  return std::nullopt;
}

}  // namespace

ClipPlayback simulate_clip_playback(const std::filesystem::path& clip, const ClipPlaybackOptions& options) {
  ClipPlayback out;
  const std::optional<tools::ClipManifestEntry> entry = find_manifest_entry(clip);
  out.from_manifest = entry.has_value();
  out.frame0_is_tpose = entry && entry->frame0_is_tpose;
  const float metres_per_unit = tools::guess_metres_per_unit(clip.generic_string());
  const sim::SimulationSource source =
      sim::load_simulation_source(clip, metres_per_unit, entry ? entry->true_fps : 0.0, out.frame0_is_tpose);
  out.clip_fps = source.rate_hz;
  out.rate_hz = options.rate_hz > 0.0 ? options.rate_hz : source.rate_hz;
  const std::vector<Pose> motion =
      out.rate_hz == source.rate_hz ? source.motion : bake::resample(source.motion, source.rate_hz, out.rate_hz);
  const SensorSet set = bake::make_sensor_set(source.skeleton, options.preset, {}, MetricWeights{});
  std::optional<Pose> hold = source.tpose;
  if (!hold && !motion.empty()) {
    const bake::LimbJoints limbs = bake::preset_limbs(source.skeleton);
    if (limbs.complete(source.skeleton)) {
      bake::TPoseSource from = bake::TPoseSource::kRestPose;
      hold = bake::skeleton_tpose(source.skeleton, limbs, &from);
      out.tpose_synthesised = from == bake::TPoseSource::kSynthesised;
      hold->local_translations[0].x() = motion.front().local_translations[0].x();
      hold->local_translations[0].z() = motion.front().local_translations[0].z();
    }
  }
  const sim::Simulation simulation =
      sim::simulate(source.skeleton, hold ? &*hold : nullptr, motion, out.rate_hz, set, options.simulation);
  out.frames = sim::to_tracker_frames(simulation.recording, set);
  for (int i = 0; i < set.count; ++i)
    out.sensor_names.emplace_back(set.sensors[static_cast<std::size_t>(i)].name_view());
  out.arms_down_frames = simulation.truth.arms_down_steps;
  out.arms_down_transition_frames = simulation.truth.arms_down_transition_steps;
  out.hold_frames = simulation.truth.hold_steps;
  out.transition_frames = simulation.truth.transition_steps;
  return out;
}

}  // namespace sparsecap::emu

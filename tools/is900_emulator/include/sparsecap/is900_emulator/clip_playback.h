// What the IS-900 emulator plays: a BVH clip turned into tracker readings by the sensor
// simulator (sparsecap/sim/sensor_simulator.h: mounting offsets, noise, a T-pose hold first),
// for the five sensors of a preset (tools/bake/bake.h make_sensor_set: pelvis, lhand, rhand,
// lankle, rankle), which become stations 1-5 in that order.
//
// Host-side: allocates, throws std::invalid_argument (or the bake's errors) on bad input.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "sparsecap/core/tracker_sample.h"
#include "sparsecap/sim/sensor_simulator.h"

namespace sparsecap::emu {

struct ClipPlaybackOptions {
  /// Tracker update rate the clip is resampled to; 0: the clip's true rate.
  double rate_hz = 0.0;
  /// Sensor simulation (seed, offsets, noise, T-pose hold); its defaults are evaluation.md's.
  sim::SimulationOptions simulation{};
  /// Sensor preset of tools/bake/bake.h; empty: the one that fits the clip's skeleton.
  std::string preset;
};

struct ClipPlayback {
  /// One frame per update cycle, sensors in preset order (station i + 1 is sensor i).
  std::vector<TrackerFrame> frames;
  std::vector<std::string> sensor_names;
  double rate_hz = 0.0;
  /// The clip's true rate and T-pose flag, from the clips.tsv found in the clip's folder or
  /// above (from_manifest), else the header's rate and no T-pose frame. Without a T-pose frame
  /// the performer holds the T-pose a bake gives such a skeleton (tools/bake/calibration_tpose.h:
  /// the rest pose when it is a T-pose, else a synthesised one), where the motion starts.
  double clip_fps = 0.0;
  bool frame0_is_tpose = false;
  bool from_manifest = false;
  /// Without a T-pose frame: the held T-pose was synthesised (the rest pose is no T-pose).
  bool tpose_synthesised = false;
  /// Frames of the arms-down hold and of the raise into the T-pose (0 without an arms-down
  /// hold); they come first.
  int arms_down_frames = 0;
  int arms_down_transition_frames = 0;
  /// Frames of the T-pose hold and of its blend into the motion, after the arms-down frames.
  int hold_frames = 0;
  int transition_frames = 0;
};

/// Loads and simulates clip. Throws std::invalid_argument naming the file when it cannot be read
/// or has no motion, or the preset does not fit its skeleton.
ClipPlayback simulate_clip_playback(const std::filesystem::path& clip, const ClipPlaybackOptions& options);

}  // namespace sparsecap::emu

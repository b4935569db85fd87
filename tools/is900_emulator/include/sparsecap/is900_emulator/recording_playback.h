// A tracker recording (docs/recording-format.md) as what the IS-900 emulator plays, so that the
// live daemon meets the inputs a replay reads: each recording sensor of the preset's names
// (pelvis, lhand, rhand, lankle, rankle) becomes station 1..5 in that order, with the
// recording's values unchanged (it is already in the IS-900 tracker frame, metres; quaternions
// normalised, as every consumer does), one update cycle per recording step.
//
// Host-side: allocates, throws std::invalid_argument naming the file and line on bad input.
#pragma once

#include <filesystem>

#include "sparsecap/is900_emulator/clip_playback.h"

namespace sparsecap::emu {

/// How far a step's time may lie from the uniform time line (first + k / rate), in steps.
inline constexpr double kRecordingTimeTolerance = 0.25;

/// Loads the recording. ClipPlayback::frames has one frame per step, sensors in preset order (a
/// sensor absent from a step is untracked and holds its last reading, replay::to_tracker_frames);
/// rate_hz = clip_fps = the recording's own rate, (steps - 1) / (last t - first t); sensor_names
/// the preset's. Throws when the file cannot be read or parsed, has fewer than two steps, lacks
/// one of the preset's sensors, or its steps are not evenly spaced (kRecordingTimeTolerance):
/// the emulator plays a fixed update rate.
ClipPlayback load_recording_playback(const std::filesystem::path& recording);

}  // namespace sparsecap::emu

// Sensor recordings (docs/recording-format.md) on the host: the format, reader and checks of
// the board (sparsecap/replay/recording.h, re-exported here) plus the writer. Allocates,
// reports errors as TextError, never throws.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "sparsecap/replay/recording.h"
#include "sparsecap/tools/text_error.h"

namespace sparsecap::sim {

using replay::check_recording;
using replay::kRecordingHeader;
using replay::kRecordingQuaternionTolerance;
using replay::map_sensors;
using replay::read_recording;
using replay::read_recording_file;
using replay::Recording;
using replay::RecordingReadResult;
using replay::RecordingSample;
using replay::RecordingStep;
using replay::to_tracker_frames;

/// Appends the header and one row per sample (LF endings). Every number is the shortest
/// decimal that reads back as the same float (double for t), so write -> read is exact. Fails,
/// leaving out unchanged, when check_recording fails.
std::optional<tools::TextError> write_recording(const Recording& recording, std::string& out);
/// Writes the recording to a file (replacing it).
std::optional<tools::TextError> write_recording_file(const std::filesystem::path& path, const Recording& recording);

}  // namespace sparsecap::sim

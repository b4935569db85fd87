// A tracker recording for the IS-900 emulator (recording_playback.h).
#include "sparsecap/is900_emulator/recording_playback.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "sparsecap/sim/recording.h"

namespace sparsecap::emu {

ClipPlayback load_recording_playback(const std::filesystem::path& path) {
  const sim::RecordingReadResult read = sim::read_recording_file(path);
  if (!read.ok()) {
    throw std::invalid_argument(read.error->format(path.string()));
  }
  const sim::Recording& recording = read.recording;
  const std::size_t steps = recording.steps.size();
  if (steps < 2) throw std::invalid_argument(path.string() + ": fewer than two time steps");
  SensorSet set;
  for (const char* name : {"pelvis", "lhand", "rhand", "lankle", "rankle"}) {
    if (recording.find_sensor(name) < 0) throw std::invalid_argument(path.string() + ": no sensor '" + name + "'");
    (void)set.add(name, 0);  // the joint is not used: only the names map the recording
  }
  const double first = recording.steps.front().time_s, last = recording.steps.back().time_s;
  const double rate = static_cast<double>(steps - 1) / (last - first);
  for (std::size_t k = 0; k < steps; ++k) {
    const double off = (recording.steps[k].time_s - first) * rate - static_cast<double>(k);
    if (std::abs(off) > kRecordingTimeTolerance) {
      throw std::invalid_argument(
          path.string() + ": step " + std::to_string(k) + " at t = " + std::to_string(recording.steps[k].time_s) +
          " s is off the recording's " + std::to_string(rate) + " Hz time line (the emulator plays a fixed rate)");
    }
  }
  ClipPlayback out;
  out.frames = sim::to_tracker_frames(recording, set);
  for (TrackerFrame& f : out.frames) {
    for (int i = 0; i < f.sensor_count; ++i) {
      TrackerSample& s = f.samples[static_cast<std::size_t>(i)];
      s.orientation.normalize();
    }
  }
  for (int i = 0; i < set.count; ++i)
    out.sensor_names.emplace_back(set.sensors[static_cast<std::size_t>(i)].name_view());
  out.rate_hz = out.clip_fps = rate;
  return out;
}

}  // namespace sparsecap::emu

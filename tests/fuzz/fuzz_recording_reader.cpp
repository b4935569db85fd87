// libFuzzer target: any bytes go to the tracker recording reader (CSV, docs/recording-format.md),
// which must return a recording or an error with its line and never crash. A recording it
// accepts must pass the writer's checks and convert to tracker frames (through the shared
// plausibility check) with one frame per step.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>
#include <vector>

#include "fuzz_support.h"
#include "sparsecap/replay/recording.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace sparsecap;
  using fuzz::require;
  const std::string_view text = fuzz::input_text(data, size);
  const replay::RecordingReadResult read = replay::read_recording(text);
  if (!read.ok()) {
    require(!read.error->message.empty() && read.error->line >= 1);
    return 0;
  }
  const replay::Recording& rec = read.recording;
  require(!replay::check_recording(rec).has_value());
  SensorSet set;
  for (std::size_t i = 0; i < rec.sensors.size() && i < static_cast<std::size_t>(kMaxSensors); ++i) {
    (void)set.add(rec.sensors[i], static_cast<JointIndex>(i));
  }
  std::uint64_t rejected = 0;
  const std::vector<TrackerFrame> frames = replay::to_tracker_frames(rec, set, &rejected);
  require(frames.size() == rec.steps.size());
  for (const TrackerFrame& f : frames) {
    for (int i = 0; i < f.sensor_count; ++i) {
      const TrackerSample& s = f.samples[static_cast<std::size_t>(i)];
      require(!s.tracked || s.position.norm() <= SampleGateOptions{}.max_range_m);
    }
  }
  const replay::StepTiming timing = replay::step_timing(rec);
  require(timing.median_step_s >= 0.0 && timing.gaps >= 0);
  return 0;
}

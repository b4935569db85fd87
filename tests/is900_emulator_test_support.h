// What the IS-900 emulator suites share: the clip they play and a sink collecting the events a
// parser decodes from the emulator's stream.
#pragma once

#include <vector>

#include "sparsecap/hal/is900_protocol.h"
#include "sparsecap/is900_emulator/clip_playback.h"
#include "test_support.h"

namespace sparsecap::test {

/// A short cmu-daz clip with a frame-0 T-pose at a true 60 fps (2.5 s).
inline std::filesystem::path is900_emulator_clip() { return mocap_dir() / "cmu-daz" / "088" / "88_05.bvh"; }

/// The clip through the sensor simulator at its own rate, seed 7.
inline const emu::ClipPlayback& is900_emulator_playback() {
  static const emu::ClipPlayback playback = [] {
    emu::ClipPlaybackOptions options;
    options.simulation.seed = 7;
    return emu::simulate_clip_playback(is900_emulator_clip(), options);
  }();
  return playback;
}

/// Binary, centimetres, stations 1-5 with the recommended list 2,11,21,40,1 feeding sensors 0-4.
inline hal::Is900Config is900_recommended_config(hal::Is900Mode mode = hal::Is900Mode::binary,
                                                 hal::Is900Units units = hal::Is900Units::centimetres) {
  hal::Is900Config config;
  config.format.mode = mode;
  config.format.units = units;
  for (int i = 0; i < 5; ++i) {
    (void)config.add_station(hal::is900_station_id(i), hal::Is900OutputList::recommended(), i);
  }
  return config;
}

/// Every event, with the time (of the caller's clock) of the feed that delivered it.
struct CollectingSink : hal::Is900EventSink {
  struct Data {
    hal::Is900DataEvent event;
    double received_s = 0.0;
  };
  std::vector<Data> data;
  std::vector<hal::Is900StatusEvent> status;
  std::vector<hal::Is900OutputListEvent> output_lists;
  std::vector<hal::Is900StationStateEvent> station_states;
  std::vector<hal::Is900TimestampModeEvent> timestamp_modes;
  std::vector<hal::Is900TextEvent> texts;
  double now_s = 0.0;

  void on_data(const hal::Is900DataEvent& e) override { data.push_back({e, now_s}); }
  void on_status(const hal::Is900StatusEvent& e) override { status.push_back(e); }
  void on_output_list(const hal::Is900OutputListEvent& e) override { output_lists.push_back(e); }
  void on_station_state(const hal::Is900StationStateEvent& e) override { station_states.push_back(e); }
  void on_timestamp_mode(const hal::Is900TimestampModeEvent& e) override { timestamp_modes.push_back(e); }
  void on_text(const hal::Is900TextEvent& e) override { texts.push_back(e); }
};

}  // namespace sparsecap::test

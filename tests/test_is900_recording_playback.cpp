// `sim-is900 --recording` (recording_playback.h): a tracker recording played by the emulator
// reaches a host as the recording's own values. The stream is decoded through the hal parser
// (binary, centimetres, the daemon's list 2,11,21,40,1) and compared with the CSV within the
// wire format's precision (float32 centimetres, float32 quaternions).
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include <unistd.h>

#include "is900_emulator_test_support.h"
#include "sparsecap/is900_emulator/is900_emulator.h"
#include "sparsecap/is900_emulator/recording_playback.h"
#include "sparsecap/sim/recording.h"

namespace sparsecap {
namespace {

std::filesystem::path write_file(const std::string& name, const std::string& text) {
  const std::filesystem::path p =
      std::filesystem::temp_directory_path() / (name + "-" + std::to_string(::getpid()) + ".csv");
  std::ofstream(p) << text;
  return p;
}

/// 90 steps at 60 Hz of six sensors (a head the preset does not use), in an order of their
/// own; lhand absent from step 3 and untracked in step 4; quaternions slightly off unit.
std::string recording_text() {
  std::string text = std::string(sim::kRecordingHeader) + "\n";
  const char* names[] = {"rankle", "head", "pelvis", "rhand", "lankle", "lhand"};
  for (int k = 0; k < 90; ++k) {
    const double t = 10.0 + k / 60.0;
    for (int s = 0; s < 6; ++s) {
      if (k == 3 && s == 5) continue;
      const float a = 0.05f * static_cast<float>(k) + static_cast<float>(s);
      const Quat q(Eigen::AngleAxisf(a, Vec3(0.3f, -0.5f, 0.8f).normalized()));
      const float scale = 1.0f + 4e-4f * static_cast<float>(s % 3);
      char row[256];
      std::snprintf(row, sizeof row, "%.9g,%s,%.7g,%.7g,%.7g,%.7g,%.7g,%.7g,%.7g,%d\n", t, names[s],
                    1.2345678 + 0.01 * k - 0.3 * s, -0.7654321 + 0.2 * s, -1.5 + 0.13 * s + 0.001 * k, scale * q.w(),
                    scale * q.x(), scale * q.y(), scale * q.z(), k == 4 && s == 5 ? 0 : 1);
      text += row;
    }
  }
  return text;
}

}  // namespace

TEST_CASE("a recording plays at its own rate, sensors in preset order, and decodes to its values") {
  const std::filesystem::path csv = write_file("sparsecap-recording-playback", recording_text());
  const emu::ClipPlayback playback = emu::load_recording_playback(csv);
  const sim::RecordingReadResult read = sim::read_recording_file(csv);
  std::filesystem::remove(csv);
  REQUIRE(read.ok());
  REQUIRE(playback.frames.size() == 90);
  CHECK(playback.rate_hz == doctest::Approx(60.0).epsilon(1e-6));
  REQUIRE(playback.sensor_names == std::vector<std::string>{"pelvis", "lhand", "rhand", "lankle", "rankle"});
  CHECK_FALSE(playback.frames[3].samples[1].tracked);  // absent from the step
  CHECK_FALSE(playback.frames[4].samples[1].tracked);  // tracked = 0
  CHECK(playback.frames[5].samples[1].tracked);

  // The emulator's binary stream, decoded as the daemon's driver configures it.
  emu::Is900EmulatorOptions options;
  options.update_rate_hz = playback.rate_hz;
  emu::Is900Emulator emulator(playback.frames, options);
  hal::Is900Parser parser;
  test::CollectingSink sink;
  std::vector<std::uint8_t> out;
  double t = 0.0;
  auto send = [&](const std::string& text) {
    emulator.receive({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}, t);
  };
  auto run = [&](double seconds) {
    for (const double end = t + seconds; t < end;) {
      t += 0.001;
      out.clear();
      emulator.advance(t, &out);
      sink.now_s = t;
      parser.feed(out, sink);
    }
  };
  run(0.2);
  send("c");
  run(0.1);
  send("u");
  for (int i = 1; i <= 5; ++i) send("O" + std::to_string(i) + ",2,11,21,40,1\r");
  send("f");
  send("MT\r");
  send("MZ\r");
  const double t_mz = t;
  run(0.05);
  parser.reset();
  REQUIRE(parser.configure(test::is900_recommended_config()) == Result::ok);
  sink = {};
  send("C");
  run(2.0);  // more than a pass: the recording loops
  REQUIRE(sink.data.size() > 5 * 100);

  const sim::Recording& rec = read.recording;
  int compared = 0;
  for (const test::CollectingSink::Data& d : sink.data) {
    const hal::Is900DataEvent& e = d.event;
    REQUIRE(e.has_timestamp);
    const auto cycle = static_cast<std::uint64_t>(std::llround((t_mz + e.timestamp * 1e-3) * playback.rate_hz));
    const std::size_t step = cycle % rec.steps.size();
    const int sensor = rec.find_sensor(playback.sensor_names[static_cast<std::size_t>(e.sensor_index)]);
    const sim::RecordingSample* sample = nullptr;
    for (const sim::RecordingSample& s : rec.steps[step].samples) {
      if (s.sensor == sensor) sample = &s;
    }
    INFO("step " << step << ", station " << e.station);
    if (sample == nullptr || !sample->tracked) {
      CHECK(e.tracking_status == 0);  // sent lost
      continue;
    }
    CHECK(e.tracking_status == 255);
    CHECK((e.sample.position - sample->position).cwiseAbs().maxCoeff() < 2e-6f);  // float32 cm
    const Quat expected = sample->orientation.normalized();
    CHECK(std::abs(e.sample.orientation.normalized().dot(expected)) > 1.0f - 1e-6f);
    ++compared;
  }
  CHECK(compared > 5 * 100);
}

TEST_CASE("start on stream: the recording begins with the host's first C, not at power-up") {
  const std::filesystem::path csv = write_file("sparsecap-recording-start", recording_text());
  const emu::ClipPlayback playback = emu::load_recording_playback(csv);
  std::filesystem::remove(csv);
  emu::Is900EmulatorOptions options;
  options.update_rate_hz = playback.rate_hz;
  options.start_on_stream = true;
  emu::Is900Emulator emulator(playback.frames, options);
  hal::Is900Parser parser;
  REQUIRE(parser.configure(test::is900_recommended_config()) == Result::ok);
  test::CollectingSink sink;
  std::vector<std::uint8_t> out;
  double t = 0.0;
  auto send = [&](const std::string& text) {
    emulator.receive({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}, t);
  };
  auto run = [&](double seconds, bool parse) {
    for (const double end = t + seconds; t < end;) {
      t += 0.001;
      out.clear();
      emulator.advance(t, &out);
      if (parse) parser.feed(out, sink);
    }
  };
  // 2.5 s of the power-up stream (longer than the recording's 1.5 s), then the host's set-up.
  run(2.5, false);
  CHECK(emulator.frame_of_cycle(100).samples[0].position == playback.frames[0].samples[0].position);  // not started
  send("c");
  run(0.1, false);
  send("u");
  for (int i = 1; i <= 5; ++i) send("O" + std::to_string(i) + ",2,11,21,40,1\r");
  send("f");
  run(0.1, false);
  send("C");
  run(0.1, true);
  REQUIRE(sink.data.size() >= 5);
  // The first cycle after C is the recording's first step.
  for (int i = 0; i < 5; ++i) {
    const hal::Is900DataEvent& e = sink.data[static_cast<std::size_t>(i)].event;
    const TrackerSample& first = playback.frames[0].samples[static_cast<std::size_t>(e.sensor_index)];
    CHECK((e.sample.position - first.position).cwiseAbs().maxCoeff() < 2e-6f);
  }
  const TrackerSample& second = playback.frames[1].samples[0];
  CHECK((sink.data[5].event.sample.position - second.position).cwiseAbs().maxCoeff() < 2e-6f);
}

TEST_CASE("a recording off its time line, or without a preset sensor, is refused") {
  std::string text = recording_text();
  // Step 50 half a step late.
  const std::string from = "\n10.8333333,", to = "\n10.8416667,";
  REQUIRE(text.find(from) != std::string::npos);
  for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + 1))
    text.replace(at, from.size(), to);
  const std::filesystem::path late = write_file("sparsecap-recording-late", text);
  CHECK_THROWS_AS((void)emu::load_recording_playback(late), std::invalid_argument);
  std::filesystem::remove(late);
  std::string no_rhand;
  std::stringstream lines(recording_text());
  for (std::string line; std::getline(lines, line);) {
    if (line.find(",rhand,") == std::string::npos) no_rhand += line + "\n";
  }
  const std::filesystem::path missing = write_file("sparsecap-recording-missing", no_rhand);
  try {
    (void)emu::load_recording_playback(missing);
    FAIL("no error");
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()).find("no sensor 'rhand'") != std::string::npos);
  }
  std::filesystem::remove(missing);
}

}  // namespace sparsecap

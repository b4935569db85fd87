// The IS-900 emulator's state machine (docs/is900-emulator.md) driven directly, its stream read
// back with the hal parser: the bring-up of is900.md, samples equal to the simulator's, every
// fault kind as the parser's counters see it, reboot and saved configuration, the link budget.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <stdexcept>
#include <string_view>

#include "is900_emulator_test_support.h"
#include "is900_test_support.h"
#include "sparsecap/bake/bake.h"
#include "sparsecap/is900_emulator/is900_emulator.h"
#include "sparsecap/sim/recording.h"

namespace sparsecap {
namespace {

using emu::FaultKind;
using emu::Is900Emulator;
using emu::Is900EmulatorOptions;
using test::CollectingSink;
using test::is900_emulator_playback;

/// The emulator, a parser on its stream and the caller's clock ticking every millisecond.
struct Bench {
  /// Plays the clip at rate_hz (its own rate by default).
  explicit Bench(Is900EmulatorOptions options, double rate_hz = 60.0)
      : emulator(is900_emulator_playback().frames, [&] {
          options.update_rate_hz = rate_hz;
          return options;
        }()) {}

  void send(std::string_view text) {
    emulator.receive({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}, t);
  }
  /// Advances in 1 ms ticks for seconds, feeding every write to the parser as it comes.
  void run(double seconds) {
    const auto ticks = static_cast<int>(std::lround(seconds / kTick));
    for (int i = 0; i < ticks; ++i) {
      ++tick;
      t = tick * kTick;
      out.clear();
      emulator.advance(t, &out);
      per_tick.push_back(static_cast<int>(out.size()));
      if (!out.empty()) largest_write = std::max(largest_write, out.size());
      sink.now_s = t;
      parser.feed(out, sink);
    }
  }
  /// The start-up of is900.md "What a robust driver does": c, S, units, output lists 2,11,21,40,1,
  /// f, MT, MZ, C; then a fresh parser configured to match. Checks the replies on the way.
  void bring_up(std::string_view mode = "f", std::string_view units = "u") {
    run(0.5);
    send("c");
    run(0.1);
    sink = {};
    send("S");
    run(0.05);
    REQUIRE(sink.status.size() == 1);
    CHECK_FALSE(sink.status[0].continuous);
    send(units);
    for (int i = 1; i <= 5; ++i) send("O" + std::to_string(i) + ",2,11,21,40,1\r");
    send(mode);
    send("MT\r");
    send("MZ\r");
    t_mz = t;
    send("S");
    send("O3\r");
    send("l*\r");
    send("MS\r");
    run(0.05);
    REQUIRE(sink.status.size() == 2);
    CHECK(sink.status[1].binary == (mode == "f"));
    CHECK(sink.status[1].centimetres == (units == "u"));
    REQUIRE(sink.output_lists.size() == 1);
    CHECK(sink.output_lists[0].station == '3');
    CHECK(std::vector<int>(sink.output_lists[0].codes.begin(),
                           sink.output_lists[0].codes.begin() + sink.output_lists[0].code_count) ==
          std::vector<int>{2, 11, 21, 40, 1});
    REQUIRE(sink.station_states.size() == 1);
    CHECK(sink.station_states[0].enabled_mask == 0x1Fu);
    REQUIRE(sink.timestamp_modes.size() == 1);
    CHECK(sink.timestamp_modes[0].mode == 0);
    CHECK(sink.data.empty());
    parser.reset();
    REQUIRE(parser.configure(test::is900_recommended_config(
                mode == "f" ? hal::Is900Mode::binary : hal::Is900Mode::ascii,
                units == "u" ? hal::Is900Units::centimetres : hal::Is900Units::inches)) == Result::ok);
    sink = {};
    at_stream = emulator.stats();
    send("C");
  }
  /// Stops streaming and sends what is queued, so that every record sent has been parsed.
  void drain() {
    send("c");
    for (int i = 0; i < 5000 && emulator.queued() > 0; ++i) run(0.001);
    run(0.01);
    REQUIRE(emulator.queued() == 0);
  }
  /// bring_up(), seconds of streaming, drain().
  void stream_for(double seconds) {
    bring_up();
    run(seconds);
    drain();
  }
  /// Data records of real stations sent since the bring-up's C.
  std::uint64_t records_sent() const { return sent_since_stream(&emu::Is900EmulatorStats::data_records); }
  /// The clip frame a record stamped ts (ms after MZ) carries.
  const TrackerFrame& frame_of(const hal::Is900DataEvent& e) const {
    const double cycle_s = t_mz + static_cast<double>(e.timestamp) * 1e-3;
    return emulator.frame_of_cycle(
        static_cast<std::uint64_t>(std::llround(cycle_s * emulator.options().update_rate_hz)));
  }
  /// True when the record equals the simulator's sample within tolerances.
  bool matches(const hal::Is900DataEvent& e, float position_tol, float quaternion_tol) const {
    const TrackerSample& s = frame_of(e).samples[static_cast<std::size_t>(e.sensor_index)];
    const Quat q = s.orientation.normalized();
    return (e.sample.position - s.position).cwiseAbs().maxCoeff() <= position_tol &&
           (e.sample.orientation.coeffs() - q.coeffs()).cwiseAbs().maxCoeff() <= quaternion_tol;
  }
  /// Decoded records equal to the simulator's samples (binary precision by default).
  std::size_t matching_records(float position_tol = 1e-5f, float quaternion_tol = 1e-5f) const {
    return static_cast<std::size_t>(
        std::count_if(sink.data.begin(), sink.data.end(),
                      [&](const CollectingSink::Data& d) { return matches(d.event, position_tol, quaternion_tol); }));
  }
  std::uint64_t sent_since_stream(std::uint64_t emu::Is900EmulatorStats::*field) const {
    return emulator.stats().*field - at_stream.*field;
  }

  static constexpr double kTick = 0.001;
  Is900Emulator emulator;
  hal::Is900Parser parser;
  CollectingSink sink;
  std::vector<std::uint8_t> out;
  std::vector<int> per_tick;
  std::size_t largest_write = 0;
  long tick = 0;
  double t = 0.0;
  double t_mz = 0.0;
  emu::Is900EmulatorStats at_stream{};
};

Is900EmulatorOptions with_faults(std::string_view faults) {
  Is900EmulatorOptions o;
  o.seed = 3;
  o.faults = emu::parse_faults(faults);
  return o;
}

}  // namespace

TEST_CASE("the playback is the sensor simulator's recording of the clip") {
  const emu::ClipPlayback& p = is900_emulator_playback();
  CHECK(p.from_manifest);
  CHECK(p.frame0_is_tpose);
  CHECK(p.rate_hz == doctest::Approx(60.0));
  CHECK(p.sensor_names == std::vector<std::string>{"pelvis", "lhand", "rhand", "lankle", "rankle"});
  CHECK(p.hold_frames == 90);  // 1.5 s of T-pose first
  // The same simulation done by hand: the true rate and the T-pose from clips.tsv, cmu-daz's set.
  const sim::SimulationSource source =
      sim::load_simulation_source(test::is900_emulator_clip(), 0.01f, 60.0, /*frame0_is_tpose=*/true);
  const SensorSet set = bake::make_sensor_set(source.skeleton, "cmu-daz", {}, MetricWeights{});
  sim::SimulationOptions options;
  options.seed = 7;
  const sim::Simulation s = sim::simulate(source.skeleton, &*source.tpose, source.motion, 60.0, set, options);
  const std::vector<TrackerFrame> frames = sim::to_tracker_frames(s.recording, set);
  REQUIRE(frames.size() == p.frames.size());
  for (std::size_t f = 0; f < frames.size(); f += 17) {
    for (int i = 0; i < 5; ++i) {
      CHECK(frames[f].samples[i].position == p.frames[f].samples[i].position);
      CHECK(frames[f].samples[i].orientation.coeffs() == p.frames[f].samples[i].orientation.coeffs());
    }
  }
}

TEST_CASE("bring-up, then the binary stream decodes to the simulator's samples") {
  Bench b(Is900EmulatorOptions{});
  b.stream_for(3.0);
  const hal::Is900Counters& c = b.parser.counters();
  CHECK(c.rejected_total() == 0);
  CHECK(c.bytes_skipped == 0);
  CHECK(c.records_accepted == b.records_sent());
  // 60 Hz x 5 stations fits the 115200 link (190 bytes a cycle): every cycle goes out.
  CHECK(b.sink.data.size() >= 895);
  CHECK(b.sink.data.size() <= 905);
  CHECK(b.sent_since_stream(&emu::Is900EmulatorStats::cycles_skipped) == 0);
  std::array<int, 5> per_station{};
  for (const auto& d : b.sink.data) {
    ++per_station[static_cast<std::size_t>(d.event.sensor_index)];
    CHECK(b.matches(d.event, 1e-5f, 1e-5f));
    CHECK(d.event.sample.tracked);
    CHECK(d.event.tracking_status == 255);
    CHECK(test::is900_data_event_sane(d.event, b.parser.config()));
  }
  for (int n : per_station) CHECK(n == doctest::Approx(180).epsilon(0.02));
  CHECK(test::is900_counters_consistent(b.parser));
}

TEST_CASE("ASCII in inches decodes within the fields' precision") {
  Bench b(Is900EmulatorOptions{});
  b.bring_up("F", "U");
  b.run(2.0);
  CHECK(b.parser.counters().rejected_total() == 0);
  REQUIRE(b.sink.data.size() > 100);
  // ASCII records are 78 bytes: 5 stations at 60 Hz need 23400 bytes/s, the link carries 11520,
  // so the box skips updates (the link sets the rate).
  CHECK(b.emulator.stats().cycles_skipped > 0);
  for (const auto& d : b.sink.data) {
    // %7.2f inches: 0.005 in = 0.127 mm; %7.4f quaternion components, then normalised.
    CHECK(b.matches(d.event, 0.00013f, 2e-4f));
  }
}

TEST_CASE("power-up: continuous ASCII in inches with list 2,4,1") {
  Bench b(Is900EmulatorOptions{});
  hal::Is900Config config;
  config.format.mode = hal::Is900Mode::ascii;
  config.format.units = hal::Is900Units::inches;
  const int codes[] = {2, 4, 1};
  hal::Is900OutputList list;
  REQUIRE(list.set(codes) == Result::ok);
  for (int i = 0; i < 5; ++i) REQUIRE(config.add_station(hal::is900_station_id(i), list, i) == Result::ok);
  REQUIRE(b.parser.configure(config) == Result::ok);
  b.run(1.0);
  // 47-byte records: 235 bytes a cycle, 49 cycles/s fit the link at most.
  CHECK(b.parser.counters().rejected_total() == 0);
  CHECK(b.sink.data.size() >= 5 * 45);
  CHECK(b.sink.data.size() <= 5 * 50);
  for (const auto& d : b.sink.data) {
    CHECK(d.event.has_position);
    CHECK(d.event.has_orientation);
    CHECK_FALSE(d.event.has_timestamp);
  }
}

TEST_CASE("polled mode, P, station enable, suspend and resume") {
  Bench b(Is900EmulatorOptions{});
  b.bring_up();
  b.send("c");
  b.run(0.1);
  b.sink = {};
  b.run(0.5);
  CHECK(b.sink.data.empty());
  b.send("P");
  b.run(0.05);
  CHECK(b.sink.data.size() == 5);
  b.send("l2,0\r");
  b.send("P");
  b.run(0.05);
  REQUIRE(b.sink.data.size() == 9);
  for (std::size_t i = 5; i < 9; ++i) CHECK(b.sink.data[i].event.station != '2');
  b.send("l2,1\rC");
  b.run(0.5);
  const std::size_t streaming = b.sink.data.size();
  CHECK(streaming > 9 + 140);
  b.send("\x13");  // ^S
  b.run(0.05);
  const std::size_t suspended_at = b.sink.data.size();
  b.run(0.5);
  CHECK(b.sink.data.size() == suspended_at);
  b.send("\x11");  // ^Q
  b.run(0.5);
  CHECK(b.sink.data.size() > suspended_at + 140);
  b.send("A1,0,0,0,1,0,0,0,1,0\rx1,0.2\rW");  // alignment, filter, unknown byte: ignored
  b.run(0.1);
  CHECK(b.emulator.stats().ignored_commands == 3);
  CHECK(b.parser.counters().rejected_total() == 0);
  CHECK(b.matching_records() == b.sink.data.size());
}

TEST_CASE("^Y reboots: silent, then the saved configuration; ^K saves") {
  Is900EmulatorOptions options;
  options.reboot_s = 2.0;
  Bench b(options);
  b.bring_up();
  b.run(1.0);
  b.send("\x19");
  const std::size_t before = b.per_tick.size();
  b.run(1.95);
  for (std::size_t i = before; i < b.per_tick.size(); ++i) CHECK(b.per_tick[i] == 0);
  CHECK(b.emulator.rebooting());
  b.run(0.1);
  CHECK_FALSE(b.emulator.rebooting());
  // Never saved: the factory state, streaming ASCII in inches again.
  CHECK(b.emulator.config().format.mode == hal::Is900Mode::ascii);
  CHECK(b.emulator.config().format.units == hal::Is900Units::inches);
  CHECK(b.emulator.config().continuous);
  CHECK(b.emulator.config().output_lists[0].size() == 3);
  const std::uint64_t rejected = b.parser.counters().rejected_total();
  const std::uint64_t skipped = b.parser.counters().bytes_skipped;
  b.run(0.5);
  // The binary parser no longer understands the stream: a driver must notice and reconfigure.
  CHECK(b.parser.counters().bytes_skipped + b.parser.counters().rejected_total() > skipped + rejected + 1000);

  // Configure again, save with ^K, reboot: back streaming binary with the recommended lists.
  b.bring_up();
  b.send("\x0b");
  b.run(0.5);
  CHECK(b.emulator.saved_config().continuous);
  b.send("\x19");
  b.run(1.9);
  b.parser.reset();
  b.sink = {};
  b.run(1.1);
  CHECK(b.emulator.config().format.mode == hal::Is900Mode::binary);
  CHECK(b.parser.counters().rejected_total() == 0);
  CHECK(b.sink.data.size() >= 290);
  // After a reboot the timestamps restart at the end of the boot.
  for (const auto& d : b.sink.data) CHECK(d.event.timestamp < 1100.0f);
  CHECK(b.emulator.stats().reboots == 2);
}

TEST_CASE("fault: split writes") {
  Bench b(with_faults("split:max=5:gap=2"));
  b.stream_for(3.0);
  CHECK(b.largest_write <= 5);
  CHECK(b.parser.counters().rejected_total() == 0);
  CHECK(b.parser.counters().records_accepted == b.records_sent());
  CHECK(b.sink.data.size() > 100);
  CHECK(b.matching_records() == b.sink.data.size());
}

TEST_CASE("fault: garbage between records") {
  Bench b(with_faults("garbage:p=0.2:max=8"));
  b.stream_for(3.0);
  const hal::Is900Counters& c = b.parser.counters();
  const std::uint64_t garbage = b.sent_since_stream(&emu::Is900EmulatorStats::garbage_bytes);
  CHECK(garbage > 300);
  // Every garbage byte is skipped, no good record is lost.
  CHECK(c.bytes_skipped == garbage);
  CHECK(c.resyncs > 0);
  CHECK(c.records_accepted == b.records_sent());
  CHECK(b.matching_records() == b.sink.data.size());
  CHECK(test::is900_counters_consistent(b.parser));
}

TEST_CASE("fault: bit flips") {
  Bench b(with_faults("bitflip:p=0.05"));
  b.stream_for(3.0);
  const hal::Is900Counters& c = b.parser.counters();
  const std::uint64_t sent = b.records_sent();
  const std::uint64_t flips = b.sent_since_stream(&emu::Is900EmulatorStats::bit_flips);
  CHECK(flips > 20);
  CHECK(c.rejected_total() > 0);
  CHECK(c.records_accepted <= sent);
  CHECK(c.records_accepted + flips >= sent);
  CHECK(b.matching_records() + flips >= sent);
  CHECK(test::is900_counters_consistent(b.parser));
}

TEST_CASE("fault: records of unknown stations") {
  Bench b(with_faults("unknown:p=0.3:station=7"));
  b.stream_for(3.0);
  const hal::Is900Counters& c = b.parser.counters();
  const std::uint64_t unknown = b.sent_since_stream(&emu::Is900EmulatorStats::unknown_station_records);
  CHECK(unknown > 30);
  CHECK(c.unknown_station_records == unknown);
  CHECK(c.rejected_total() == 0);
  CHECK(c.records_accepted == b.records_sent());
  for (const auto& d : b.sink.data) CHECK(d.event.station != '7');
}

TEST_CASE("fault: silence") {
  Bench b(with_faults("silence:at=2:for=1.5"));
  b.bring_up();
  b.run(3.5);
  b.drain();
  REQUIRE(b.sink.data.size() > 2);
  double longest_gap = 0.0;
  for (std::size_t i = 1; i < b.sink.data.size(); ++i) {
    longest_gap = std::max(longest_gap, b.sink.data[i].received_s - b.sink.data[i - 1].received_s);
  }
  CHECK(longest_gap == doctest::Approx(1.5).epsilon(0.03));
  CHECK(b.parser.counters().rejected_total() == 0);
  CHECK(b.parser.counters().records_accepted == b.records_sent());
}

TEST_CASE("fault: reboot mid-stream") {
  Bench b(with_faults("reboot:at=2"));
  b.bring_up();
  b.run(1.5);  // until t = 2.2 s: reboot at 2 s
  CHECK(b.emulator.rebooting());
  const std::size_t silent_from = b.per_tick.size();
  b.run(1.7);  // until 3.9 s, still booting (2 s)
  for (std::size_t i = silent_from; i < b.per_tick.size(); ++i) CHECK(b.per_tick[i] == 0);
  b.run(0.2);
  CHECK_FALSE(b.emulator.rebooting());
  CHECK(b.emulator.stats().reboots == 1);
  CHECK(b.emulator.config().format.mode == hal::Is900Mode::ascii);  // factory again
}

TEST_CASE("fault: lost tracking freezes the position") {
  Bench b(with_faults("lost:station=2:at=2:for=1"));
  b.bring_up();
  b.run(3.0);
  int lost = 0;
  int tracked_after = 0;
  Vec3 frozen = Vec3::Zero();
  for (const auto& d : b.sink.data) {
    const hal::Is900DataEvent& e = d.event;
    const double cycle_s = b.t_mz + e.timestamp * 1e-3;
    const bool in_window = cycle_s >= 2.0 && cycle_s < 3.0;
    if (e.station != '2' || !in_window) {
      CHECK(e.sample.tracked);
      CHECK(b.matches(e, 1e-5f, 1e-5f));
      tracked_after += (e.station == '2' && cycle_s >= 3.0) ? 1 : 0;
      continue;
    }
    CHECK_FALSE(e.sample.tracked);
    CHECK(e.tracking_status == 0);
    if (lost++ == 0) frozen = e.sample.position;
    CHECK(e.sample.position == frozen);
    // Orientation keeps updating.
    const TrackerSample& s = b.frame_of(e).samples[1];
    CHECK((e.sample.orientation.coeffs() - s.orientation.normalized().coeffs()).cwiseAbs().maxCoeff() <= 1e-5f);
  }
  CHECK(lost == doctest::Approx(60).epsilon(0.05));
  CHECK(tracked_after > 20);
  CHECK(static_cast<std::uint64_t>(lost) == b.sent_since_stream(&emu::Is900EmulatorStats::lost_samples));
}

TEST_CASE("fault: 54-byte status records") {
  Bench b(with_faults("status54"));
  b.run(0.2);
  b.send("cS");
  b.run(0.3);
  REQUIRE(b.sink.status.size() == 1);
  CHECK(b.sink.status[0].record_bytes == 54);
  Bench full(Is900EmulatorOptions{});
  full.send("cS");
  full.run(0.3);
  REQUIRE(full.sink.status.size() == 1);
  CHECK(full.sink.status[0].record_bytes == 55);
}

TEST_CASE("throttling: no second carries more than baud / 10 bytes") {
  for (const int baud : {9600, 38400, 115200}) {
    CAPTURE(baud);
    Is900EmulatorOptions options;
    options.baud = baud;
    Bench b(options, 180.0);  // more cycles than any of these links carries
    b.run(4.0);
    long window = 0;
    long most = 0;
    for (std::size_t i = 0; i < b.per_tick.size(); ++i) {
      window += b.per_tick[i];
      if (i >= 1000) window -= b.per_tick[i - 1000];
      most = std::max(most, window);
    }
    CHECK(most <= baud / 10);
    CHECK(most >= baud / 10 * 9 / 10);  // and a saturated link is used
    CHECK(b.emulator.stats().cycles_skipped > 0);
  }
}

TEST_CASE("at 120 Hz the link, not the tracker, sets the rate") {
  Bench b(Is900EmulatorOptions{}, 120.0);
  b.stream_for(3.0);
  // 190 bytes a cycle on 11520 bytes/s: at most 60.6 cycles/s, on the 120 Hz grid every other.
  const double per_station_hz = static_cast<double>(b.sink.data.size()) / 5.0 / 3.0;
  CHECK(per_station_hz == doctest::Approx(60.0).epsilon(0.03));
  CHECK(b.parser.counters().rejected_total() == 0);
  CHECK(b.matching_records() == b.sink.data.size());
}

TEST_CASE("the clip stops at its end without --loop") {
  Is900EmulatorOptions options;
  options.loop = false;
  Bench b(options);
  const double clip_s = static_cast<double>(b.emulator.frame_count()) / 60.0;
  b.run(clip_s - 0.5);
  CHECK_FALSE(b.emulator.finished());
  b.run(1.0);
  CHECK(b.emulator.finished());
}

TEST_CASE("fault lists") {
  const std::vector<emu::FaultSpec> f =
      emu::parse_faults("split:max=4:gap=1,garbage:p=0.5,lost:station=b:at=1:for=2:every=10,status54,reboot");
  REQUIRE(f.size() == 5);
  CHECK(f[0].kind == FaultKind::split);
  CHECK(f[0].max_bytes == 4);
  CHECK(f[0].gap_ms == 1.0);
  CHECK(f[1].p == 0.5);
  CHECK(f[1].max_bytes == 8);
  CHECK(f[2].station == 'B');
  CHECK(f[2].every_s == 10.0);
  CHECK(f[3].kind == FaultKind::short_status);
  CHECK(f[4].at_s == 10.0);
  for (const emu::FaultSpec& one : f) {
    const std::vector<emu::FaultSpec> again = emu::parse_faults(emu::format_fault(one));
    REQUIRE(again.size() == 1);
    CHECK(emu::format_fault(again[0]) == emu::format_fault(one));
  }
  CHECK(emu::parse_faults("").empty());
  const std::vector<emu::FaultSpec> g = emu::parse_faults("units,units:count=0:at=1:for=2,nolist");
  REQUIRE(g.size() == 3);
  CHECK(g[0].kind == FaultKind::units_ignored);
  CHECK(g[0].count == 1);
  CHECK(g[0].at_s == 0.0);
  CHECK(g[0].for_s == 0.0);
  CHECK(g[1].count == 0);
  CHECK(g[1].for_s == 2.0);
  CHECK(g[2].kind == FaultKind::no_list_reply);
  for (const emu::FaultSpec& one : g)
    CHECK(emu::format_fault(emu::parse_faults(emu::format_fault(one))[0]) == emu::format_fault(one));
  for (const char* bad : {"noise", "split:p=0.1", "garbage:p=2", "lost:station=Z", "silence:for=3:every=2",
                          "split:max=0", "bitflip:p", "garbage:max=1.5", "at=3", "units:count=1.5", "units:count=-1",
                          "units:every=2", "nolist:at=1", "lost:count=2"}) {
    CAPTURE(bad);
    CHECK_THROWS_AS(emu::parse_faults(bad), std::invalid_argument);
  }
}

TEST_CASE("saved-configuration lists (--saved-config): changes to a base, written back in full") {
  const emu::Is900BoxConfig factory = emu::factory_config(2);
  CHECK(emu::format_box_config(factory) == "continuous,ascii,inches,ms,list=2:4:1,enabled=12");
  const emu::Is900BoxConfig c =
      emu::parse_box_config("polled,binary,cm,us,list=2:11:21:40:1,listB=2:11:1,enabled=14b", factory);
  CHECK_FALSE(c.continuous);
  CHECK(c.format.mode == hal::Is900Mode::binary);
  CHECK(c.format.units == hal::Is900Units::centimetres);
  CHECK(c.timestamp_us);
  CHECK(c.enabled_mask == (1u << 0 | 1u << 3 | 1u << 10));
  CHECK(c.output_lists[3].codes().size() == 5);
  CHECK(c.output_lists[10].codes().size() == 3);
  const std::string text = emu::format_box_config(c);
  CHECK(text == "polled,binary,cm,us,list=2:11:21:40:1,listB=2:11:1,enabled=14B");
  // Read back onto any base, the same configuration.
  CHECK(emu::format_box_config(emu::parse_box_config(text, emu::factory_config(0))) == text);
  // Unchanged settings keep the base's; an empty list is the base.
  const emu::Is900BoxConfig polled = emu::parse_box_config("polled", factory);
  CHECK(emu::format_box_config(polled) == "polled,ascii,inches,ms,list=2:4:1,enabled=12");
  CHECK(emu::format_box_config(emu::parse_box_config("", factory)) == emu::format_box_config(factory));
  CHECK(emu::parse_box_config("enabled=none", factory).enabled_mask == 0u);
  for (const char* bad :
       {"streaming", "polled,continuous", "cm,cm", "list=", "list=2:3:1", "list=2,11", "list=2::1",
        "list=1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1:1", "listD=2:1", "list4=2:1,list=2:1",
        "list4=2:1,list4=2:4:1", "enabled=", "enabled=1Z", "enabled=11", "polled=1", "enabled"}) {
    CAPTURE(bad);
    CHECK_THROWS_AS((void)emu::parse_box_config(bad, factory), std::invalid_argument);
  }
  // The emulator powers up in it.
  Is900EmulatorOptions options;
  options.saved_config = emu::parse_box_config("polled,binary", emu::factory_config(5));
  Bench b(options);
  b.run(0.3);
  CHECK(b.emulator.stats().cycles == 0);
  CHECK(b.emulator.config().format.mode == hal::Is900Mode::binary);
}

}  // namespace sparsecap

namespace sparsecap {
namespace {

/// Frames a stream the way VRPN's vrpn_Tracker_Fastrak (IS-900 mode, timestamps on) does: sync
/// on `0`, a station `1`..num_stations, then a 36-byte report (header, position, quaternion,
/// timestamp, space) whose third byte is a blank or a letter and whose last byte is a blank.
/// A bad report drops it and syncs again. Returns the good reports per station.
struct VrpnFramer {
  int num_stations = 4;
  std::array<int, 4> reports{};
  int resyncs = 0;
  void feed(const std::vector<std::uint8_t>& bytes) {
    for (const std::uint8_t b : bytes) {
      buffer.push_back(b);
      if (buffer.size() == 1 && b != '0') {
        buffer.clear();
        ++resyncs;
      } else if (buffer.size() == 2 && (b < '1' || b >= '1' + num_stations)) {
        buffer.clear();
        ++resyncs;
      } else if (buffer.size() == 36) {
        const bool ok = (buffer[2] == ' ' || std::isalpha(buffer[2]) != 0) && buffer[35] == ' ';
        if (ok) {
          ++reports[static_cast<std::size_t>(buffer[1] - '1')];
        } else {
          ++resyncs;
        }
        buffer.clear();
      }
    }
  }
  std::vector<std::uint8_t> buffer;
};

}  // namespace

TEST_CASE("VRPN's driver, byte for byte: 4 stations, list 2,11,21,0 (a space last, no CR LF), records framed") {
  Is900EmulatorOptions options;
  options.stations = 4;
  Bench b(options);
  CHECK(b.emulator.station_count() == 4);
  std::vector<std::uint8_t> wire;  // everything after VRPN's C, as VRPN reads it
  bool streaming = false;
  const auto run = [&](double seconds) {
    const auto ticks = static_cast<int>(std::lround(seconds / Bench::kTick));
    for (int i = 0; i < ticks; ++i) {
      b.t = ++b.tick * Bench::kTick;
      b.out.clear();
      b.emulator.advance(b.t, &b.out);
      if (streaming) wire.insert(wire.end(), b.out.begin(), b.out.end());
      b.sink.now_s = b.t;
      b.parser.feed(b.out, b.sink);
    }
  };
  // The sequence of ../shared/docs/is900.md "What VRPN's driver sends": c, about 4 s (VRPN
  // sleeps 2 s, flushes, sleeps 2 s), S and 1 s for the reply, the lists 50 ms apart, the
  // filters 1 s apart, f, C, then MT and MZ in one write.
  run(0.5);
  b.send("c");
  run(4.0);
  b.sink = {};
  b.send("S");
  run(1.0);
  REQUIRE(b.sink.status.size() == 1);  // VRPN checks the first byte ('2') and the last (LF)
  for (int station = 1; station <= 4; ++station) {
    b.send("O" + std::to_string(station) + ",2,11,21,0\r");
    run(0.05);
  }
  b.send("x0.2,0.2,0.8,0.8\r");
  run(1.0);
  b.send("v0.2,0.2,0.8,0.8\r");
  run(1.0);
  b.send("f");
  streaming = true;
  b.send("C");
  b.send("MT\rMZ\r");
  b.t_mz = b.t;
  for (int slot = 0; slot < 4; ++slot) {
    const auto codes = b.emulator.config().output_lists[static_cast<std::size_t>(slot)].codes();
    CHECK(std::vector<int>(codes.begin(), codes.end()) == std::vector<int>{2, 11, 21, 0});
  }
  CHECK(b.emulator.config().format.mode == hal::Is900Mode::binary);
  CHECK(b.emulator.config().format.units == hal::Is900Units::inches);  // VRPN never sets them
  // The product's parser, configured as VRPN configured the box.
  hal::Is900Config config;
  config.format.units = hal::Is900Units::inches;
  hal::Is900OutputList vrpn_list;
  const int codes[] = {2, 11, 21, 0};
  REQUIRE(vrpn_list.set(codes) == Result::ok);
  CHECK(vrpn_list.record_bytes(config.format) == 36);
  for (int i = 0; i < 4; ++i) REQUIRE(config.add_station(hal::is900_station_id(i), vrpn_list, i) == Result::ok);
  b.parser.reset();
  REQUIRE(b.parser.configure(config) == Result::ok);
  b.sink = {};
  run(2.0);
  // VRPN's own framing: every report good, every station reporting at the emulator's rate.
  VrpnFramer vrpn;
  vrpn.feed(wire);
  MESSAGE("VRPN framing: reports per station " << vrpn.reports[0] << " " << vrpn.reports[1] << " " << vrpn.reports[2]
                                               << " " << vrpn.reports[3] << ", resyncs " << vrpn.resyncs);
  CHECK(vrpn.resyncs == 0);
  for (const int n : vrpn.reports) CHECK(n >= 115);  // 60 Hz for 2 s
  // The product's parser frames the same records, no CR LF in them.
  const hal::Is900Counters& c = b.parser.counters();
  CHECK(c.rejected_total() == 0);
  CHECK(c.resyncs == 0);
  CHECK(c.unknown_station_records == 0);
  std::array<int, 4> per_sensor{};
  for (const CollectingSink::Data& d : b.sink.data) {
    CHECK(test::is900_data_event_sane(d.event, b.parser.config()));
    CHECK(d.event.has_timestamp);
    ++per_sensor[static_cast<std::size_t>(d.event.sensor_index)];
  }
  for (int i = 0; i < 4; ++i)
    CHECK(per_sensor[static_cast<std::size_t>(i)] == vrpn.reports[static_cast<std::size_t>(i)]);
  CHECK(b.matching_records() == b.sink.data.size());
}

TEST_CASE("faults: u/U ignored, O{n} queries unanswered") {
  Bench b(with_faults("units:count=2,nolist"));
  b.run(0.2);
  b.send("c");
  b.run(0.1);
  b.sink = {};
  for (const char* units : {"u", "u", "u"}) {
    b.send(units);
    b.send("S");
  }
  b.send("O2,2,11,21,40,1\r");
  b.send("O2\r");
  b.run(0.05);
  REQUIRE(b.sink.status.size() == 3);
  CHECK_FALSE(b.sink.status[0].centimetres);  // the first two u dropped
  CHECK_FALSE(b.sink.status[1].centimetres);
  CHECK(b.sink.status[2].centimetres);
  CHECK(b.emulator.stats().units_ignored == 2);
  CHECK(b.sink.output_lists.empty());  // set, but not answered
  CHECK(b.emulator.stats().list_queries_unanswered == 1);
  CHECK(b.emulator.config().output_lists[1].codes().size() == 5);
  Bench window(with_faults("units:count=0:at=1:for=0.5"));
  window.run(1.2);
  window.send("u");
  window.run(0.5);
  CHECK(window.emulator.config().format.units == hal::Is900Units::inches);
  window.send("u");
  CHECK(window.emulator.config().format.units == hal::Is900Units::centimetres);
}

TEST_CASE("station IDs: sensors on ports 1, 3, 5; a saved configuration that does not stream") {
  Is900EmulatorOptions options;
  options.station_ids = "135";
  options.saved_config = emu::factory_config(5);  // stations 1-5 enabled; 2 and 4 have no sensor
  options.saved_config->continuous = false;
  Bench b(options);
  CHECK(b.emulator.station_count() == 3);
  b.run(0.5);
  CHECK(b.emulator.stats().cycles == 0);  // switched on polled
  b.send("l*\r");
  b.run(0.05);
  REQUIRE(b.sink.station_states.size() == 1);
  CHECK(b.sink.station_states[0].enabled_mask == 0x15u);
  b.parser.reset();
  REQUIRE(b.parser.configure(test::is900_recommended_config()) == Result::ok);
  for (int i = 1; i <= 5; ++i) b.send("O" + std::to_string(i) + ",2,11,21,40,1\r");
  b.send("ufMZ\rC");
  b.sink = {};
  b.run(0.5);
  REQUIRE(b.sink.data.size() >= 3 * 25);
  for (std::size_t i = 0; i < b.sink.data.size(); ++i) {
    const hal::Is900DataEvent& e = b.sink.data[i].event;
    CHECK(e.station == "135"[i % 3]);  // in station order, sensor 0, 1, 2 of the clip
    const TrackerSample& sent = b.emulator
                                    .frame_of_cycle(static_cast<std::uint64_t>(
                                        std::llround((b.emulator.timestamp_zero_s() + e.timestamp * 1e-3) * 60.0)))
                                    .samples[i % 3];
    CHECK((e.sample.position - sent.position).cwiseAbs().maxCoeff() < 1e-5f);
  }
  b.send("c");
  for (const char* ids : {"11", "1D", "1234567", "12"}) {
    CAPTURE(ids);
    Is900EmulatorOptions o;
    o.station_ids = ids;
    if (std::string_view(ids) == "12") o.stations = 3;
    CHECK_THROWS_AS(Is900Emulator(test::is900_emulator_playback().frames, o), std::invalid_argument);
  }
  // After a reboot: the saved configuration again (polled, binary off, inches).
  b.send("\x19");
  b.run(b.emulator.options().reboot_s + 0.1);
  CHECK_FALSE(b.emulator.config().continuous);
  CHECK(b.emulator.config().format.units == hal::Is900Units::inches);
}

TEST_CASE("--stations limits the box: absent stations send nothing and read 0 in l*") {
  Is900EmulatorOptions options;
  options.stations = 3;
  Bench b(options);
  b.run(0.2);
  b.send("c");
  b.run(0.2);
  b.sink = {};
  b.send("l*\r");
  b.send("l5,1\r");  // no sensor there: stays absent
  b.send("l*\r");
  b.run(0.05);
  REQUIRE(b.sink.station_states.size() == 2);
  for (const hal::Is900StationStateEvent& s : b.sink.station_states) {
    CHECK(s.enabled_mask == 0x7u);
    CHECK(std::string(s.flags.data(), static_cast<std::size_t>(s.flag_count)) == "111" + std::string(29, '0'));
  }
  hal::Is900Config config = test::is900_recommended_config();
  for (const char id : {'4', '5'}) REQUIRE(config.remove_station(id) == Result::ok);
  b.parser.reset();
  REQUIRE(b.parser.configure(config) == Result::ok);
  for (int i = 1; i <= 5; ++i) b.send("O" + std::to_string(i) + ",2,11,21,40,1\r");
  b.send("u");
  b.send("f");
  b.send("C");
  b.sink = {};
  b.run(1.0);
  CHECK(b.sink.data.size() > 150);
  for (const CollectingSink::Data& d : b.sink.data) CHECK(d.event.sensor_index < 3);
  CHECK(b.parser.counters().unknown_station_records == 0);
  CHECK_THROWS_AS(Is900Emulator(test::is900_emulator_playback().frames,
                                [] {
                                  Is900EmulatorOptions o;
                                  o.stations = 6;
                                  return o;
                                }()),
                  std::invalid_argument);
}

}  // namespace sparsecap

// libFuzzer target of the IS-900 parser (docs/is900-protocol.md). The first input byte picks the
// configuration (mode, units, whether status records set the units), the second the chunk
// sizes; the rest is the serial stream. The stream is parsed twice, in one call and in chunks,
// and both runs must give the same events and counters. Invariants: the counter identities,
// every data sample well formed (configured station, its sensor, finite, unit quaternion,
// tracked exactly when status is not 0), every system event within its documented bounds.
//   build-fuzz/tests/fuzz_is900_parser -max_total_time=60 -dict=tests/fuzz/is900.dict \
//       build-fuzz/is900-work tests/fuzz/corpus/is900
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "is900_test_support.h"
#include "sparsecap/hal/is900_protocol.h"

namespace {

using namespace sparsecap;
using namespace sparsecap::hal;

void require_at(bool condition, int line) {
  if (!condition) {
    std::fprintf(stderr, "fuzz_is900_parser: invariant of line %d violated\n", line);
    std::abort();
  }
}
#define require(condition) require_at((condition), __LINE__)

/// Checks every event and folds it into a hash, so two runs can be compared.
struct CheckingSink : Is900EventSink {
  const Is900Config* config = nullptr;
  std::uint64_t hash = 1469598103934665603ull;
  std::uint64_t events = 0;

  void mix(const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    for (std::size_t i = 0; i < n; ++i) hash = (hash ^ b[i]) * 1099511628211ull;
  }
  void on_data(const Is900DataEvent& e) override {
    ++events;
    require(test::is900_data_event_sane(e, *config));
    const float v[] = {
        e.sample.position.x(),    e.sample.position.y(),    e.sample.position.z(),    e.sample.orientation.w(),
        e.sample.orientation.x(), e.sample.orientation.y(), e.sample.orientation.z(), e.timestamp};
    mix(v, sizeof v);
    const std::uint8_t b[] = {
        static_cast<std::uint8_t>(e.station), e.status, e.buttons, e.joystick_x, e.joystick_y, e.tracking_status};
    mix(b, sizeof b);
  }
  void on_status(const Is900StatusEvent& e) override {
    ++events;
    require(e.record_bytes == kIs900StatusRecordBytes || e.record_bytes == kIs900StatusRecordBytesShort);
    require(e.flags < 0x1000 && e.binary == ((e.flags & 1) != 0) && e.centimetres == ((e.flags & 2) != 0) &&
            e.continuous == ((e.flags & 8) != 0));
    require(e.text_length >= 0 && e.text_length <= e.record_bytes - 7);
    mix(&e.flags, sizeof e.flags);
    mix(e.text.data(), static_cast<std::size_t>(e.text_length));
  }
  void on_output_list(const Is900OutputListEvent& e) override {
    ++events;
    require(e.code_count >= 0 && e.code_count <= kIs900MaxReplyCodes);
    for (int i = 0; i < e.code_count; ++i)
      require(e.codes[static_cast<std::size_t>(i)] >= 0 && e.codes[static_cast<std::size_t>(i)] <= 99);
    mix(e.codes.data(), sizeof(int) * static_cast<std::size_t>(e.code_count));
  }
  void on_station_state(const Is900StationStateEvent& e) override {
    ++events;
    require(e.flag_count >= 0 && e.flag_count <= kIs900StationStateFlags);
    for (int i = 0; i < e.flag_count; ++i)
      require(((e.enabled_mask >> i) & 1u) == (e.flags[static_cast<std::size_t>(i)] == '1' ? 1u : 0u));
    mix(&e.enabled_mask, sizeof e.enabled_mask);
  }
  void on_timestamp_mode(const Is900TimestampModeEvent& e) override {
    ++events;
    require(e.mode < 0x1000);
    mix(&e.mode, sizeof e.mode);
  }
  void on_text(const Is900TextEvent& e) override {
    ++events;
    require(e.text_length >= 3 && e.text_length <= kIs900MaxSystemRecordBytes - 1);
    require(e.type == '2' || e.type == '3');
    for (int i = 0; i < e.text_length; ++i) {
      const auto c = static_cast<std::uint8_t>(e.text[static_cast<std::size_t>(i)]);
      require(c >= 0x20 && c <= 0x7E);
    }
    mix(e.text.data(), static_cast<std::size_t>(e.text_length));
  }
};

Is900OutputList list_of(std::initializer_list<int> codes) {
  Is900OutputList list;
  const int* p = codes.begin();
  require(list.set(std::span<const int>(p, codes.size())) == Result::ok);
  return list;
}

Is900Config make_config(std::uint8_t selector) {
  Is900Config config;
  config.format.mode = (selector & 1) != 0 ? Is900Mode::ascii : Is900Mode::binary;
  config.format.units = (selector & 2) != 0 ? Is900Units::inches : Is900Units::centimetres;
  config.follow_status_units = (selector & 4) != 0;
  require(config.add_station('1', Is900OutputList::recommended(), 0) == Result::ok);
  require(config.add_station('3', Is900OutputList::position_quaternion(), 1) == Result::ok);
  require(config.add_station('5', list_of({2, 1}), Is900Config::kNotMapped) == Result::ok);
  require(config.add_station('2', list_of({2, 11, 21, 0}), 3) == Result::ok);  // VRPN's list: a space last, no CR LF
  if (config.format.mode == Is900Mode::binary) {
    require(config.add_station('B', list_of({18, 20, 22, 23, 1}), 2) == Result::ok);
  } else {
    require(config.add_station('B', list_of({0, 4, 2, 21, 22, 23, 40, 1}), 2) == Result::ok);
  }
  return config;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const Is900Config config = make_config(data[0]);
  const std::uint8_t chunk_seed = data[1];
  const std::span<const std::uint8_t> stream(data + 2, size - 2);

  Is900Parser whole;
  require(whole.configure(config) == Result::ok);
  CheckingSink a;
  a.config = &whole.config();
  whole.feed(stream, a);
  require(test::is900_counters_consistent(whole));
  require(whole.counters().bytes_received == stream.size());

  Is900Parser chunked;
  require(chunked.configure(config) == Result::ok);
  CheckingSink b;
  b.config = &chunked.config();
  std::size_t at = 0;
  std::uint32_t state = chunk_seed * 2654435761u + 1;
  while (at < stream.size()) {
    state = state * 1664525u + 1013904223u;
    const std::size_t n = std::min<std::size_t>(1 + (state >> 24) % 64, stream.size() - at);
    chunked.feed(stream.subspan(at, n), b);
    require(test::is900_counters_consistent(chunked));
    at += n;
  }
  require(a.hash == b.hash && a.events == b.events);
  const Is900Counters& ca = whole.counters();
  const Is900Counters& cb = chunked.counters();
  require(ca.bytes_in_records == cb.bytes_in_records && ca.bytes_skipped == cb.bytes_skipped &&
          ca.records_accepted == cb.records_accepted && ca.status_records == cb.status_records &&
          ca.unknown_station_records == cb.unknown_station_records && ca.resyncs == cb.resyncs &&
          ca.rejected == cb.rejected && whole.buffered() == chunked.buffered());
  require(a.events == ca.records_accepted + ca.status_records);
  return 0;
}

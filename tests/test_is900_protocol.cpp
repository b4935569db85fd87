// The IS-900 protocol parser and encoder (docs/is900-protocol.md): the example record of the
// protocol notes, every item in both modes, framing under split feeds, garbage, bit flips,
// unknown stations, system records, units, lost tracking, 16-bit items, odd quaternions.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "is900_test_support.h"
#include "sparsecap/hal/is900_encoder.h"
#include "sparsecap/hal/is900_protocol.h"

using namespace sparsecap;
using namespace sparsecap::hal;

namespace {

using Bytes = std::vector<std::uint8_t>;

/// Records every event, and a line of text per event with floats in hex (exact comparison).
struct Recorder : Is900EventSink {
  std::vector<Is900DataEvent> data;
  std::vector<Is900StatusEvent> status;
  std::vector<Is900OutputListEvent> lists;
  std::vector<Is900StationStateEvent> states;
  std::vector<Is900TimestampModeEvent> modes;
  std::vector<Is900TextEvent> texts;
  std::vector<std::string> log;

  void on_data(const Is900DataEvent& e) override {
    data.push_back(e);
    char line[256];
    const Quat& q = e.sample.orientation;
    std::snprintf(line, sizeof line, "D %c %d %02x p %a %a %a q %a %a %a %a t %d ts %a b %d j %d %d s %d", e.station,
                  e.sensor_index, e.status, e.sample.position.x(), e.sample.position.y(), e.sample.position.z(), q.w(),
                  q.x(), q.y(), q.z(), e.sample.tracked ? 1 : 0, e.timestamp, e.buttons, e.joystick_x, e.joystick_y,
                  e.tracking_status);
    log.emplace_back(line);
  }
  void on_status(const Is900StatusEvent& e) override {
    status.push_back(e);
    log.push_back("S " + std::to_string(e.flags) + " " + std::to_string(e.record_bytes));
  }
  void on_output_list(const Is900OutputListEvent& e) override {
    lists.push_back(e);
    log.push_back(std::string("O ") + e.station + " " + std::to_string(e.code_count));
  }
  void on_station_state(const Is900StationStateEvent& e) override {
    states.push_back(e);
    log.push_back("L " + std::to_string(e.enabled_mask));
  }
  void on_timestamp_mode(const Is900TimestampModeEvent& e) override {
    modes.push_back(e);
    log.push_back("M " + std::to_string(e.mode));
  }
  void on_text(const Is900TextEvent& e) override {
    texts.push_back(e);
    log.push_back("T " + std::string(e.text.data(), static_cast<std::size_t>(e.text_length)));
  }
};

Is900OutputList make_list(std::initializer_list<int> codes) {
  Is900OutputList list;
  const std::vector<int> v(codes);
  REQUIRE(list.set(v) == Result::ok);
  return list;
}

Is900Config one_station(const Is900OutputList& list, Is900Mode mode = Is900Mode::binary,
                        Is900Units units = Is900Units::centimetres) {
  Is900Config config;
  config.format.mode = mode;
  config.format.units = units;
  REQUIRE(config.add_station('1', list, 0) == Result::ok);
  return config;
}

Bytes encode(const Is900RecordValues& v, const Is900OutputList& list, const Is900Format& format) {
  std::array<std::uint8_t, kIs900MaxDataRecordBytes> out{};
  int size = 0;
  REQUIRE(encode_is900_data_record(v, list, format, out, &size) == Result::ok);
  REQUIRE(size == list.record_bytes(format));
  return Bytes(out.begin(), out.begin() + size);
}

Bytes text_bytes(const char* s) { return Bytes(s, s + std::strlen(s)); }

void append(Bytes& to, const Bytes& b) { to.insert(to.end(), b.begin(), b.end()); }

/// Feeds stream in chunks of the given sizes (cycled), checking the counter identities after
/// every call.
Recorder feed_chunked(Is900Parser& parser, const Bytes& stream, const std::vector<std::size_t>& chunks) {
  Recorder r;
  std::size_t at = 0;
  std::size_t k = 0;
  while (at < stream.size()) {
    const std::size_t n = std::min(chunks[k++ % chunks.size()], stream.size() - at);
    parser.feed(std::span<const std::uint8_t>(stream.data() + at, n), r);
    CHECK(test::is900_counters_consistent(parser));
    at += n;
  }
  return r;
}

Recorder feed_all(const Is900Config& config, const Bytes& stream, Is900Parser* out_parser = nullptr) {
  Is900Parser local;
  Is900Parser& parser = out_parser != nullptr ? *out_parser : local;
  REQUIRE(parser.configure(config) == Result::ok);
  Recorder r;
  parser.feed(stream, r);
  CHECK(test::is900_counters_consistent(parser));
  for (const auto& e : r.data) CHECK(test::is900_data_event_sane(e, parser.config()));
  return r;
}

float from_bytes(std::uint8_t b0, std::uint8_t b1, std::uint8_t b2, std::uint8_t b3) {
  const std::uint8_t b[4] = {b0, b1, b2, b3};
  float f;
  std::memcpy(&f, b, 4);
  return f;
}

// The 33-byte example of the protocol notes.
const Bytes kExample = {0x30, 0x31, 0x20, 0x00, 0x00, 0x20, 0x41, 0x00, 0x00, 0xa0, 0xc1,
                        0x00, 0x00, 0x16, 0x43, 0x00, 0x00, 0x80, 0x3f, 0,    0,    0,
                        0,    0,    0,    0,    0,    0,    0,    0,    0,    0x0d, 0x0a};

}  // namespace

TEST_CASE("station characters map to slots 0-11, lower case accepted") {
  CHECK(is900_station_slot('1') == 0);
  CHECK(is900_station_slot('9') == 8);
  CHECK(is900_station_slot('A') == 9);
  CHECK(is900_station_slot('c') == 11);
  CHECK(is900_station_slot('0') == -1);
  CHECK(is900_station_slot('D') == -1);
  CHECK(is900_station_slot('*') == -1);
  CHECK(is900_station_id(10) == 'B');
  CHECK(is900_station_id(12) == 0);
}

TEST_CASE("item sizes and record lengths follow the protocol table and the documented widths") {
  const Is900Format bin{};
  Is900Format asc;
  asc.mode = Is900Mode::ascii;
  const int codes[] = {0, 1, 2, 4, 11, 18, 19, 20, 21, 22, 23, 40};
  const int binary[] = {1, 2, 12, 12, 16, 6, 6, 8, 4, 1, 2, 1};
  const int ascii[] = {1, 2, 21, 21, 28, 0, 0, 0, 14, 4, 8, 4};
  for (int i = 0; i < 12; ++i) {
    CAPTURE(codes[i]);
    CHECK(is900_item_known(codes[i]));
    CHECK(is900_item_bytes(codes[i], bin) == binary[i]);
    CHECK(is900_item_bytes(codes[i], asc) == ascii[i]);
  }
  CHECK_FALSE(is900_item_known(3));
  CHECK(is900_item_bytes(3, bin) == 0);
  CHECK(Is900OutputList::position_quaternion().record_bytes(bin) == 33);
  CHECK(Is900OutputList::recommended().record_bytes(bin) == 38);
  CHECK(Is900OutputList::recommended().record_bytes(asc) == 72);
  CHECK(make_list({18, 20, 1}).record_bytes(asc) == 0);
}

TEST_CASE("output lists take any known codes in any order, CR LF last, elsewhere or nowhere") {
  Is900OutputList list;
  CHECK(list.set(std::vector<int>{}) == Result::invalid_argument);
  CHECK(list.set(std::vector<int>{2, 3, 1}) == Result::invalid_argument);
  CHECK(list.set(std::vector<int>(17, 0)) == Result::capacity_exceeded);
  CHECK(list.size() == 0);
  CHECK(list.set(std::vector<int>{0, 2, 1}) == Result::ok);
  CHECK(list.size() == 3);
  CHECK(list.contains(Is900Item::position));
  CHECK_FALSE(list.contains(Is900Item::quaternion));
  CHECK(list.ends_with_crlf());
  // VRPN's list ends in a space; the box takes lists without CR LF, or with it in the middle.
  CHECK(list.set(std::vector<int>{2, 11, 21, 0}) == Result::ok);
  CHECK_FALSE(list.ends_with_crlf());
  CHECK(list.has_marks());
  CHECK(list.record_bytes(Is900Format{}) == 36);
  CHECK(list.set(std::vector<int>{2, 1, 11, 1}) == Result::ok);
  CHECK(list.set(std::vector<int>{2, 11}) == Result::ok);
  CHECK_FALSE(list.has_marks());
}

TEST_CASE("records whose last item is a space, not CR LF, are framed by length and their marks") {
  const Is900OutputList vrpn = make_list({2, 11, 21, 0});
  Is900Config config;
  config.format.units = Is900Units::inches;
  for (int i = 0; i < 4; ++i) REQUIRE(config.add_station(is900_station_id(i), vrpn, i) == Result::ok);
  Bytes stream;
  Bytes torn;
  for (int k = 0; k < 10; ++k) {
    for (int i = 0; i < 4; ++i) {
      Is900RecordValues v;
      v.station = is900_station_id(i);
      v.position_m = Vec3(0.1f * i, -0.2f, 1.0f + 0.01f * k);
      v.orientation = is900_quat_from_euler_deg(10.0f * k, 5.0f * i, 0.0f);
      v.timestamp = 16.5f * static_cast<float>(k);
      const Bytes rec = encode(v, vrpn, config.format);
      REQUIRE(rec.size() == 36);
      CHECK(rec.back() == ' ');
      if (k == 3 && i == 1) {
        torn.assign(rec.begin(), rec.begin() + 20);  // a record cut short before a good one
        append(stream, torn);
      }
      append(stream, rec);
    }
  }
  for (const std::vector<std::size_t>& chunks :
       {std::vector<std::size_t>{1}, std::vector<std::size_t>{7, 3, 36}, std::vector<std::size_t>{stream.size()}}) {
    Is900Parser parser;
    REQUIRE(parser.configure(config) == Result::ok);
    const Recorder r = feed_chunked(parser, stream, chunks);
    REQUIRE(r.data.size() == 40);
    for (int n = 0; n < 40; ++n) {
      const Is900DataEvent& e = r.data[static_cast<std::size_t>(n)];
      CHECK(e.sensor_index == n % 4);
      CHECK(e.has_timestamp);
      CHECK(e.timestamp == 16.5f * static_cast<float>(n / 4));
      CHECK(e.sample.position.z() == doctest::Approx(1.0 + 0.01 * (n / 4)).epsilon(1e-5));
    }
    CHECK(parser.counters().bytes_skipped == torn.size());
  }
  // A record whose space item holds another byte is rejected as a bad mark.
  Bytes bad = encode(Is900RecordValues{}, vrpn, config.format);
  bad.back() = 'x';
  Is900Parser parser;
  const Recorder r = feed_all(config, bad, &parser);
  CHECK(r.data.empty());
  CHECK(parser.counters().rejected_for(Is900Reject::bad_terminator) == 1);
  // Records of a station nobody configured are skipped by the same marks.
  Is900RecordValues other;
  other.station = '7';
  Bytes mixed = encode(other, vrpn, config.format);
  append(mixed, encode(Is900RecordValues{}, vrpn, config.format));
  Is900Parser parser2;
  const Recorder r2 = feed_all(config, mixed, &parser2);
  CHECK(r2.data.size() == 1);
  CHECK(parser2.counters().unknown_station_records == 1);
  CHECK(parser2.counters().rejected_total() == 0);
}

TEST_CASE("a CR LF item in the middle of a list is checked where it sits") {
  const Is900OutputList list = make_list({2, 1, 11, 1});
  const Is900Config config = one_station(list);
  Is900RecordValues v;
  v.position_m = Vec3(0.5f, 0.25f, -1.0f);
  Bytes rec = encode(v, list, config.format);
  REQUIRE(rec.size() == 3 + 12 + 2 + 16 + 2);
  CHECK(rec[15] == 0x0D);
  CHECK(rec[16] == 0x0A);
  CHECK(feed_all(config, rec).data.size() == 1);
  rec[16] = 'z';
  CHECK(feed_all(config, rec).data.empty());
}

TEST_CASE("configuration refuses bad stations, sensors, widths and oversized records") {
  Is900Config config;
  const Is900OutputList list = Is900OutputList::recommended();
  CHECK(config.add_station('0', list, 0) == Result::invalid_argument);
  CHECK(config.add_station('D', list, 0) == Result::invalid_argument);
  CHECK(config.add_station('1', list, kMaxSensors) == Result::invalid_argument);
  CHECK(config.add_station('1', Is900OutputList{}, 0) == Result::invalid_argument);
  CHECK(config.add_station('2', list, 3) == Result::ok);
  CHECK(config.add_station('7', list, 3) == Result::invalid_argument);  // sensor 3 taken
  CHECK(config.add_station('b', list, 1) == Result::ok);
  CHECK(config.add_station('2', list, 3) == Result::ok);  // reconfiguring keeps its sensor
  CHECK(config.sensor_index(is900_station_slot('B')) == 1);
  CHECK(config.remove_station('7') == Result::not_found);
  CHECK(config.remove_station('B') == Result::ok);
  CHECK_FALSE(config.configured(is900_station_slot('B')));

  Is900Parser parser;
  Is900Config wide = config;
  wide.format.ascii_widths.buttons = 1;
  CHECK(parser.configure(wide) == Result::invalid_argument);
  wide = config;
  wide.quaternion_norm_tolerance = 0.0f;
  CHECK(parser.configure(wide) == Result::invalid_argument);
  Is900Config sixteen;
  REQUIRE(sixteen.add_station('1', make_list({18, 20, 1}), 0) == Result::ok);
  sixteen.format.mode = Is900Mode::ascii;
  CHECK(parser.configure(sixteen) == Result::invalid_argument);
  Is900Config huge;
  huge.format.mode = Is900Mode::ascii;
  huge.format.ascii_widths.quaternion_component = 16;
  REQUIRE(huge.add_station('1', make_list({11, 11, 11, 11, 11, 1}), 0) == Result::ok);  // 3 + 5*64 + 2
  CHECK(parser.configure(huge) == Result::capacity_exceeded);
  CHECK(parser.configure(config) == Result::ok);
}

TEST_CASE("the 33-byte example decodes to (10, -20, 150) cm and identity, and encodes back") {
  Is900Parser parser;
  const Recorder r = feed_all(one_station(Is900OutputList::position_quaternion()), kExample, &parser);
  REQUIRE(r.data.size() == 1);
  const Is900DataEvent& e = r.data[0];
  CHECK(e.station == '1');
  CHECK(e.sensor_index == 0);
  CHECK(e.status == ' ');
  CHECK(e.sample.position.x() == doctest::Approx(0.1).epsilon(1e-6));
  CHECK(e.sample.position.y() == doctest::Approx(-0.2).epsilon(1e-6));
  CHECK(e.sample.position.z() == doctest::Approx(1.5).epsilon(1e-6));
  CHECK(e.sample.orientation.w() == 1.0f);
  CHECK(e.sample.orientation.vec().isZero(0.0f));
  CHECK(e.sample.tracked);
  CHECK(e.has_position);
  CHECK(e.has_orientation);
  CHECK_FALSE(e.has_tracking_status);
  const Is900Counters& c = parser.counters();
  CHECK(c.bytes_received == 33);
  CHECK(c.bytes_in_records == 33);
  CHECK(c.records_accepted == 1);
  CHECK(c.bytes_skipped == 0);
  CHECK(c.resyncs == 0);
  CHECK(c.rejected_total() == 0);
  CHECK(parser.buffered() == 0);

  Is900RecordValues v;
  v.position_m = Vec3(0.1f, -0.2f, 1.5f);
  CHECK(encode(v, Is900OutputList::position_quaternion(), Is900Format{}) == kExample);
}

TEST_CASE("feeding byte by byte or in random chunks gives the same events and counters") {
  Is900Config config;
  REQUIRE(config.add_station('2', Is900OutputList::recommended(), 0) == Result::ok);
  REQUIRE(config.add_station('7', make_list({18, 20, 22, 23, 1}), 1) == Result::ok);
  REQUIRE(config.add_station('B', make_list({0, 2, 4, 21, 1}), 2) == Result::ok);
  Bytes stream;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int i = 0; i < 40; ++i) {
    Is900RecordValues v;
    v.station = "27B"[i % 3];
    v.position_m = Vec3(u(rng), u(rng), u(rng)) * 2.0f;
    v.orientation = Quat(u(rng), u(rng), u(rng), u(rng)).normalized();
    v.timestamp = static_cast<float>(i) * 5.5f;
    v.tracking_status = static_cast<std::uint8_t>(i % 4);
    v.buttons = static_cast<std::uint8_t>(i);
    v.joystick_x = static_cast<std::uint8_t>(3 * i);
    const int slot = is900_station_slot(static_cast<std::uint8_t>(v.station));
    append(stream, encode(v, config.output_list(slot), config.format));
    if (i == 20) append(stream, text_bytes("21O 2 1\r\n"));
  }
  Is900Parser whole;
  const Recorder reference = feed_all(config, stream, &whole);
  CHECK(reference.data.size() == 40);
  CHECK(reference.lists.size() == 1);
  CHECK(whole.counters().rejected_total() == 0);

  Is900Parser bytewise;
  REQUIRE(bytewise.configure(config) == Result::ok);
  CHECK(feed_chunked(bytewise, stream, {1}).log == reference.log);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<std::size_t> chunks;
    std::uniform_int_distribution<std::size_t> size(1, 90);
    for (int k = 0; k < 64; ++k) chunks.push_back(size(rng));
    Is900Parser chunked;
    REQUIRE(chunked.configure(config) == Result::ok);
    const Recorder r = feed_chunked(chunked, stream, chunks);
    CHECK(r.log == reference.log);
    CHECK(chunked.counters().bytes_in_records == whole.counters().bytes_in_records);
    CHECK(chunked.counters().records_accepted == 40);
  }
}

TEST_CASE("garbage between records is skipped and every record is still decoded") {
  const Is900Config config = one_station(Is900OutputList::position_quaternion());
  Bytes stream = text_bytes("\xff\x01zz0");  // 5 bytes before the first record
  append(stream, kExample);
  append(stream, text_bytes("01"));  // a record start without the record
  append(stream, kExample);
  Bytes truncated(kExample.begin(), kExample.begin() + 20);
  append(stream, truncated);
  append(stream, kExample);
  Is900Parser parser;
  const Recorder r = feed_all(config, stream, &parser);
  CHECK(r.data.size() == 3);
  const Is900Counters& c = parser.counters();
  CHECK(c.records_accepted == 3);
  CHECK(c.bytes_skipped == 5 + 2 + 20);
  CHECK(c.resyncs == 3);
  CHECK(c.bytes_in_records == 3 * 33);

  // Random garbage of every byte value between records.
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> byte(0, 255);
  Bytes noisy;
  for (int i = 0; i < 200; ++i) {
    const int n = i % 17;
    for (int k = 0; k < n; ++k) noisy.push_back(static_cast<std::uint8_t>(byte(rng)));
    append(noisy, kExample);
  }
  Is900Parser p2;
  const Recorder r2 = feed_all(config, noisy, &p2);
  CHECK(r2.data.size() == 200);
  for (const auto& e : r2.data) CHECK(e.sample.position.z() == doctest::Approx(1.5).epsilon(1e-6));
}

TEST_CASE("every single bit flip is rejected or resynced and the following records decode") {
  for (const Is900Mode mode : {Is900Mode::binary, Is900Mode::ascii}) {
    Is900Config config;
    config.format.mode = mode;
    REQUIRE(config.add_station('1', Is900OutputList::recommended(), 0) == Result::ok);
    REQUIRE(config.add_station('3', Is900OutputList::recommended(), 1) == Result::ok);
    Is900RecordValues a, b, c;
    a.position_m = Vec3(0.5f, -0.25f, 1.0f);
    a.orientation = Quat(0.5f, 0.5f, -0.5f, 0.5f);
    b.station = '3';
    b.position_m = Vec3(-1.0f, 0.3f, 0.2f);
    b.timestamp = 1234.5f;
    c.position_m = Vec3(0.1f, 0.2f, 0.3f);
    c.tracking_status = 0;
    Bytes good;
    append(good, encode(b, config.output_list(2), config.format));
    append(good, encode(c, config.output_list(0), config.format));
    const Bytes first = encode(a, config.output_list(0), config.format);
    const Recorder expected = feed_all(config, good);
    REQUIRE(expected.data.size() == 2);
    for (std::size_t bit = 0; bit < 8 * first.size(); ++bit) {
      CAPTURE(bit);
      Bytes stream = first;
      stream[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
      append(stream, good);
      Is900Parser parser;
      const Recorder r = feed_all(config, stream, &parser);
      REQUIRE(r.data.size() >= 2);
      CHECK(r.data.size() <= 3);
      const std::vector<std::string> tail(r.log.end() - 2, r.log.end());
      CHECK(tail == expected.log);
      CHECK(parser.buffered() == 0);
    }
  }
}

TEST_CASE("records of unconfigured or unmapped stations are skipped in sync and counted") {
  Is900Config config = one_station(Is900OutputList::position_quaternion());
  Is900RecordValues other;
  other.station = '5';  // not configured, same list length as station 1
  Bytes stream = kExample;
  append(stream, encode(other, Is900OutputList::position_quaternion(), config.format));
  append(stream, kExample);
  Is900Parser parser;
  Recorder r = feed_all(config, stream, &parser);
  CHECK(r.data.size() == 2);
  CHECK(parser.counters().unknown_station_records == 1);
  CHECK(parser.counters().bytes_in_unknown_station_records == 33);
  CHECK(parser.counters().bytes_skipped == 0);

  // Known layout, no sensor: framed and validated, then skipped.
  REQUIRE(config.add_station('5', Is900OutputList::position_quaternion(), Is900Config::kNotMapped) == Result::ok);
  Is900Parser mapped;
  r = feed_all(config, stream, &mapped);
  CHECK(r.data.size() == 2);
  CHECK(mapped.counters().unknown_station_records == 1);
  CHECK(mapped.counters().records_accepted == 2);

  // A length no configured list has: rejected, then the parser resyncs on the next record.
  Is900Config plain = one_station(Is900OutputList::position_quaternion());
  Bytes odd = encode(other, make_list({2, 1}), plain.format);  // 17 bytes
  append(odd, kExample);
  append(odd, kExample);
  Is900Parser p3;
  r = feed_all(plain, odd, &p3);
  CHECK(r.data.size() == 2);
  CHECK(p3.counters().unknown_station_records == 0);
  CHECK(p3.counters().rejected_for(Is900Reject::unframed_station) == 1);
  CHECK(p3.counters().bytes_skipped == 17);

  // ASCII: an unconfigured station's record ends at its CR LF whatever its length.
  Is900Config ascii = one_station(Is900OutputList::position_quaternion(), Is900Mode::ascii);
  Bytes text = encode(other, make_list({2, 1}), ascii.format);
  Is900RecordValues mine;
  append(text, encode(mine, Is900OutputList::position_quaternion(), ascii.format));
  Is900Parser p4;
  r = feed_all(ascii, text, &p4);
  CHECK(r.data.size() == 1);
  CHECK(p4.counters().unknown_station_records == 1);
  CHECK(p4.counters().bytes_in_unknown_station_records == 3 + 21 + 2);
}

TEST_CASE("system records mixed into the data stream are dispatched by type") {
  const Is900Config config = one_station(Is900OutputList::position_quaternion());
  Bytes stream = kExample;
  append(stream, text_bytes("21O 211 1\r\n"));
  append(stream, kExample);
  append(stream, text_bytes(("21l101" + std::string(28, '0') + "1\r\n").c_str()));
  append(stream, text_bytes("31S00A\r\n"));
  append(stream, text_bytes("31X whatever the box says\r\n"));
  append(stream, text_bytes("21O 2 x\r\n"));  // codes that do not parse: passed on as text
  append(stream, kExample);
  Is900Parser parser;
  const Recorder r = feed_all(config, stream, &parser);
  const std::vector<std::string> expected_kinds = {"D", "O", "D", "L", "M", "T", "T", "D"};
  REQUIRE(r.log.size() == expected_kinds.size());
  for (std::size_t i = 0; i < r.log.size(); ++i) CHECK(r.log[i].substr(0, 1) == expected_kinds[i]);
  REQUIRE(r.lists.size() == 1);
  CHECK(r.lists[0].station == '1');
  CHECK(r.lists[0].code_count == 3);
  CHECK(r.lists[0].codes[0] == 2);
  CHECK(r.lists[0].codes[1] == 11);
  CHECK(r.lists[0].codes[2] == 1);
  REQUIRE(r.states.size() == 1);
  CHECK(r.states[0].flag_count == 32);
  CHECK(r.states[0].enabled_mask == (1u | 4u | 0x80000000u));
  REQUIRE(r.modes.size() == 1);
  CHECK(r.modes[0].mode == 0x00A);
  REQUIRE(r.texts.size() == 2);
  CHECK(std::string(r.texts[0].text.data(), static_cast<std::size_t>(r.texts[0].text_length)) ==
        "31X whatever the box says");
  CHECK(r.texts[0].type == '3');
  CHECK(r.texts[0].command == 'X');
  CHECK(parser.counters().status_records == 5);
  CHECK(parser.counters().records_accepted == 3);
  CHECK(parser.counters().rejected_total() == 0);

  // A '2' followed by binary bytes, and one without LF within the cap, are rejected.
  Bytes bad = text_bytes("21S");
  bad.push_back(0x01);
  append(bad, kExample);
  bad.push_back('2');
  bad.push_back('1');
  for (int i = 0; i < kIs900MaxSystemRecordBytes; ++i) bad.push_back('x');
  append(bad, kExample);
  append(bad, text_bytes("21\r\n"));  // no command byte
  append(bad, text_bytes("31\n"));
  append(bad, kExample);
  Is900Parser p2;
  const Recorder r2 = feed_all(config, bad, &p2);
  CHECK(r2.data.size() == 3);
  CHECK(p2.counters().rejected_for(Is900Reject::bad_system_record) == 4);
  CHECK(p2.counters().status_records == 0);
}

TEST_CASE("status records of 55 and 54 bytes decode their flags") {
  std::array<std::uint8_t, 64> out{};
  int size = 0;
  Is900StatusValues v;
  v.binary = true;
  v.centimetres = false;
  v.continuous = true;
  v.firmware = "4.20";
  v.system_id = "IS-900 SimTracker";
  REQUIRE(encode_is900_status_record(v, Is900StatusLength::full, out, &size) == Result::ok);
  REQUIRE(size == 55);
  const Bytes full(out.begin(), out.begin() + size);
  CHECK(std::string(full.begin(), full.begin() + 6) == "21S009");
  REQUIRE(encode_is900_status_record(v, Is900StatusLength::short_, out, &size) == Result::ok);
  REQUIRE(size == 54);
  const Bytes shorter(out.begin(), out.begin() + size);
  // 54 bytes ending in a bare LF (another way a byte can go missing) is accepted too.
  Bytes bare = full;
  bare.erase(bare.end() - 2);

  Is900Config config = one_station(Is900OutputList::position_quaternion());
  Bytes stream = full;
  append(stream, kExample);
  append(stream, shorter);
  append(stream, bare);
  Is900Parser parser;
  const Recorder r = feed_all(config, stream, &parser);
  REQUIRE(r.status.size() == 3);
  CHECK(r.data.size() == 1);
  CHECK(r.status[0].record_bytes == 55);
  CHECK(r.status[1].record_bytes == 54);
  CHECK(r.status[2].record_bytes == 54);
  for (const auto& s : r.status) {
    CHECK(s.flags == 0x009);
    CHECK(s.binary);
    CHECK_FALSE(s.centimetres);
    CHECK(s.continuous);
  }
  const std::string text0(r.status[0].text.data(), static_cast<std::size_t>(r.status[0].text_length));
  CHECK(text0 == "000" + std::string(8, ' ') + "4.20" + "IS-900 SimTracker" + std::string(32 - 17, ' '));
  CHECK(r.status[1].text_length == 46);
  CHECK(r.status[2].text_length == 47);
  CHECK(parser.counters().status_records == 3);

  // follow_status_units: the reported inches replace the configured centimetres.
  config.follow_status_units = true;
  Bytes follow = full;
  append(follow, kExample);
  const Recorder rf = feed_all(config, follow);
  REQUIRE(rf.data.size() == 1);
  CHECK(rf.data[0].sample.position.z() == doctest::Approx(150 * 0.0254).epsilon(1e-6));

  // A status record with other hex flags, and one whose flags are not hex (passed on as text).
  v.centimetres = true;
  v.binary = false;
  v.continuous = false;
  v.other_flags = 0xA40;
  REQUIRE(encode_is900_status_record(v, Is900StatusLength::full, out, &size) == Result::ok);
  Bytes flagged(out.begin(), out.begin() + size);
  CHECK(std::string(flagged.begin() + 3, flagged.begin() + 6) == "A42");
  Bytes nothex = flagged;
  nothex[4] = 'G';
  append(flagged, nothex);
  const Recorder r3 = feed_all(config, flagged);
  REQUIRE(r3.status.size() == 1);
  CHECK(r3.status[0].flags == 0xA42);
  CHECK(r3.status[0].centimetres);
  CHECK_FALSE(r3.status[0].binary);
  CHECK_FALSE(r3.status[0].continuous);
  CHECK(r3.texts.size() == 1);
}

TEST_CASE("binary payloads containing '0', CR and LF bytes are framed by length") {
  const Is900Config config = one_station(Is900OutputList::position_quaternion());
  const float x = from_bytes(0x0D, 0x0A, 0x30, 0x31);  // "\r\n01" inside a float
  const float y = from_bytes(0x30, 0x31, 0x0D, 0x0A);
  const float z = from_bytes(0x0A, 0x0D, 0x0A, 0x32);
  REQUIRE(std::isfinite(x));
  REQUIRE(std::isfinite(y));
  REQUIRE(std::isfinite(z));
  const float qx = from_bytes(0x0D, 0x0A, 0x30, 0x0A);
  Bytes rec = {'0', '1', ' '};
  for (const float f : {x, y, z, 1.0f, qx, 0.0f, 0.0f}) {
    std::uint8_t b[4];
    std::memcpy(b, &f, 4);
    rec.insert(rec.end(), b, b + 4);
  }
  rec.push_back(0x0d);
  rec.push_back(0x0a);
  const int crlf_inside = [&] {
    int n = 0;
    for (std::size_t i = 0; i + 1 < rec.size() - 2; ++i) n += rec[i] == 0x0D && rec[i + 1] == 0x0A;
    return n;
  }();
  REQUIRE(crlf_inside >= 3);
  Bytes stream;
  for (int i = 0; i < 4; ++i) append(stream, rec);
  Bytes cut(rec.begin(), rec.begin() + 25);  // a torn record before good ones
  append(stream, cut);
  append(stream, rec);
  append(stream, rec);
  Is900Parser parser;
  const Recorder r = feed_all(config, stream, &parser);
  REQUIRE(r.data.size() == 6);
  for (const auto& e : r.data) {
    CHECK(e.sample.position.x() == x * 0.01f);
    CHECK(e.sample.position.y() == y * 0.01f);
    CHECK(e.sample.position.z() == z * 0.01f);
    CHECK(e.sample.orientation.w() == doctest::Approx(1.0).epsilon(1e-7));
  }
  CHECK(parser.counters().bytes_skipped == 25);
}

TEST_CASE("ASCII records use the documented widths and decode like binary ones") {
  const Is900OutputList list = Is900OutputList::position_quaternion();
  const Is900Config config = one_station(list, Is900Mode::ascii);
  const Bytes hand = text_bytes("01   10.00 -20.00 150.00 1.0000 0.0000 0.0000 0.0000\r\n");
  REQUIRE(hand.size() == 54);
  Is900RecordValues v;
  v.position_m = Vec3(0.1f, -0.2f, 1.5f);
  CHECK(encode(v, list, config.format) == hand);
  const Recorder r = feed_all(config, hand);
  REQUIRE(r.data.size() == 1);
  CHECK(r.data[0].sample.position.x() == doctest::Approx(0.1).epsilon(1e-6));
  CHECK(r.data[0].sample.position.y() == doctest::Approx(-0.2).epsilon(1e-6));
  CHECK(r.data[0].sample.position.z() == doctest::Approx(1.5).epsilon(1e-6));
  CHECK(r.data[0].sample.orientation.w() == 1.0f);

  // Every ASCII item, with the recommended list plus buttons and joystick.
  const Is900OutputList all = make_list({0, 2, 4, 21, 22, 23, 40, 1});
  const Is900Config cfg_all = one_station(all, Is900Mode::ascii);
  Is900RecordValues w;
  w.status = 'B';
  w.position_m = Vec3(-1.2345f, 2.0f, 0.5f);
  w.orientation = is900_quat_from_euler_deg(30.0f, -20.0f, 10.0f);
  w.timestamp = 123456.789f;
  w.buttons = 5;
  w.joystick_x = 0;
  w.joystick_y = 255;
  w.tracking_status = 200;
  const Bytes rec = encode(w, all, cfg_all.format);
  CHECK(std::string(rec.begin(), rec.end()) ==
        "01B -123.45 200.00  50.00  30.00 -20.00  10.00    123456.789   5   0 255 200\r\n");
  const Recorder ra = feed_all(cfg_all, rec);
  REQUIRE(ra.data.size() == 1);
  const Is900DataEvent& e = ra.data[0];
  CHECK(e.status == 'B');
  CHECK(e.sample.position.x() == doctest::Approx(-1.2345).epsilon(1e-4));
  CHECK(rotation_angle_between(e.sample.orientation, w.orientation) < 1e-3f);
  CHECK(e.timestamp == doctest::Approx(123456.789).epsilon(1e-7));
  CHECK(e.buttons == 5);
  CHECK(e.joystick_x == 0);
  CHECK(e.joystick_y == 255);
  CHECK(e.tracking_status == 200);

  // Fields that do not parse are rejected.
  for (const char* badrec : {"01   10.00 -20.00 1x0.00 1.0000 0.0000 0.0000 0.0000\r\n",
                             "01   10.00 -2 .00 150.00 1.0000 0.0000 0.0000 0.0000\r\n",
                             "01   10.00    nan 150.00 1.0000 0.0000 0.0000 0.0000\r\n",
                             "01   10.00 -20.00 150.00 2.0000 0.0000 0.0000 0.0000\r\n"}) {
    Is900Parser p;
    const Recorder rb = feed_all(config, text_bytes(badrec), &p);
    CHECK(rb.data.empty());
    CHECK(p.counters().rejected_total() >= 1);
  }

  // Out-of-range ASCII bytes (256) are rejected, values that do not fit are refused by the encoder.
  Bytes too_big = rec;
  std::memcpy(too_big.data() + rec.size() - 6, " 256", 4);
  CHECK(feed_all(cfg_all, too_big).data.empty());
  w.position_m.x() = -20000.0f;  // -2000000 cm does not fit 7 characters at any precision
  std::array<std::uint8_t, 128> out{};
  int size = -1;
  CHECK(encode_is900_data_record(w, all, cfg_all.format, out, &size) == Result::invalid_argument);
  CHECK(size == 0);
}

TEST_CASE("inches and centimetres convert to metres") {
  const Is900OutputList list = Is900OutputList::position_quaternion();
  for (const Is900Mode mode : {Is900Mode::binary, Is900Mode::ascii}) {
    const Recorder r = feed_all(
        one_station(list, mode, Is900Units::inches),
        mode == Is900Mode::binary ? kExample : text_bytes("01   10.00 -20.00 150.00 1.0000 0.0000 0.0000 0.0000\r\n"));
    REQUIRE(r.data.size() == 1);
    CHECK(r.data[0].sample.position.x() == doctest::Approx(0.254).epsilon(1e-6));
    CHECK(r.data[0].sample.position.y() == doctest::Approx(-0.508).epsilon(1e-6));
    CHECK(r.data[0].sample.position.z() == doctest::Approx(3.81).epsilon(1e-6));
  }
  Is900Format inches;
  inches.units = Is900Units::inches;
  Is900RecordValues v;
  v.position_m = Vec3(0.254f, 0.0f, -0.0254f);
  const Bytes rec = encode(v, list, inches);
  CHECK(from_bytes(rec[3], rec[4], rec[5], rec[6]) == doctest::Approx(10.0).epsilon(1e-6));
  CHECK(from_bytes(rec[11], rec[12], rec[13], rec[14]) == doctest::Approx(-1.0).epsilon(1e-6));
}

TEST_CASE("tracking status 0 delivers the sample flagged untracked") {
  const Is900OutputList list = Is900OutputList::recommended();
  const Is900Config config = one_station(list);
  Is900RecordValues v;
  v.position_m = Vec3(1.0f, 2.0f, -0.5f);
  v.tracking_status = 0;
  v.timestamp = 42.0f;
  Bytes stream = encode(v, list, config.format);
  v.tracking_status = 17;
  append(stream, encode(v, list, config.format));
  Is900Parser parser;
  const Recorder r = feed_all(config, stream, &parser);
  REQUIRE(r.data.size() == 2);
  CHECK_FALSE(r.data[0].sample.tracked);
  CHECK(r.data[0].has_tracking_status);
  CHECK(r.data[0].tracking_status == 0);
  CHECK(r.data[0].sample.position.y() == 2.0f);
  CHECK(r.data[0].timestamp == 42.0f);
  CHECK(r.data[1].sample.tracked);
  CHECK(r.data[1].tracking_status == 17);
  CHECK(parser.counters().records_accepted == 2);
}

TEST_CASE("16-bit items decode signed values and need their sync bit") {
  CHECK(is900_decode16(0x80, 0x60) == -16384);  // 0xC000
  CHECK(is900_decode16(0x80, 0x20) == 16384);
  CHECK(is900_decode16(0xFF, 0x7F) == -4);  // 0xFFFC
  CHECK(is900_decode16(0xFF, 0x3F) == 32764);
  CHECK(is900_decode16(0x80, 0x40) == -32768);

  const Is900OutputList list = make_list({18, 19, 1});
  const Is900Config config = one_station(list);
  // x = -1.5 m, y = +1.5 m, z = -3 m; yaw 90, pitch 0, roll -90 degrees.
  const Bytes rec = {'0', '1', ' ', 0x80, 0x60, 0x00, 0x20, 0x00, 0x40, 0x80, 0x20, 0x00, 0x00, 0x00, 0x60, 0x0d, 0x0a};
  const Recorder r = feed_all(config, rec);
  REQUIRE(r.data.size() == 1);
  const Is900DataEvent& e = r.data[0];
  CHECK(e.sample.position.x() == -1.5f);
  CHECK(e.sample.position.y() == 1.5f);
  CHECK(e.sample.position.z() == -3.0f);
  const Quat expected =
      Quat(Eigen::AngleAxisf(kPi / 2, Vec3::UnitZ())) * Quat(Eigen::AngleAxisf(-kPi / 2, Vec3::UnitX()));
  CHECK(rotation_angle_between(e.sample.orientation, expected) < 1e-5f);

  Bytes nosync = rec;
  nosync[9] &= 0x7F;  // first byte of item 19
  Is900Parser p;
  CHECK(feed_all(config, nosync, &p).data.empty());
  CHECK(p.counters().rejected_for(Is900Reject::bad_sync_bit) == 1);

  // Quaternion item 20 with negative components, through the encoder, and position rounding.
  const Is900OutputList qlist = make_list({18, 20, 22, 23, 1});
  const Is900Config qconfig = one_station(qlist);
  Is900RecordValues v;
  v.position_m = Vec3(-2.9f, 0.001f, 2.5f);
  v.orientation = Quat(-0.5f, 0.5f, -0.5f, -0.5f);
  v.buttons = 0x81;
  v.joystick_x = 10;
  v.joystick_y = 250;
  const Bytes qrec = encode(v, qlist, qconfig.format);
  CHECK(qrec.size() == 3 + 6 + 8 + 1 + 2 + 2);
  CHECK((qrec[3] & 0x80) != 0);
  CHECK((qrec[9] & 0x80) != 0);
  const Recorder rq = feed_all(qconfig, qrec);
  REQUIRE(rq.data.size() == 1);
  const Is900DataEvent& eq = rq.data[0];
  const float step = 4.0f * kIs900Position16Scale;
  CHECK(std::fabs(eq.sample.position.x() + 2.9f) <= step / 2);
  CHECK(std::fabs(eq.sample.position.y() - 0.001f) <= step / 2);
  CHECK(std::fabs(eq.sample.position.z() - 2.5f) <= step / 2);
  CHECK(eq.sample.orientation.w() == doctest::Approx(-0.5).epsilon(1e-6));  // sign kept
  CHECK(eq.sample.orientation.z() == doctest::Approx(-0.5).epsilon(1e-6));
  CHECK(eq.buttons == 0x81);
  CHECK(eq.joystick_x == 10);
  CHECK(eq.joystick_y == 250);

  v.position_m.x() = 3.5f;  // beyond the 16-bit range
  std::array<std::uint8_t, 64> out{};
  int size = -1;
  CHECK(encode_is900_data_record(v, qlist, qconfig.format, out, &size) == Result::invalid_argument);
}

TEST_CASE("quaternions are normalised, never sign-flipped, and refused far from unit norm") {
  const Is900OutputList list = Is900OutputList::position_quaternion();
  const Is900Config config = one_station(list);
  Is900RecordValues v;
  v.orientation = Quat(-0.6f * 1.03f, 0.0f, 0.8f * 1.03f, 0.0f);  // |q| = 1.03, w < 0
  Bytes stream = encode(v, list, config.format);
  v.orientation = Quat(-0.6f * 1.2f, 0.0f, 0.8f * 1.2f, 0.0f);  // |q| = 1.2
  append(stream, encode(v, list, config.format));
  v.orientation = Quat(0.0f, 0.0f, 0.0f, 0.0f);
  append(stream, encode(v, list, config.format));
  append(stream, kExample);
  Is900Parser parser;
  const Recorder r = feed_all(config, stream, &parser);
  REQUIRE(r.data.size() == 2);
  CHECK(r.data[0].sample.orientation.w() == doctest::Approx(-0.6).epsilon(1e-6));
  CHECK(r.data[0].sample.orientation.y() == doctest::Approx(0.8).epsilon(1e-6));
  CHECK(r.data[0].sample.orientation.norm() == doctest::Approx(1.0).epsilon(1e-6));
  CHECK(parser.counters().rejected_for(Is900Reject::bad_quaternion) == 2);
  CHECK(r.data[1].sample.orientation.w() == 1.0f);

  // Non-finite floats are refused.
  Bytes nan_rec = kExample;
  nan_rec[3] = 0x00;
  nan_rec[4] = 0x00;
  nan_rec[5] = 0xC0;
  nan_rec[6] = 0x7F;
  Is900Parser p2;
  CHECK(feed_all(config, nan_rec, &p2).data.empty());
  CHECK(p2.counters().rejected_for(Is900Reject::bad_value) == 1);
}

TEST_CASE("Euler item 4 is R = Rz(yaw) Ry(pitch) Rx(roll) in degrees") {
  const Is900OutputList list = make_list({4, 1});
  const Is900Config config = one_station(list);
  const float deg = degrees_to_radians(1.0f);
  const float angles[][3] = {{90, 0, 0}, {0, 90, 0}, {0, 0, 90}, {30, -45, 120}, {-170, 10, -5}};
  for (const auto& a : angles) {
    Bytes rec = {'0', '1', ' '};
    for (const float f : a) {
      std::uint8_t b[4];
      std::memcpy(b, &f, 4);
      rec.insert(rec.end(), b, b + 4);
    }
    rec.push_back(0x0d);
    rec.push_back(0x0a);
    const Recorder r = feed_all(config, rec);
    REQUIRE(r.data.size() == 1);
    const Quat expected = Quat(Eigen::AngleAxisf(a[0] * deg, Vec3::UnitZ())) *
                          Quat(Eigen::AngleAxisf(a[1] * deg, Vec3::UnitY())) *
                          Quat(Eigen::AngleAxisf(a[2] * deg, Vec3::UnitX()));
    CHECK(rotation_angle_between(r.data[0].sample.orientation, expected) < 1e-5f);
    CHECK_FALSE(r.data[0].has_position);
  }
}

TEST_CASE("round trip of every item in both modes") {
  const Is900OutputList list = make_list({0, 2, 11, 21, 22, 23, 40, 1});
  const Is900OutputList list4 = make_list({4, 2, 1});
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (const Is900Mode mode : {Is900Mode::binary, Is900Mode::ascii}) {
    for (const Is900Units units : {Is900Units::centimetres, Is900Units::inches}) {
      for (int i = 0; i < 50; ++i) {
        Is900RecordValues v;
        v.station = "19aC"[i % 4];
        v.status = static_cast<std::uint8_t>('A' + i % 26);
        v.position_m = Vec3(u(rng), u(rng), u(rng)) * 2.5f;
        v.orientation = Quat(u(rng), u(rng), u(rng), u(rng)).normalized();
        v.timestamp = std::fabs(u(rng)) * 1e5f;
        v.buttons = static_cast<std::uint8_t>(i * 5);
        v.joystick_x = static_cast<std::uint8_t>(i * 3);
        v.joystick_y = static_cast<std::uint8_t>(255 - i);
        v.tracking_status = static_cast<std::uint8_t>(i % 3);
        for (const Is900OutputList* l : {&list, &list4}) {
          Is900Config config;
          config.format.mode = mode;
          config.format.units = units;
          REQUIRE(config.add_station(v.station, *l, 4) == Result::ok);
          const Recorder r = feed_all(config, encode(v, *l, config.format));
          REQUIRE(r.data.size() == 1);
          const Is900DataEvent& e = r.data[0];
          const char upper = static_cast<char>(std::toupper(static_cast<unsigned char>(v.station)));
          CHECK(e.station == upper);
          CHECK(e.sensor_index == 4);
          CHECK(e.status == v.status);
          // ASCII positions carry 0.01 units; quaternions 1e-4; angles 0.01 degree.
          const float pos_tol = mode == Is900Mode::ascii ? 0.006f * is900_metres_per_unit(units) : 1e-6f;
          CHECK((e.sample.position - v.position_m).cwiseAbs().maxCoeff() <= pos_tol);
          CHECK(rotation_angle_between(e.sample.orientation, v.orientation) <
                (mode == Is900Mode::ascii ? 1e-3f : 1e-4f));
          if (l == &list) {
            if (mode == Is900Mode::ascii) {
              CHECK(std::fabs(e.timestamp - v.timestamp) <= 0.0005f + 1e-7f * v.timestamp);  // %14.3f
            } else {
              CHECK(e.timestamp == v.timestamp);
            }
            CHECK(e.buttons == v.buttons);
            CHECK(e.joystick_x == v.joystick_x);
            CHECK(e.joystick_y == v.joystick_y);
            CHECK(e.tracking_status == v.tracking_status);
            CHECK(e.sample.tracked == (v.tracking_status != 0));
          }
        }
      }
    }
  }
}

TEST_CASE("reply encoders write what the parser reads") {
  std::array<std::uint8_t, kIs900MaxSystemRecordBytes> out{};
  int size = 0;
  const std::uint8_t codes[] = {2, 11, 21, 40, 1};
  REQUIRE(encode_is900_output_list_reply('B', codes, out, &size) == Result::ok);
  CHECK(std::string(out.begin(), out.begin() + size) == "2BO 2112140 1\r\n");
  Bytes stream(out.begin(), out.begin() + size);
  REQUIRE(encode_is900_station_state_reply(0x5u, 4, out, &size) == Result::ok);
  CHECK(std::string(out.begin(), out.begin() + size) == "21l1010\r\n");
  append(stream, Bytes(out.begin(), out.begin() + size));
  REQUIRE(encode_is900_timestamp_mode_reply(0x1F0, out, &size) == Result::ok);
  CHECK(std::string(out.begin(), out.begin() + size) == "31S1F0\r\n");
  append(stream, Bytes(out.begin(), out.begin() + size));
  const Recorder r = feed_all(one_station(Is900OutputList::position_quaternion()), stream);
  REQUIRE(r.lists.size() == 1);
  CHECK(r.lists[0].station == 'B');
  CHECK(r.lists[0].code_count == 5);
  CHECK(r.lists[0].codes[3] == 40);
  REQUIRE(r.states.size() == 1);
  CHECK(r.states[0].enabled_mask == 0x5u);
  CHECK(r.states[0].flag_count == 4);
  REQUIRE(r.modes.size() == 1);
  CHECK(r.modes[0].mode == 0x1F0);

  const std::uint8_t big[] = {100};
  CHECK(encode_is900_output_list_reply('1', big, out, &size) == Result::invalid_argument);
  CHECK(encode_is900_timestamp_mode_reply(0x1000, out, &size) == Result::invalid_argument);
  CHECK(encode_is900_station_state_reply(0, 33, out, &size) == Result::invalid_argument);
  CHECK(encode_is900_text_record('4', '1', 'x', "", out, &size) == Result::invalid_argument);
  std::array<std::uint8_t, 4> tiny{};
  CHECK(encode_is900_text_record('2', '1', 'x', "abc", tiny, &size) == Result::capacity_exceeded);
  CHECK(size == 0);
  Is900StatusValues sv;
  sv.system_id = "a system id that is longer than thirty-two characters";
  CHECK(encode_is900_status_record(sv, Is900StatusLength::full, out, &size) == Result::invalid_argument);
}

TEST_CASE("reset drops buffered bytes and counters; a mode change applies to the next record") {
  Is900Config config = one_station(Is900OutputList::position_quaternion());
  Is900Parser parser;
  REQUIRE(parser.configure(config) == Result::ok);
  Recorder r;
  parser.feed(std::span<const std::uint8_t>(kExample.data(), 10), r);
  CHECK(parser.buffered() == 10);
  parser.reset();
  CHECK(parser.buffered() == 0);
  CHECK(parser.counters().bytes_received == 0);
  config.format.mode = Is900Mode::ascii;
  REQUIRE(parser.configure(config) == Result::ok);
  parser.feed(text_bytes("01   10.00 -20.00 150.00 1.0000 0.0000 0.0000 0.0000\r\n"), r);
  CHECK(r.data.size() == 1);
  CHECK(test::is900_counters_consistent(parser));
}

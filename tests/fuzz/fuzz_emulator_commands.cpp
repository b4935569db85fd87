// libFuzzer target of the IS-900 emulator's parsers (docs/is900-emulator.md): the --fault list,
// the --saved-config list and the host command stream. The first input byte picks the box
// (station IDs, the saved configuration, the baud; bit 5: the text is a saved-configuration list
// instead of a fault list), the second the length of the text that follows; the rest is host
// bytes in pieces, each `step` (0.5 ms units) `length` (mod 32) then that many bytes.
// Invariants: a fault list or a saved-configuration list parses or throws
// std::invalid_argument, and what parses formats back to itself; the emulator takes any bytes without crashing, never
// sends more than the link carries (baud / 10 bytes a second), counts every host byte and at most one command per byte,
// and enables only stations that exist.
//   build-fuzz/tests/fuzz_emulator_commands -max_total_time=60 -dict=tests/fuzz/emulator.dict \
//       build-fuzz/emulator-work tests/fuzz/corpus/emulator
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "sparsecap/is900_emulator/is900_emulator.h"

namespace {

using namespace sparsecap;

void require_at(bool condition, int line) {
  if (!condition) {
    std::fprintf(stderr, "fuzz_emulator_commands: invariant of line %d violated\n", line);
    std::abort();
  }
}
#define require(condition) require_at((condition), __LINE__)

/// Three sensors over four frames, the last one lost on the second sensor.
const std::vector<TrackerFrame>& clip() {
  static const std::vector<TrackerFrame> frames = [] {
    std::vector<TrackerFrame> f(4);
    for (std::size_t k = 0; k < f.size(); ++k) {
      f[k].sensor_count = 3;
      for (std::size_t s = 0; s < 3; ++s) {
        f[k].samples[s].position = Vec3(0.1f * static_cast<float>(s), 0.01f * static_cast<float>(k), 1.0f);
        f[k].samples[s].tracked = !(s == 1 && k == 3);
      }
    }
    return f;
  }();
  return frames;
}

std::vector<emu::FaultSpec> checked_faults(std::string_view text) {
  std::vector<emu::FaultSpec> faults;
  try {
    faults = emu::parse_faults(text);
  } catch (const std::invalid_argument&) {
    return {};
  }
  for (const emu::FaultSpec& f : faults) {
    const std::string written = emu::format_fault(f);
    const std::vector<emu::FaultSpec> again = emu::parse_faults(written);
    require(again.size() == 1 && emu::format_fault(again[0]) == written);
  }
  return faults;
}

/// The saved configuration text parses to, or none when it is refused; what parses formats to a
/// list that parses back to the same text.
std::optional<emu::Is900BoxConfig> checked_saved_config(std::string_view text) {
  const emu::Is900BoxConfig base = emu::factory_config(3);
  emu::Is900BoxConfig config;
  try {
    config = emu::parse_box_config(text, base);
  } catch (const std::invalid_argument&) {
    return std::nullopt;
  }
  const std::string written = emu::format_box_config(config);
  require(emu::format_box_config(emu::parse_box_config(written, base)) == written);
  return config;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const std::uint8_t box = data[0];
  const std::size_t fault_bytes = std::min<std::size_t>(data[1] % 64, size - 2);
  emu::Is900EmulatorOptions options;
  const std::string_view text{reinterpret_cast<const char*>(data + 2), fault_bytes};
  if ((box & 0x20) == 0) options.faults = checked_faults(text);
  constexpr int kBauds[] = {115200, 19200, 9600, 300};
  options.baud = kBauds[(box >> 3) & 3];
  options.update_rate_hz = 100.0;
  options.reboot_s = 0.2;
  if ((box & 1) != 0) options.station_ids = "B4";
  if ((box & 2) != 0) {
    options.saved_config = emu::factory_config(3);
    options.saved_config->continuous = false;
    if ((box & 4) != 0) options.saved_config->format.mode = hal::Is900Mode::binary;
  }
  if ((box & 0x20) != 0) {
    if (std::optional<emu::Is900BoxConfig> saved = checked_saved_config(text)) options.saved_config = *saved;
  }
  emu::Is900Emulator emulator(clip(), options);

  std::vector<std::uint8_t> out;
  std::uint64_t sent = 0;
  std::uint64_t fed = 0;
  double t = 0.0;
  std::size_t at = 2 + fault_bytes;
  while (at + 2 <= size) {
    t += 0.0005 * data[at];
    const std::size_t n = std::min<std::size_t>(data[at + 1] % 32, size - at - 2);
    emulator.receive({data + at + 2, n}, t);
    fed += n;
    at += 2 + n;
    out.clear();
    emulator.advance(t, &out);
    sent += out.size();
    require(static_cast<double>(sent) <= t * options.baud / 10.0 + 1.0);
  }
  const emu::Is900EmulatorStats& s = emulator.stats();
  require(s.bytes_sent == sent);
  require(s.host_bytes == fed);
  require(s.commands + s.ignored_commands + s.units_ignored <= s.host_bytes);
  require(emulator.config().enabled_mask < (1u << hal::kIs900MaxStations));
  return 0;
}

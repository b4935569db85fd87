// The --fault list of the IS-900 emulator: parsing and formatting (docs/is900-emulator.md).
#include <charconv>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "list_items.h"
#include "sparsecap/is900_emulator/is900_emulator.h"

namespace sparsecap::emu {
namespace {

struct KindName {
  FaultKind kind;
  const char* name;
};
constexpr KindName kKinds[] = {
    {FaultKind::split, "split"},         {FaultKind::garbage, "garbage"},
    {FaultKind::bitflip, "bitflip"},     {FaultKind::unknown_station, "unknown"},
    {FaultKind::silence, "silence"},     {FaultKind::reboot, "reboot"},
    {FaultKind::lost, "lost"},           {FaultKind::short_status, "status54"},
    {FaultKind::units_ignored, "units"}, {FaultKind::no_list_reply, "nolist"},
};

const char* kind_name(FaultKind kind) {
  for (const KindName& k : kKinds) {
    if (k.kind == kind) return k.name;
  }
  return "?";
}

/// The defaults of a kind (docs/is900-emulator.md).
FaultSpec defaults(FaultKind kind) {
  FaultSpec f;
  f.kind = kind;
  switch (kind) {
    case FaultKind::garbage:
      f.p = 0.05;
      f.max_bytes = 8;
      break;
    case FaultKind::bitflip: f.p = 0.01; break;
    case FaultKind::unknown_station:
      f.p = 0.05;
      f.station = '7';
      break;
    case FaultKind::silence:
      f.at_s = 5.0;
      f.for_s = 3.0;
      break;
    case FaultKind::reboot: f.at_s = 10.0; break;
    case FaultKind::lost:
      f.at_s = 4.0;
      f.for_s = 2.0;
      f.station = '2';
      break;
    case FaultKind::split:
      f.max_bytes = 7;
      f.gap_ms = 5.0;
      break;
    case FaultKind::units_ignored:
      f.at_s = 0.0;
      f.for_s = 0.0;
      f.count = 1;
      break;
    case FaultKind::short_status:
    case FaultKind::no_list_reply: break;
  }
  return f;
}

[[noreturn]] void fail(std::string_view item, const std::string& why) {
  throw std::invalid_argument("--fault '" + std::string(item) + "': " + why);
}

double parse_number(std::string_view item, std::string_view key, std::string_view text) {
  double v = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(v) || v < 0.0) {
    fail(item, std::string(key) + " wants a non-negative number, not '" + std::string(text) + "'");
  }
  return v;
}

constexpr unsigned bit(FaultKind kind) { return 1u << static_cast<unsigned>(kind); }

void set_key(FaultSpec& f, std::string_view item, std::string_view key, std::string_view value) {
  const auto allowed = [&](unsigned kinds) {
    if ((kinds & bit(f.kind)) != 0) return;
    fail(item, std::string(kind_name(f.kind)) + " takes no parameter '" + std::string(key) + "'");
  };
  struct NumberKey {
    std::string_view key;
    double FaultSpec::*field;
    unsigned kinds;
  };
  const NumberKey numbers[] = {
      {"p", &FaultSpec::p, bit(FaultKind::garbage) | bit(FaultKind::bitflip) | bit(FaultKind::unknown_station)},
      {"gap", &FaultSpec::gap_ms, bit(FaultKind::split)},
      {"at", &FaultSpec::at_s,
       bit(FaultKind::silence) | bit(FaultKind::reboot) | bit(FaultKind::lost) | bit(FaultKind::units_ignored)},
      {"for", &FaultSpec::for_s, bit(FaultKind::silence) | bit(FaultKind::lost) | bit(FaultKind::units_ignored)},
      {"every", &FaultSpec::every_s, bit(FaultKind::silence) | bit(FaultKind::reboot) | bit(FaultKind::lost)},
  };
  for (const NumberKey& n : numbers) {
    if (key != n.key) continue;
    allowed(n.kinds);
    f.*n.field = parse_number(item, key, value);
    if (key == "p" && f.p > 1.0) fail(item, "p is a probability in [0, 1]");
    return;
  }
  if (key == "max") {
    allowed(bit(FaultKind::split) | bit(FaultKind::garbage));
    const double v = parse_number(item, key, value);
    if (v < 1.0 || v > 64.0 || v != std::floor(v)) fail(item, "max is a whole number of bytes, 1 to 64");
    f.max_bytes = static_cast<int>(v);
  } else if (key == "count") {
    allowed(bit(FaultKind::units_ignored));
    const double v = parse_number(item, key, value);
    if (v > 1e6 || v != std::floor(v)) fail(item, "count is a whole number of commands, 0 to 1000000");
    f.count = static_cast<int>(v);
  } else if (key == "station") {
    allowed(bit(FaultKind::lost) | bit(FaultKind::unknown_station));
    if (value.size() != 1 || hal::is900_station_slot(static_cast<std::uint8_t>(value[0])) < 0) {
      fail(item, "station is one character, 1-9 or A-C");
    }
    f.station = hal::is900_station_id(hal::is900_station_slot(static_cast<std::uint8_t>(value[0])));
  } else {
    fail(item, "unknown parameter '" + std::string(key) + "'");
  }
}

}  // namespace

std::vector<FaultSpec> parse_faults(std::string_view list) {
  std::vector<FaultSpec> out;
  for (const std::string_view item : detail::list_items(list)) {
    const std::size_t colon = std::min(item.find(':'), item.size());
    const std::string_view name = item.substr(0, colon);
    const KindName* kind = nullptr;
    for (const KindName& k : kKinds) {
      if (name == k.name) kind = &k;
    }
    if (kind == nullptr) {
      fail(item, "unknown fault (split, garbage, bitflip, unknown, silence, reboot, lost, status54, units, nolist)");
    }
    FaultSpec f = defaults(kind->kind);
    std::size_t pos = colon;
    while (pos < item.size()) {
      const std::size_t next = std::min(item.find(':', pos + 1), item.size());
      const std::string_view kv = item.substr(pos + 1, next - pos - 1);
      const std::size_t eq = kv.find('=');
      if (eq == std::string_view::npos) fail(item, "parameters are key=value, not '" + std::string(kv) + "'");
      set_key(f, item, kv.substr(0, eq), kv.substr(eq + 1));
      pos = next;
    }
    if (f.kind == FaultKind::silence || f.kind == FaultKind::lost) {
      if (f.every_s > 0.0 && f.every_s <= f.for_s) fail(item, "every must exceed for");
    }
    if (f.kind == FaultKind::reboot && f.every_s > 0.0 && f.every_s < 0.1) fail(item, "every is at least 0.1 s");
    out.push_back(f);
  }
  return out;
}

std::string format_fault(const FaultSpec& f) {
  char text[128];
  switch (f.kind) {
    case FaultKind::split: std::snprintf(text, sizeof text, "split:max=%d:gap=%g", f.max_bytes, f.gap_ms); break;
    case FaultKind::garbage: std::snprintf(text, sizeof text, "garbage:p=%g:max=%d", f.p, f.max_bytes); break;
    case FaultKind::bitflip: std::snprintf(text, sizeof text, "bitflip:p=%g", f.p); break;
    case FaultKind::unknown_station: std::snprintf(text, sizeof text, "unknown:p=%g:station=%c", f.p, f.station); break;
    case FaultKind::silence:
      std::snprintf(text, sizeof text, "silence:at=%g:for=%g:every=%g", f.at_s, f.for_s, f.every_s);
      break;
    case FaultKind::reboot: std::snprintf(text, sizeof text, "reboot:at=%g:every=%g", f.at_s, f.every_s); break;
    case FaultKind::lost:
      std::snprintf(text, sizeof text, "lost:station=%c:at=%g:for=%g:every=%g", f.station, f.at_s, f.for_s, f.every_s);
      break;
    case FaultKind::short_status: std::snprintf(text, sizeof text, "status54"); break;
    case FaultKind::units_ignored:
      std::snprintf(text, sizeof text, "units:count=%d:at=%g:for=%g", f.count, f.at_s, f.for_s);
      break;
    case FaultKind::no_list_reply: std::snprintf(text, sizeof text, "nolist"); break;
  }
  return text;
}

}  // namespace sparsecap::emu

// The --saved-config list of the IS-900 emulator: parsing and formatting (docs/is900-emulator.md).
#include <algorithm>
#include <charconv>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "list_items.h"
#include "sparsecap/is900_emulator/is900_emulator.h"

namespace sparsecap::emu {
namespace {

[[noreturn]] void fail(std::string_view item, const std::string& why) {
  throw std::invalid_argument("--saved-config '" + std::string(item) + "': " + why);
}

/// "2:11:21:40:1" as an output list.
hal::Is900OutputList parse_codes(std::string_view item, std::string_view text) {
  std::vector<int> codes;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find(':', start), text.size());
    const std::string_view code = text.substr(start, end - start);
    int value = 0;
    const auto [stop, ec] = std::from_chars(code.data(), code.data() + code.size(), value);
    if (code.empty() || ec != std::errc() || stop != code.data() + code.size()) {
      fail(item, "an output list is item codes separated by ':' (2:11:21:40:1), not '" + std::string(text) + "'");
    }
    if (!hal::is900_item_known(value)) {
      fail(item, "item " + std::to_string(value) + " is none the hal knows (0, 1, 2, 4, 11, 18-23, 40)");
    }
    codes.push_back(value);
    start = end + 1;
  }
  hal::Is900OutputList list;
  if (list.set(codes) != Result::ok) {
    fail(item, "more than " + std::to_string(hal::kIs900MaxOutputItems) + " items in an output list");
  }
  return list;
}

/// "14" as a station mask; "none" as 0.
std::uint32_t parse_station_mask(std::string_view item, std::string_view ids) {
  if (ids == "none") return 0;
  if (ids.empty()) fail(item, "enabled= wants station IDs (1-9, A-C: enabled=14) or none");
  std::uint32_t mask = 0;
  for (const char c : ids) {
    const int slot = hal::is900_station_slot(static_cast<std::uint8_t>(c));
    if (slot < 0 || ((mask >> slot) & 1u) != 0) {
      fail(item, "'" + std::string(1, c) + "' is no station ID (1-9, A-C) or comes twice");
    }
    mask |= 1u << slot;
  }
  return mask;
}

std::string codes_text(const hal::Is900OutputList& list) {
  std::string s;
  for (const std::uint8_t code : list.codes()) s += (s.empty() ? "" : ":") + std::to_string(code);
  return s;
}

bool same_list(const hal::Is900OutputList& a, const hal::Is900OutputList& b) {
  return std::equal(a.codes().begin(), a.codes().end(), b.codes().begin(), b.codes().end());
}

}  // namespace

Is900BoxConfig parse_box_config(std::string_view list, const Is900BoxConfig& base) {
  Is900BoxConfig c = base;
  std::set<std::string> given;  // settings seen: one of each
  const auto once = [&](std::string_view item, const std::string& setting) {
    if (!given.insert(setting).second) fail(item, "the " + setting + " is given twice");
  };
  for (const std::string_view item : detail::list_items(list)) {
    const std::size_t eq = item.find('=');
    const std::string_view key = item.substr(0, eq);
    const std::string_view value = eq == std::string_view::npos ? std::string_view{} : item.substr(eq + 1);
    if (eq == std::string_view::npos && (item == "continuous" || item == "polled")) {
      once(item, "output mode (continuous or polled)");
      c.continuous = item == "continuous";
    } else if (eq == std::string_view::npos && (item == "ascii" || item == "binary")) {
      once(item, "record format (ascii or binary)");
      c.format.mode = item == "ascii" ? hal::Is900Mode::ascii : hal::Is900Mode::binary;
    } else if (eq == std::string_view::npos && (item == "inches" || item == "cm")) {
      once(item, "position unit (inches or cm)");
      c.format.units = item == "inches" ? hal::Is900Units::inches : hal::Is900Units::centimetres;
    } else if (eq == std::string_view::npos && (item == "ms" || item == "us")) {
      once(item, "timestamp unit (ms or us)");
      c.timestamp_us = item == "us";
    } else if (key == "enabled" && eq != std::string_view::npos) {
      once(item, "enabled stations");
      c.enabled_mask = parse_station_mask(item, value);
    } else if (key == "list" && eq != std::string_view::npos) {
      once(item, "output list of every station");
      if (std::any_of(given.begin(), given.end(),
                      [](const std::string& g) { return g.rfind("output list of station", 0) == 0; })) {
        fail(item, "list= comes before the lists of single stations (list4=...)");
      }
      const hal::Is900OutputList codes = parse_codes(item, value);
      for (hal::Is900OutputList& l : c.output_lists) l = codes;
    } else if (key.size() == 5 && key.substr(0, 4) == "list" && eq != std::string_view::npos) {
      const int slot = hal::is900_station_slot(static_cast<std::uint8_t>(key[4]));
      if (slot < 0) fail(item, "'" + std::string(1, key[4]) + "' is no station ID (1-9, A-C)");
      once(item, std::string("output list of station ") + hal::is900_station_id(slot));
      c.output_lists[static_cast<std::size_t>(slot)] = parse_codes(item, value);
    } else {
      fail(item,
           "unknown setting (continuous or polled, ascii or binary, inches or cm, ms or us, list=CODES, "
           "list{ID}=CODES, enabled=IDS)");
    }
  }
  return c;
}

std::string format_box_config(const Is900BoxConfig& c) {
  std::string s = c.continuous ? "continuous" : "polled";
  s += c.format.mode == hal::Is900Mode::ascii ? ",ascii" : ",binary";
  s += c.format.units == hal::Is900Units::inches ? ",inches" : ",cm";
  s += c.timestamp_us ? ",us" : ",ms";
  const hal::Is900OutputList& first = c.output_lists[0];
  s += ",list=" + codes_text(first);
  for (int slot = 1; slot < hal::kIs900MaxStations; ++slot) {
    const hal::Is900OutputList& l = c.output_lists[static_cast<std::size_t>(slot)];
    if (!same_list(l, first)) s += std::string(",list") + hal::is900_station_id(slot) + "=" + codes_text(l);
  }
  std::string ids;
  for (int slot = 0; slot < hal::kIs900MaxStations; ++slot) {
    if (((c.enabled_mask >> slot) & 1u) != 0) ids += hal::is900_station_id(slot);
  }
  s += ",enabled=" + (ids.empty() ? std::string("none") : ids);
  return s;
}

}  // namespace sparsecap::emu

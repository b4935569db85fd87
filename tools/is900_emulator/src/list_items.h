// The item scan of the emulator's option lists (--fault, --saved-config).
#pragma once

#include <algorithm>
#include <string_view>
#include <vector>

namespace sparsecap::emu::detail {

/// The non-empty items of a comma-separated list, in order: "a,,b," gives a, b.
inline std::vector<std::string_view> list_items(std::string_view list) {
  std::vector<std::string_view> items;
  std::size_t start = 0;
  while (start < list.size()) {
    const std::size_t end = std::min(list.find(',', start), list.size());
    if (end > start) items.push_back(list.substr(start, end - start));
    start = end + 1;
  }
  return items;
}

}  // namespace sparsecap::emu::detail

// The tools' JSON files (eval --json, `sparsecap-tool bench --json`, sparsecap-blob-bench
// --json): a list of row objects, written by nlohmann/json, one row per line so that two runs
// diff line by line. The rules (docs/conventions.md, "JSON output"): keys in the order the
// writer adds them; a number that is not finite (NaN, infinity) is null, never the invalid
// `nan`/`inf`; strings escaped as JSON requires, invalid UTF-8 replaced by U+FFFD. Never throws.
#pragma once

#include <charconv>
#include <cmath>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace sparsecap::tools {

/// A row: keys kept in insertion order.
using JsonRow = nlohmann::ordered_json;

/// "[\n  row,\n  row\n]\n"; "[\n]\n" for no rows.
inline std::string json_rows_text(const std::vector<JsonRow>& rows) {
  std::string out = "[\n";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    out += "  ";
    out += rows[i].dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
    out += i + 1 < rows.size() ? ",\n" : "\n";
  }
  out += "]\n";
  return out;
}

/// value rounded to significant_digits (1 to 17) significant decimal digits (what "%.*g"
/// prints, locale-free), so that the file holds the short decimal, not the double's every
/// digit. A value that is not finite stays as it is (and is written as null).
inline double json_rounded(double value, int significant_digits) {
  if (!std::isfinite(value)) return value;
  char text[64];
  const char* const end =
      std::to_chars(text, text + sizeof text, value, std::chars_format::general, significant_digits).ptr;
  double rounded = value;
  std::from_chars(text, end, rounded);
  return rounded;
}

/// A measured number to 6 significant digits, or null when it is negative (not measured: no
/// ground truth, no perf counters).
inline JsonRow json_measured(double value) { return value < 0 ? JsonRow(nullptr) : JsonRow(json_rounded(value, 6)); }

/// The benchmarks' latency columns, in this order: p50_us, p99_us, max_us (6 significant digits).
inline void add_latency_us(JsonRow& row, double p50_us, double p99_us, double max_us) {
  row["p50_us"] = json_rounded(p50_us, 6);
  row["p99_us"] = json_rounded(p99_us, 6);
  row["max_us"] = json_rounded(max_us, 6);
}

}  // namespace sparsecap::tools

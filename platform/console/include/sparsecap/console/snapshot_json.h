// The console's JSON (docs/run.md, "Console API"): a ConsoleSnapshot as the page reads it.
// Server threads only (allocates).
#pragma once

#include <string>

#include "sparsecap/console/console_snapshot.h"

namespace sparsecap::console {

/// text with '"', '\\' and control characters escaped for a JSON string.
std::string json_escape(const std::string& text);
/// The snapshot as one JSON object; token_required tells the page that control needs a token.
std::string snapshot_json(const ConsoleSnapshot& s, bool token_required);

}  // namespace sparsecap::console

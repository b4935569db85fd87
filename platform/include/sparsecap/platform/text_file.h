// What the text writers (BVH takes and clips, tracker recordings) share: exact decimal numbers
// and writing a whole file. Allocates (the strings), never throws.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "sparsecap/platform/text_error.h"

namespace sparsecap::platform {

/// Appends the shortest fixed-notation decimal that reads back as exactly value (the shortest
/// decimal in any notation should fixed not fit, which no finite float does). Never fails.
void append_shortest_fixed(float value, std::string& out);
/// Appends the shortest decimal that reads back as exactly value. Never fails.
void append_shortest(double value, std::string& out);

/// Creates (replaces) the file at path holding text. Fails with a line-0 TextError "cannot
/// create PATH: reason" or "cannot write PATH: reason" (the file may then hold part of text).
std::optional<TextError> write_text_file(const std::filesystem::path& path, std::string_view text);

}  // namespace sparsecap::platform

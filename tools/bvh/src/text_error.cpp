#include "sparsecap/tools/text_error.h"

namespace sparsecap::tools {

std::string TextError::format(std::string_view source) const {
  std::string s(source);
  if (line > 0) s += ":" + std::to_string(line);
  s += ": ";
  s += message;
  return s;
}

}  // namespace sparsecap::tools

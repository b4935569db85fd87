#include "sparsecap/core/result.h"

namespace sparsecap {

const char* describe(Result r) {
  switch (r) {
    case Result::ok: return "ok";
    case Result::timeout: return "timed out";
    case Result::no_data: return "no data";
    case Result::invalid_argument: return "invalid argument";
    case Result::capacity_exceeded: return "capacity exceeded";
    case Result::not_found: return "not found";
    case Result::io_error: return "input/output error";
    case Result::bad_hierarchy: return "parent joint does not precede its child";
  }
  return "unknown result";
}

}  // namespace sparsecap

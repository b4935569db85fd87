// Compiled into every suite with that suite's own definitions (see tests/CMakeLists.txt).
#include "test_support.h"

namespace sparsecap::test {

bool suite_needs_shared() {
#if defined(SPARSECAP_TEST_NEEDS_SHARED)
  return true;
#else
  return false;
#endif
}

}  // namespace sparsecap::test

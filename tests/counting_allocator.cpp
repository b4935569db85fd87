// The suites' allocation counter: the process-wide malloc interposer (or sanitizer hook) of
// tools/bench/heap_counter.h, which the footprint tool uses too, behind the interface of
// counting_allocator.h.
#include "counting_allocator.h"

#include "../tools/bench/heap_counter.h"

namespace sparsecap::test {

void start_counting_allocations() {
  heap_counter::allocations = 0;
  heap_counter::bytes = 0;
  heap_counter::counting = true;
}

long stop_counting_allocations() {
  heap_counter::counting = false;
  return heap_counter::allocations.load();
}

const char* allocation_counting_method() { return SPARSECAP_COUNTS_MALLOC ? "malloc" : "the sanitizer hook"; }

}  // namespace sparsecap::test

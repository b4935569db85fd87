// The suites' allocation counter: the process-wide malloc interposer (or sanitizer hook) of
// tools/bench/include/sparsecap/bench/heap_counter.h, which the footprint tool uses too, behind the interface of
// counting_allocator.h.
#include "counting_allocator.h"

#include <cstdlib>

#include "sparsecap/bench/heap_counter.h"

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

void start_counting_thread_allocations() {
  heap_counter::thread_allocations = 0;
  heap_counter::thread_counting = true;
}

long stop_counting_thread_allocations() {
  heap_counter::thread_counting = false;
  return heap_counter::thread_allocations;
}

long count_probe_allocations() {
  // Volatile pointers, so that the compiler cannot drop the allocation pairs.
  static int* volatile object = nullptr;
  static void* volatile raw = nullptr;
  start_counting_allocations();
  object = new int(3);
  raw = std::malloc(64);
  const long seen = stop_counting_allocations();
  delete object;
  std::free(raw);
  object = nullptr;
  raw = nullptr;
  return seen;
}

const char* allocation_counting_method() { return SPARSECAP_COUNTS_MALLOC ? "malloc" : "the sanitizer hook"; }

}  // namespace sparsecap::test

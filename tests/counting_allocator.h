// Counts every heap allocation of the process while counting is on, Eigen's included (they
// bypass operator new): glibc malloc is interposed, or under AddressSanitizer (which owns
// malloc) its allocator hook. Link counting_allocator.cpp into a suite to use it; keep the
// counted section single-threaded.
#pragma once

namespace sparsecap::test {

/// Starts counting from zero.
void start_counting_allocations();
/// Stops counting; returns the allocations seen since start.
long stop_counting_allocations();
/// Starts counting the calling thread's allocations only, from zero (other threads may run).
void start_counting_thread_allocations();
/// Stops it; returns the calling thread's allocations since start.
long stop_counting_thread_allocations();
/// Counts two deliberate allocations, one operator new and one malloc, and returns what the
/// counter saw: 2 when both paths are counted. A suite checks it to show its counter works.
long count_probe_allocations();
/// How allocations are counted: "malloc" or "the sanitizer hook".
const char* allocation_counting_method();

}  // namespace sparsecap::test

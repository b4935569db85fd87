// Counts every heap allocation of the process while counting is on: glibc's malloc, calloc,
// realloc, posix_memalign and aligned_alloc are replaced by counting wrappers (so Eigen's
// allocations, which bypass operator new, are seen too); under AddressSanitizer, which owns
// malloc, allocations are seen through its allocator hook (count only, bytes too).
// Defines those functions: include this header in exactly one translation unit of a program.
#pragma once

#include <atomic>
#include <cerrno>
#include <cstddef>

namespace sparsecap::heap_counter {

inline std::atomic<long> allocations{0};
inline std::atomic<long long> bytes{0};
inline std::atomic<bool> counting{false};

/// Per thread: allocations of the calling thread while its counting is on (a multi-threaded
/// suite counts one thread's allocations while others run).
inline thread_local long thread_allocations = 0;
inline thread_local bool thread_counting = false;

inline void note_allocation(std::size_t n) {
  if (thread_counting) ++thread_allocations;
  if (!counting.load(std::memory_order_relaxed)) return;
  allocations.fetch_add(1, std::memory_order_relaxed);
  bytes.fetch_add(static_cast<long long>(n), std::memory_order_relaxed);
}

/// Allocations and bytes while f() runs.
struct Counted {
  long allocations = 0;
  long long bytes = 0;
};
template <class F>
Counted count(F&& f) {
  allocations = 0;
  bytes = 0;
  counting = true;
  f();
  counting = false;
  return {allocations.load(), bytes.load()};
}

}  // namespace sparsecap::heap_counter

#if defined(__SANITIZE_ADDRESS__)
#define SPARSECAP_COUNTS_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SPARSECAP_COUNTS_MALLOC 0
#endif
#endif
#ifndef SPARSECAP_COUNTS_MALLOC
#define SPARSECAP_COUNTS_MALLOC 1
#endif

#if SPARSECAP_COUNTS_MALLOC
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void* malloc(std::size_t n) {
  sparsecap::heap_counter::note_allocation(n);
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  sparsecap::heap_counter::note_allocation(a * b);
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  sparsecap::heap_counter::note_allocation(n);
  return __libc_realloc(p, n);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t n) {
  sparsecap::heap_counter::note_allocation(n);
  *out = __libc_memalign(alignment, n);
  return *out != nullptr ? 0 : ENOMEM;
}
void* aligned_alloc(std::size_t alignment, std::size_t n) {
  sparsecap::heap_counter::note_allocation(n);
  return __libc_memalign(alignment, n);
}
}
#else
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                         void (*free_hook)(const volatile void*));
namespace {
void on_sanitizer_malloc(const volatile void*, std::size_t n) { sparsecap::heap_counter::note_allocation(n); }
void on_sanitizer_free(const volatile void*) {}
const int g_sanitizer_hooks_installed =
    __sanitizer_install_malloc_and_free_hooks(on_sanitizer_malloc, on_sanitizer_free);
}  // namespace
#endif

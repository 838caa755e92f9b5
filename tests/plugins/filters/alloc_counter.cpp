// Heap allocation counter: interposes glibc's malloc/calloc/realloc (Eigen allocates with
// malloc, operator new ends in malloc), forwarding to the __libc_ entry points. Not under
// AddressSanitizer, which interposes them itself (allocation_counting() is then false).
#include "alloc_counter.hpp"
#include "sanitizers.hpp"

#define RGBDFLOW_ALLOC_COUNTER (!RGBDFLOW_UNDER_ASAN)

#include <atomic>
#include <cstddef>

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
}

namespace {
std::atomic<std::size_t> g_count{0};
}

std::size_t rgbdflow::test::allocation_count() { return g_count.load(std::memory_order_relaxed); }
bool rgbdflow::test::allocation_counting() { return RGBDFLOW_ALLOC_COUNTER != 0; }

#if RGBDFLOW_ALLOC_COUNTER
extern "C" {
void* malloc(std::size_t n) {
  g_count.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
void* calloc(std::size_t k, std::size_t n) {
  g_count.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(k, n);
}
void* realloc(void* p, std::size_t n) {
  g_count.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
}
#endif

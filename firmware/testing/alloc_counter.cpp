#include "alloc_counter.hpp"

#include <pthread.h>

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<bool> g_on{false};
std::atomic<pthread_t> g_thread{};
std::atomic<long> g_count{0};
static_assert(std::atomic<pthread_t>::is_always_lock_free, "the counter must not lock inside operator new");

[[maybe_unused]] void* counted_alloc(std::size_t n) {
  if (g_on.load(std::memory_order_acquire) && pthread_equal(pthread_self(), g_thread.load(std::memory_order_relaxed)))
    g_count.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
}  // namespace

namespace mic::testing {
void start_counting_allocs() noexcept {
  g_count.store(0, std::memory_order_relaxed);
  g_thread.store(pthread_self(), std::memory_order_relaxed);
  g_on.store(true, std::memory_order_release);
}
long stop_counting_allocs() noexcept {
  g_on.store(false, std::memory_order_release);
  return g_count.load(std::memory_order_relaxed);
}
}  // namespace mic::testing

#if MIC_ALLOC_COUNTER_AVAILABLE
// The replaced global allocation functions: every new goes to malloc, every delete to free.
void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#endif  // MIC_ALLOC_COUNTER_AVAILABLE

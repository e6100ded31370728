// The no-heap tests' allocation counter, shared by every test binary that
// needs it (firmware/app/tests, firmware/telemetry): counts the calls of the
// global operator new made by ONE thread, between start and stop. Linking
// mic_alloc_counter replaces the global allocation functions of that binary.
//
// Sanitizer-compatible on purpose: no thread_local (a TLS flag read inside the
// replaced operator new, before the thread's TLS block exists, was a null
// store under ASan), the counting thread is a plain atomic pthread_t, and
// new/delete both go to malloc/free (no mismatched pair).
// Under ThreadSanitizer the counter does not exist: TSan's runtime defines the global operator
// new itself (a second definition does not link), so the tests that count skip, saying why.
#pragma once

#if defined(__SANITIZE_THREAD__)
#define MIC_ALLOC_COUNTER_AVAILABLE 0
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define MIC_ALLOC_COUNTER_AVAILABLE 0
#endif
#endif
#ifndef MIC_ALLOC_COUNTER_AVAILABLE
#define MIC_ALLOC_COUNTER_AVAILABLE 1
#endif

/// First line of a gtest that counts allocations.
#define MIC_REQUIRE_ALLOC_COUNTER()                                                        \
  if (!MIC_ALLOC_COUNTER_AVAILABLE)                                                         \
  GTEST_SKIP() << "no allocation counter under ThreadSanitizer (its runtime owns operator new)"

namespace mic::testing {

/// Start counting the calling thread's operator new calls (count reset to 0).
void start_counting_allocs() noexcept;
/// Stop counting; returns how many operator new calls the thread made since start.
long stop_counting_allocs() noexcept;

}  // namespace mic::testing

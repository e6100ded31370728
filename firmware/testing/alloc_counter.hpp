// The no-heap tests' allocation counter, shared by every test binary that
// needs it (firmware/app/tests, firmware/telemetry): counts the calls of the
// global operator new made by ONE thread, between start and stop. Linking
// mic_alloc_counter replaces the global allocation functions of that binary.
//
// Sanitizer-compatible on purpose: no thread_local (a TLS flag read inside the
// replaced operator new, before the thread's TLS block exists, was a null
// store under ASan), the counting thread is a plain atomic pthread_t, and
// new/delete both go to malloc/free (no mismatched pair).
#pragma once

namespace mic::testing {

/// Start counting the calling thread's operator new calls (count reset to 0).
void start_counting_allocs() noexcept;
/// Stop counting; returns how many operator new calls the thread made since start.
long stop_counting_allocs() noexcept;

}  // namespace mic::testing

// Timing of the periodic task: the absolute release grid and the per-cycle
// duration statistics (wake-up lateness, execution time, SYNC-to-last-sensor
// latency). No heap, no clock reads: times come in as arguments.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <limits>

#include "mic/rt/histogram.hpp"

namespace mic::app {

/// The absolute release grid of the real-time task: release r is scheduled at
/// t0 + r * period (CLOCK_MONOTONIC ns). Lateness is always measured against
/// that scheduled instant, never against the previous wake-up, so jitter does
/// not accumulate. A cycle that ends after its successor's release is an
/// overrun; the missed releases are skipped (the task stays on the grid).
struct ReleaseGrid {
  std::int64_t t0_ns = 0;
  std::int64_t period_ns = 1000000;

  std::int64_t release_ns(std::uint64_t r) const noexcept {
    return t0_ns + static_cast<std::int64_t>(r) * period_ns;
  }
  /// The release after `r` for a cycle that ended at `end_ns`: r + 1 if the
  /// cycle ended before it, else the first release still in the future.
  std::uint64_t next_release(std::uint64_t r, std::int64_t end_ns) const noexcept {
    const std::uint64_t n = r + 1;
    if (end_ns <= release_ns(n)) return n;
    const auto past = static_cast<std::uint64_t>((end_ns - t0_ns) / period_ns);  // release <= end
    return past + 1;
  }
};

/// Saturate a nanosecond duration into the int32 range of task_timing_t.
inline std::int32_t saturate_ns(std::int64_t ns) noexcept {
  if (ns > std::numeric_limits<std::int32_t>::max()) return std::numeric_limits<std::int32_t>::max();
  if (ns < std::numeric_limits<std::int32_t>::min()) return std::numeric_limits<std::int32_t>::min();
  return static_cast<std::int32_t>(ns);
}

/// The duration histogram of the control task's statistics: the node runtime's (mic/rt/histogram.hpp),
/// 1 us bins up to 4.095 ms.
using DurationHistogram = mic::rt::DurationHistogram<4096>;

}  // namespace mic::app

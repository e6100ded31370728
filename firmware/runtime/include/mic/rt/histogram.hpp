// The duration histogram of both real-time nodes' statistics (wake-up lateness, execution time,
// SYNC-to-sensors latency, CPU per cycle): the controller's status line and summary, the plant's
// summary. No heap in add() or the quantiles.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>

namespace mic::rt {

/// Histogram of a duration with 1 us bins from 0 to kBins-1 us and one
/// overflow bin; negative samples land in bin 0. One writer (the node's loop);
/// the bins are relaxed atomics so another thread (a status line) may read
/// percentiles at any time (approximate while the writer runs, exact after).
/// No heap, no clock reads: durations come in as arguments.
template <std::size_t kBinsT>
class DurationHistogram {
 public:
  static constexpr std::size_t kBins = kBinsT;  // 0 .. kBins - 1 us, then overflow

  void add(std::int64_t ns) noexcept {
    std::size_t b = 0;
    if (ns > 0) {
      const auto us = static_cast<std::uint64_t>(ns / 1000);
      b = us < kBins ? static_cast<std::size_t>(us) : kBins;
    }
    bump(bins_[b]);
    bump64(count_);
    if (ns > max_ns_.load(std::memory_order_relaxed)) max_ns_.store(ns, std::memory_order_relaxed);
    sum_ns_.store(sum_ns_.load(std::memory_order_relaxed) + ns, std::memory_order_relaxed);
  }

  std::uint64_t count() const noexcept { return count_.load(std::memory_order_relaxed); }
  std::int64_t max_ns() const noexcept { return max_ns_.load(std::memory_order_relaxed); }

  /// {"n", "mean", "p50", "p99", "max"} in us, or null when empty: the nodes' summary lines
  /// (start-up and exit only: it builds a string).
  std::string json() const {
    if (count() == 0) return "null";
    char b[256];
    std::snprintf(b, sizeof b, "{\"n\": %llu, \"mean\": %.2f, \"p50\": %.1f, \"p99\": %.1f, \"max\": %.1f}",
                  static_cast<unsigned long long>(count()), mean_us(), quantile_us(0.5), quantile_us(0.99),
                  static_cast<double>(max_ns()) / 1000.0);
    return b;
  }
  double mean_us() const noexcept {
    const std::uint64_t n = count();
    return n == 0 ? 0.0 : static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) / 1000.0 / static_cast<double>(n);
  }

  /// Upper edge (us) of the bin holding quantile q in [0, 1]: the smallest
  /// b + 1 such that at least q of the samples are < (b + 1) us. The overflow
  /// bin reports the maximum. -1 when empty.
  double quantile_us(double q) const noexcept {
    const std::uint64_t n = count();
    if (n == 0) return -1.0;
    const double want = q * static_cast<double>(n);
    std::uint64_t acc = 0;
    for (std::size_t b = 0; b < kBins; ++b) {
      acc += bins_[b].load(std::memory_order_relaxed);
      if (static_cast<double>(acc) >= want && acc > 0) return static_cast<double>(b + 1);
    }
    return static_cast<double>(max_ns()) / 1000.0;
  }

 private:
  static void bump(std::atomic<std::uint32_t>& a) noexcept {
    a.store(a.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }
  static void bump64(std::atomic<std::uint64_t>& a) noexcept {
    a.store(a.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }
  std::array<std::atomic<std::uint32_t>, kBins + 1> bins_{};
  std::atomic<std::uint64_t> count_{0};
  std::atomic<std::int64_t> max_ns_{std::numeric_limits<std::int64_t>::min()};
  std::atomic<std::int64_t> sum_ns_{0};
};

}  // namespace mic::rt

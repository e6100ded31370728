// Fixed-size lock-free single-producer single-consumer queue.
//
// The control task pushes telemetry records with try_push(); the telemetry
// thread pops them with try_pop(). Neither call blocks, allocates, throws or
// makes a system call: storage is an in-object std::array, indices are two
// monotonically increasing std::atomic<uint64_t> counters (head written only by
// the producer, tail only by the consumer), slot = index & (kCapacity - 1).
// Each side keeps a cached copy of the other side's index on its own cache
// line, so a push touches the consumer's line only when the queue looks full.
//
// Overflow: when the queue is full, try_push() drops the new record (the
// oldest queued records are kept, so the published stream is a gap-free
// prefix up to the drop), returns false and counts it in overflows(), which
// any thread may read. The Publisher reports that count on every task timing
// message and in the node health message, so overflow is never silent.
//
// Records: plain structs, or records holding the telemetry types' robot-sized arrays
// (std::vector, sized.h); those copy by assignment into slots that fill() sized at start-up, which
// reuses each slot's storage, so a push or a pop never allocates after start-up either.
//
// Memory ordering: the producer writes the slot, then stores head with release;
// the consumer loads head with acquire before reading the slot (and the mirror
// for tail), the classic Lamport queue in C++11 atomics.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace mic::telemetry {

// Cache line size used to keep producer and consumer state apart (x86-64 and
// most ARMv8 cores: 64 bytes).
inline constexpr std::size_t kCacheLine_bytes = 64;

template <typename T, std::size_t kCapacity>
class SpscQueue {
  static_assert(kCapacity >= 2 && (kCapacity & (kCapacity - 1)) == 0,
                "SpscQueue capacity must be a power of two >= 2");
  static_assert(std::is_copy_assignable_v<T>, "SpscQueue copies records by assignment");

 public:
  static constexpr std::size_t capacity() noexcept { return kCapacity; }

  // Start-up, before either side runs: every slot becomes a copy of `proto` (for a record with
  // robot-sized arrays: the sizes every later record has, so that assignment reuses the storage).
  void fill(const T& proto) {
    for (T& s : slots_) s = proto;
  }

  // Producer thread only. Copies `item` into the queue; false (and the
  // overflow counter incremented) when the queue is full. Wait-free.
  bool try_push(const T& item) noexcept {
    const std::uint64_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_cached_ >= kCapacity) {
      tail_cached_ = tail_.load(std::memory_order_acquire);
      if (head - tail_cached_ >= kCapacity) {
        // Only the producer writes this counter: a relaxed read-modify-write
        // without a locked instruction is enough.
        overflows_.store(overflows_.load(std::memory_order_relaxed) + 1,
                         std::memory_order_relaxed);
        return false;
      }
    }
    slots_[static_cast<std::size_t>(head & kMask)] = item;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  // Consumer thread only. Moves the oldest record into `out`; false when empty.
  bool try_pop(T& out) noexcept {
    const std::uint64_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_cached_) {
      head_cached_ = head_.load(std::memory_order_acquire);
      if (tail == head_cached_) return false;
    }
    out = slots_[static_cast<std::size_t>(tail & kMask)];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  // Any thread. Records dropped because the queue was full, since construction.
  std::uint64_t overflows() const noexcept {
    return overflows_.load(std::memory_order_relaxed);
  }
  // Any thread. Records accepted by try_push / removed by try_pop so far.
  std::uint64_t pushed() const noexcept { return head_.load(std::memory_order_acquire); }
  std::uint64_t popped() const noexcept { return tail_.load(std::memory_order_acquire); }
  // Any thread; exact only when both sides are idle.
  std::size_t size_approx() const noexcept {
    const std::uint64_t tail = tail_.load(std::memory_order_acquire);
    const std::uint64_t head = head_.load(std::memory_order_acquire);
    return static_cast<std::size_t>(head - tail);
  }

 private:
  static constexpr std::uint64_t kMask = kCapacity - 1;

  // Producer's cache line: its index, its view of the consumer, the drop count.
  alignas(kCacheLine_bytes) std::atomic<std::uint64_t> head_{0};
  std::uint64_t tail_cached_{0};
  std::atomic<std::uint64_t> overflows_{0};
  // Consumer's cache line.
  alignas(kCacheLine_bytes) std::atomic<std::uint64_t> tail_{0};
  std::uint64_t head_cached_{0};
  alignas(kCacheLine_bytes) std::array<T, kCapacity> slots_{};
};

}  // namespace mic::telemetry

// SpscQueue: FIFO without loss or duplication under two threads, exact
// overflow accounting, and no heap allocation in push/pop.
#include "spsc_queue.h"

#include <gtest/gtest.h>

#include "alloc_counter.hpp"  // firmware/testing

#include <atomic>
#include <cstdlib>
#include <new>
#include <thread>
#include <vector>


namespace mic::telemetry {
namespace {

struct Item {
  std::uint64_t seq;
  std::uint64_t check;  // ~seq: detects a torn (half-written) slot
  double payload[6];
};

// Property: with one producer and one consumer running concurrently, every
// accepted item is popped exactly once, in push order, intact; the overflow
// counter equals the producer's own count of rejected pushes.
TEST(SpscQueue, TwoThreadsEveryItemOnceInOrder) {
  constexpr std::uint64_t kItems = 2'000'000;
  SpscQueue<Item, 256> q;
  std::uint64_t rejected = 0;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kItems;) {
      Item it{i, ~i, {}};
      if (q.try_push(it)) {
        ++i;
      } else {
        ++rejected;  // full: retry the same item
      }
    }
  });
  std::uint64_t expected = 0, bad = 0;
  Item out{};
  while (expected < kItems) {
    if (q.try_pop(out)) {
      if (out.seq != expected || out.check != ~expected) ++bad;
      expected = out.seq + 1;
    }
  }
  producer.join();
  EXPECT_EQ(bad, 0u);
  EXPECT_EQ(expected, kItems);
  EXPECT_FALSE(q.try_pop(out)) << "an item was popped twice or invented";
  EXPECT_EQ(q.pushed(), kItems);
  EXPECT_EQ(q.popped(), kItems);
  EXPECT_EQ(q.overflows(), rejected);
}

// Property: with the consumer stopped, exactly `capacity` pushes succeed and
// overflows = pushes - capacity; the queue keeps the oldest items.
TEST(SpscQueue, OverflowCountWhenConsumerStopped) {
  constexpr std::size_t kCap = 64;
  constexpr std::uint64_t kPushes = 1000;
  SpscQueue<Item, kCap> q;
  std::uint64_t accepted = 0;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kPushes; ++i) accepted += q.try_push(Item{i, ~i, {}}) ? 1 : 0;
  });
  producer.join();
  EXPECT_EQ(accepted, kCap);
  EXPECT_EQ(q.overflows(), kPushes - kCap);
  EXPECT_EQ(q.size_approx(), kCap);
  Item out{};
  for (std::uint64_t i = 0; i < kCap; ++i) {
    ASSERT_TRUE(q.try_pop(out));
    EXPECT_EQ(out.seq, i);
  }
  EXPECT_FALSE(q.try_pop(out));
  // After draining, pushes are accepted again and the count does not reset.
  EXPECT_TRUE(q.try_push(Item{7, ~7ull, {}}));
  EXPECT_EQ(q.overflows(), kPushes - kCap);
}

// Property: push and pop never allocate (embedded rule: no heap after start-up).
TEST(SpscQueue, PushPopDoNotAllocate) {
  MIC_REQUIRE_ALLOC_COUNTER();
  auto q = std::make_unique<SpscQueue<Item, 128>>();  // start-up allocation, not counted
  Item out{};
  mic::testing::start_counting_allocs();
  for (std::uint64_t i = 0; i < 10'000; ++i) {
    q->try_push(Item{i, ~i, {}});
    if (i % 3 == 0) q->try_pop(out);
  }
  EXPECT_EQ(mic::testing::stop_counting_allocs(), 0);
  EXPECT_GT(q->overflows(), 0u);  // the loop did exercise the full path
}

// Property: a record holding robot-sized arrays (std::vector, sized.h) pushes and pops without
// allocating once fill() sized the slots like it: assignment reuses each slot's storage.
TEST(SpscQueue, SizedRecordsPushAndPopWithoutAllocatingAfterFill) {
  MIC_REQUIRE_ALLOC_COUNTER();
  struct Rec {
    std::int64_t k = 0;
    std::vector<double> a;
    std::vector<std::vector<double>> b;
  };
  Rec proto;
  proto.a.assign(8, 0.0);
  proto.b.assign(3, std::vector<double>(2, 0.0));
  auto q = std::make_unique<SpscQueue<Rec, 64>>();
  q->fill(proto);
  Rec in = proto, out = proto;
  mic::testing::start_counting_allocs();
  for (std::int64_t i = 0; i < 1000; ++i) {
    in.k = i;
    in.a[7] = static_cast<double>(i);
    in.b[2][1] = -static_cast<double>(i);
    q->try_push(in);
    if (i % 2 == 0 && q->try_pop(out)) {
      EXPECT_EQ(out.a[7], static_cast<double>(out.k));
      EXPECT_EQ(out.b[2][1], -static_cast<double>(out.k));
    }
  }
  EXPECT_EQ(mic::testing::stop_counting_allocs(), 0);
}

}  // namespace
}  // namespace mic::telemetry

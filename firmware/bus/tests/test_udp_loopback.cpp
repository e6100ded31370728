// The udp_multicast driver on a real socket. Multicast is only allowed inside
// a private network namespace (tests/bus/test_bus_interop.py runs this binary
// there with MIC_BUS_NETNS=1); elsewhere these tests skip, saying so.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "alloc_counter.hpp"   // firmware/testing: the shared allocation counter
#include "mic/bus/codec.hpp"
#include "mic/bus/udp_multicast_driver.hpp"

namespace mic::bus {
namespace {

bool in_netns() { return std::getenv("MIC_BUS_NETNS") != nullptr; }

#define MIC_REQUIRE_NETNS() \
  if (!in_netns()) GTEST_SKIP() << "multicast only inside a private netns: run via tests/bus/test_bus_interop.py"

struct Pair {
  UdpMulticastDriver a, b;
  Pair() {
    char err[256];
    EXPECT_TRUE(a.open({}, err, sizeof err)) << err;
    EXPECT_TRUE(b.open({}, err, sizeof err)) << err;
  }
};

Frame sync_frame(E2EProtector& p, std::uint32_t cycle) {
  mic_sync_t s{};
  s.cycle = cycle;
  Frame f;
  EXPECT_TRUE(pack_frame(f, can::db::sync::kId, s, mic_sync_pack, p));
  return f;
}

TEST(UdpLoopback, PeersReceiveOwnFramesAreDroppedAndCounted) {
  MIC_REQUIRE_NETNS();
  Pair p;
  E2EProtector prot;
  const Frame f = sync_frame(prot, 7);
  ASSERT_EQ(p.a.send(f), Status::kOk);
  Frame r;
  ASSERT_EQ(p.b.receive(r, monotonic_ns() + 500000000LL), Status::kOk);
  EXPECT_EQ(r.id, f.id);
  EXPECT_EQ(r.len, f.len);
  EXPECT_EQ(r.flags, kFlagFd | kFlagBrs);
  EXPECT_TRUE(std::equal(r.data.begin(), r.data.begin() + r.len, f.data.begin()));
  // a sees its own datagram on the wire (IP_MULTICAST_LOOP) and drops it
  EXPECT_EQ(p.a.receive(r, monotonic_ns() + 50000000LL), Status::kTimeout);
  EXPECT_EQ(p.a.stats().rx_own, 1u);
  EXPECT_EQ(p.a.stats().rx_frames, 0u);
}

TEST(UdpLoopback, GarbageDatagramsAreCountedAndSkipped) {
  MIC_REQUIRE_NETNS();
  Pair p;
  const std::uint8_t junk[] = {0xc1, 0x00, 0xff, 0x13};
  const std::uint8_t truncated_map[] = {0x8b, 0xa9, 't', 'i'};
  ASSERT_EQ(p.a.send_raw(junk, sizeof junk), Status::kOk);
  ASSERT_EQ(p.a.send_raw(truncated_map, sizeof truncated_map), Status::kOk);
  E2EProtector prot;
  ASSERT_EQ(p.a.send(sync_frame(prot, 1)), Status::kOk);
  Frame r;
  ASSERT_EQ(p.b.receive(r, monotonic_ns() + 500000000LL), Status::kOk);  // skips both, returns the frame
  EXPECT_EQ(r.id, can::db::sync::kId);
  EXPECT_EQ(p.b.stats().rx_malformed, 2u);
}

TEST(UdpLoopback, ReceiveHonoursTheDeadline) {
  MIC_REQUIRE_NETNS();
  Pair p;
  Frame r;
  const std::int64_t t0 = monotonic_ns();
  EXPECT_EQ(p.b.receive(r, kPoll), Status::kTimeout);  // non-blocking
  EXPECT_LT(monotonic_ns() - t0, 2000000LL);
  const std::int64_t t1 = monotonic_ns();
  EXPECT_EQ(p.b.receive(r, t1 + 20000000LL), Status::kTimeout);
  const std::int64_t waited = monotonic_ns() - t1;
  EXPECT_GE(waited, 20000000LL);
  EXPECT_LT(waited, 40000000LL);
}

TEST(UdpLoopback, SendReceiveAndE2EDoNotAllocate) {
  MIC_REQUIRE_NETNS();
  MIC_REQUIRE_ALLOC_COUNTER();
  Pair p;  // start-up may allocate
  E2EProtector prot;
  E2EMonitor mon;
  Frame r;
  const std::uint8_t junk[] = {0xc1, 0x02};
  long ok = 0;
  mic::testing::start_counting_allocs();
  for (std::uint32_t k = 0; k < 200; ++k) {
    p.a.send(sync_frame(prot, k));
    p.a.send_raw(junk, sizeof junk);
    if (p.b.receive(r, monotonic_ns() + 200000000LL) == Status::kOk && mon.check(r) == E2EResult::kOk) ++ok;
    (void)p.a.receive(r, kPoll);  // own frames and garbage, dropped
  }
  EXPECT_EQ(mic::testing::stop_counting_allocs(), 0) << "heap allocations inside send/receive/check";
  EXPECT_EQ(ok, 200);
  EXPECT_GE(p.b.stats().rx_malformed, 1u);
  mic::testing::start_counting_allocs();
  void* probe = ::operator new(16);  // the counter itself works (a call, not elidable)
  ::operator delete(probe);
  EXPECT_EQ(mic::testing::stop_counting_allocs(), 1);
}

TEST(UdpLoopback, InvalidFramesAreNotSent) {
  MIC_REQUIRE_NETNS();
  Pair p;
  Frame f;
  f.id = 0x800;  // beyond 11 bits
  EXPECT_EQ(p.a.send(f), Status::kInvalidFrame);
  f.id = 0x100;
  f.flags = kFlagFd;
  f.len = 13;  // no CAN FD DLC for 13 bytes
  EXPECT_EQ(p.a.send(f), Status::kInvalidFrame);
  EXPECT_EQ(p.a.stats().tx_errors, 2u);
  EXPECT_EQ(p.a.stats().tx_frames, 0u);
}

}  // namespace
}  // namespace mic::bus

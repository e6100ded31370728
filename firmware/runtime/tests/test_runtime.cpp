// The node runtime against the kernel and against known sets:
//  - setup_realtime sets what it reports: the thread's CPU affinity (sched_getaffinity), its timer
//    slack (PR_GET_TIMERSLACK) and, with a priority, SCHED_FIFO at that priority
//    (pthread_getschedparam) when the process may (root or CAP_SYS_NICE); what it could not set is
//    named in `failed`, never silently missing;
//  - DurationHistogram's summary of a known set (the quantiles its status line and the plant's
//    summary print), and its overflow bin.
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <thread>

#include "mic/rt/histogram.hpp"
#include "mic/rt/realtime.hpp"

namespace {

TEST(Realtime, SetsTheAffinityAndTimerSlackItReports) {
  mic::rt::RealtimeSetup r;
  cpu_set_t got;
  CPU_ZERO(&got);
  long slack = -1;
  std::thread([&] {
    r = mic::rt::setup_realtime({0, 0, true}, nullptr);
    ::sched_getaffinity(0, sizeof got, &got);
    slack = ::prctl(PR_GET_TIMERSLACK, 0UL, 0UL, 0UL, 0UL);
  }).join();
  ASSERT_TRUE(r.pinned) << r.failed;
  EXPECT_EQ(CPU_COUNT(&got), 1);
  EXPECT_TRUE(CPU_ISSET(0, &got));
  ASSERT_TRUE(r.slack) << r.failed;
  EXPECT_EQ(slack, 1);
  EXPECT_FALSE(r.fifo) << "priority 0 stays SCHED_OTHER";
  EXPECT_FALSE(r.mlocked);
  EXPECT_EQ(r.done, "affinity cpu 0, timer slack 1 ns");
}

TEST(Realtime, FifoAtTheAskedPriorityOrNamedInFailed) {
  mic::rt::RealtimeSetup r;
  int policy = -1;
  sched_param sp{};
  std::thread([&] {
    r = mic::rt::setup_realtime({1, -1, true}, nullptr);
    ::pthread_getschedparam(::pthread_self(), &policy, &sp);
  }).join();
  ::munlockall();
  if (r.fifo) {
    EXPECT_EQ(policy, SCHED_FIFO);
    EXPECT_EQ(sp.sched_priority, 1);
    EXPECT_NE(r.done.find("SCHED_FIFO 1"), std::string::npos) << r.done;
  } else {
    EXPECT_EQ(policy, SCHED_OTHER);
    EXPECT_NE(r.failed.find("SCHED_FIFO 1: "), std::string::npos) << "a failure is named: " << r.failed;
  }
  if (::geteuid() == 0) {
    EXPECT_TRUE(r.fifo && r.mlocked) << r.failed;
  }
}

TEST(DurationHistogram, SummaryOfAKnownSetAndTheOverflowBin) {
  mic::rt::DurationHistogram<100> h;
  EXPECT_EQ(h.json(), "null");
  for (int i = 0; i < 50; ++i) h.add(i * 1000 + 500);  // 0.5 .. 49.5 us, one per 1 us bin
  EXPECT_EQ(h.json(), "{\"n\": 50, \"mean\": 25.00, \"p50\": 25.0, \"p99\": 50.0, \"max\": 49.5}");
  h.add(2'000'000);  // 2 ms: beyond the 100 bins, in the overflow bin; the quantile reports the maximum
  EXPECT_EQ(h.quantile_us(1.0), 2000.0);
  EXPECT_EQ(h.max_ns(), 2'000'000);
}

}  // namespace

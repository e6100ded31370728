// Publisher: every pushed record is published once, in order, encoded as the
// generated LCM types (file:// provider: a real LCM log, no network), the
// control-side push does not allocate, overflow reaches the published
// messages; and over UDP multicast inside a private network namespace.
#include "publisher.h"
#include "sized.h"

#include <gtest/gtest.h>

#include "alloc_counter.hpp"  // firmware/testing
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <lcm/lcm-cpp.hpp>
#include <new>
#include <string>

#include "mic_lcm_channels.h"


namespace mic::telemetry {
namespace {

CycleRecord sized_record() {
  CycleRecord r{};
  size_status(r.status, 8, 5, 2);   // the paper's robot
  return r;
}

// The values of cycle `cycle`, written into a sized record's elements (no allocation).
void fill_record(CycleRecord& r, std::int64_t cycle) {
  r.status.utime = 1000 * cycle;
  r.status.cycle = cycle;
  r.status.mode = mic_lcm::controller_status_t::MODE_RUN;
  r.status.object_error_m[0] = 1e-3 * static_cast<double>(cycle);
  r.status.ee_force_required_N[1][0] = -static_cast<double>(cycle);
  r.status.joint_torque_cmd_Nm[4] = 0.5;
  r.timing.utime = r.status.utime;
  r.timing.cycle = cycle;
  r.timing.period_ns = 1'000'000;
  r.timing.execution_ns = 12'345;
}

CycleRecord make_record(std::int64_t cycle) {
  CycleRecord r = sized_record();
  fill_record(r, cycle);
  return r;
}

std::string temp_path(const char* name) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir ? dir : "/tmp") + "/" + name + "_" + std::to_string(getpid()) + ".lcmlog";
}

// Property: N records pushed -> N status and N timing messages in the log, in
// cycle order, each decoding to the values pushed; one health message with
// the Publisher's own counters.
TEST(Publisher, FileLogHasEveryRecordOnceInOrder) {
  const std::string path = temp_path("mic_publisher_test");
  constexpr std::int64_t kN = 500;
  {
    PublisherConfig cfg;
    cfg.lcm_url = "file://" + path + "?mode=w";
    Publisher pub(cfg);
    ASSERT_TRUE(pub.start(sized_record())) << pub.error();
    // this thread plays the control task (no counter under TSan: the rest of the test, the
    // publishing thread against the control thread, is what TSan is for)
    CycleRecord r = sized_record();   // the control task's record, sized at start-up
    if (MIC_ALLOC_COUNTER_AVAILABLE) mic::testing::start_counting_allocs();
    std::int64_t accepted = 0;
    for (std::int64_t c = 0; c < kN; ++c) {
      fill_record(r, c);
      accepted += pub.try_push(r) ? 1 : 0;
    }
    // Health after every cycle record is out, so its counter is exact.
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (pub.published() < static_cast<std::uint64_t>(2 * kN) &&
           std::chrono::steady_clock::now() < until) {
      std::this_thread::yield();
    }
    mic_lcm::node_health_t h{};
    h.utime = 1000 * kN;
    h.node = mic_lcm::node_health_t::NODE_CONTROLLER;
    bool health_ok = pub.try_push(h);
    if (MIC_ALLOC_COUNTER_AVAILABLE) {
      EXPECT_EQ(mic::testing::stop_counting_allocs(), 0) << "try_push allocated on the control thread";
    }
    ASSERT_EQ(accepted, kN) << "queue of " << Publisher::kCycleQueueCapacity << " overflowed";
    ASSERT_TRUE(health_ok);
    pub.stop();
    EXPECT_EQ(pub.published(), static_cast<std::uint64_t>(2 * kN + 1));
    EXPECT_EQ(pub.publish_errors(), 0u);
  }
  lcm::LogFile log(path, "r");
  ASSERT_TRUE(log.good()) << path;
  std::int64_t next_status = 0, next_timing = 0, health = 0;
  while (const lcm::LogEvent* ev = log.readNextEvent()) {
    const std::string ch = ev->channel;
    if (ch == mic_lcm::channels::kMIC_CONTROLLER_STATUS) {
      mic_lcm::controller_status_t m{};
      ASSERT_GE(m.decode(ev->data, 0, static_cast<int>(ev->datalen)), 0);
      const CycleRecord want = make_record(next_status);
      EXPECT_EQ(m.cycle, next_status);
      EXPECT_EQ(m.utime, want.status.utime);
      EXPECT_EQ(m.object_error_m[0], want.status.object_error_m[0]);
      EXPECT_EQ(m.ee_force_required_N[1][0], want.status.ee_force_required_N[1][0]);
      EXPECT_EQ(m.joint_torque_cmd_Nm[4], 0.5);
      ++next_status;
    } else if (ch == mic_lcm::channels::kMIC_TASK_TIMING) {
      mic_lcm::task_timing_t m{};
      ASSERT_GE(m.decode(ev->data, 0, static_cast<int>(ev->datalen)), 0);
      EXPECT_EQ(m.cycle, next_timing);
      EXPECT_EQ(m.execution_ns, 12'345);
      ++next_timing;
    } else if (ch == mic_lcm::channels::kMIC_HEALTH_CONTROLLER) {
      mic_lcm::node_health_t m{};
      ASSERT_GE(m.decode(ev->data, 0, static_cast<int>(ev->datalen)), 0);
      EXPECT_EQ(m.telemetry_published, 2 * kN);  // published before it
      EXPECT_EQ(m.telemetry_overflows, 0);
      ++health;
    } else {
      ADD_FAILURE() << "unexpected channel " << ch;
    }
  }
  EXPECT_EQ(next_status, kN);
  EXPECT_EQ(next_timing, kN);
  EXPECT_EQ(health, 1);
  std::remove(path.c_str());
}

// Property: overflow is reported: pushing faster than capacity before the
// thread runs gives overflows() = pushes - accepted, and a health message
// published afterwards carries that count.
TEST(Publisher, OverflowIsCountedAndPublished) {
  const std::string path = temp_path("mic_publisher_overflow");
  constexpr std::int64_t kPushes = 3 * static_cast<std::int64_t>(Publisher::kCycleQueueCapacity);
  std::uint64_t accepted = 0, dropped = 0;
  {
    PublisherConfig cfg;
    cfg.lcm_url = "file://" + path + "?mode=w";
    cfg.poll_period = std::chrono::microseconds(200'000);  // consumer asleep most of the time
    Publisher pub(cfg);
    ASSERT_TRUE(pub.start(sized_record())) << pub.error();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // thread is now sleeping
    for (std::int64_t c = 0; c < kPushes; ++c) accepted += pub.try_push(make_record(c)) ? 1 : 0;
    dropped = pub.overflows();
    EXPECT_EQ(accepted + dropped, static_cast<std::uint64_t>(kPushes));
    EXPECT_GE(dropped, static_cast<std::uint64_t>(kPushes) - 2 * Publisher::kCycleQueueCapacity);
    mic_lcm::node_health_t h{};
    ASSERT_TRUE(pub.try_push(h));
    pub.stop();
    EXPECT_EQ(pub.published(), 2 * accepted + 1);
  }
  lcm::LogFile log(path, "r");
  ASSERT_TRUE(log.good());
  std::int64_t reported = -1, statuses = 0, last_cycle = -1;
  while (const lcm::LogEvent* ev = log.readNextEvent()) {
    if (std::string(ev->channel) == mic_lcm::channels::kMIC_HEALTH_CONTROLLER) {
      mic_lcm::node_health_t m{};
      ASSERT_GE(m.decode(ev->data, 0, static_cast<int>(ev->datalen)), 0);
      reported = m.telemetry_overflows;
    } else if (std::string(ev->channel) == mic_lcm::channels::kMIC_CONTROLLER_STATUS) {
      mic_lcm::controller_status_t m{};
      ASSERT_GE(m.decode(ev->data, 0, static_cast<int>(ev->datalen)), 0);
      EXPECT_GT(m.cycle, last_cycle);  // drops leave gaps, never reorder
      last_cycle = m.cycle;
      ++statuses;
    }
  }
  EXPECT_EQ(reported, static_cast<std::int64_t>(dropped));
  EXPECT_EQ(statuses, static_cast<std::int64_t>(accepted));
  std::remove(path.c_str());
}

// Property: start() fails with a message naming the URL when LCM cannot open.
TEST(Publisher, BadUrlFailsAtStartUp) {
  PublisherConfig cfg;
  cfg.lcm_url = "nosuchprovider://x";
  Publisher pub(cfg);
  EXPECT_FALSE(pub.start());
  EXPECT_NE(std::string(pub.error()).find("nosuchprovider://x"), std::string::npos);
}

// Property: over real UDP multicast (ttl=0, private namespace) a subscriber
// receives every status message in order. Runs only under run_in_netns.sh
// (ctest test telemetry_lcm_udpm), which sets MIC_NETNS=1.
TEST(PublisherUdpm, SubscriberReceivesEveryCycle) {
  if (std::getenv("MIC_NETNS") == nullptr) {
    GTEST_SKIP() << "needs a private network namespace: ctest runs it as telemetry_lcm_udpm";
  }
  const std::string url = mic_lcm::kDefaultUrl;
  lcm::LCM sub(url);
  ASSERT_TRUE(sub.good());
  std::int64_t next = 0, bad = 0;
  struct Handler {
    std::int64_t* next;
    std::int64_t* bad;
    void on(const lcm::ReceiveBuffer*, const std::string&, const mic_lcm::controller_status_t* m) {
      if (m->cycle != *next) ++*bad;
      *next = m->cycle + 1;
    }
  } handler{&next, &bad};
  // LCM queues at most 30 messages per subscription by default and drops the
  // rest silently; a publisher thread scheduled late sends a burst larger than
  // that. This test is about the transport, so the subscriber queue is unbounded.
  lcm::Subscription* s =
      sub.subscribe(mic_lcm::channels::kMIC_CONTROLLER_STATUS, &Handler::on, &handler);
  ASSERT_NE(s, nullptr);
  s->setQueueCapacity(0);
  constexpr std::int64_t kN = 200;
  PublisherConfig cfg;
  cfg.lcm_url = url;
  Publisher pub(cfg);
  ASSERT_TRUE(pub.start(sized_record())) << pub.error();
  for (std::int64_t c = 0; c < kN; ++c) {
    ASSERT_TRUE(pub.try_push(make_record(c)));
    std::this_thread::sleep_for(std::chrono::microseconds(200));
    while (sub.handleTimeout(0) > 0) {
    }
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (next < kN && std::chrono::steady_clock::now() < deadline) sub.handleTimeout(50);
  pub.stop();
  EXPECT_EQ(next, kN);
  EXPECT_EQ(bad, 0);
}

}  // namespace
}  // namespace mic::telemetry

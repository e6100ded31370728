// FaultDriver (fault_driver.hpp): each rule does what it says to the frames of its ID and to no
// other ID, counts what it injected, and is reproducible from its seed. Driven by a scripted
// inner driver (no sockets), so every property is exact.
#include "mic/bus/fault_driver.hpp"

#include <gtest/gtest.h>

#include <deque>
#include <memory>
#include <vector>

#include "mic/bus/factory.hpp"

namespace mic::bus {
namespace {

/// Returns the scripted frames in order, then kTimeout.
class Script final : public Driver {
 public:
  explicit Script(std::deque<Frame> f) : frames_(std::move(f)) {}
  Status send(const Frame&) noexcept override { return Status::kOk; }
  Status receive(Frame& out, std::int64_t) noexcept override {
    if (frames_.empty()) return Status::kTimeout;
    out = frames_.front();
    frames_.pop_front();
    return Status::kOk;
  }
  const DriverStats& stats() const noexcept override { return st_; }
  const char* name() const noexcept override { return "script"; }
  int rx_fd() const noexcept override { return -1; }

 private:
  std::deque<Frame> frames_;
  DriverStats st_;
};

Frame frame(std::uint32_t id, std::uint8_t seq) {
  Frame f;
  f.id = id;
  f.len = 8;
  f.flags = kFlagFd;
  f.data[0] = seq;
  return f;
}

/// n frames alternating IDs 0x180 and 0x100, data[0] = index / 2 (per-ID sequence).
std::deque<Frame> traffic(int n) {
  std::deque<Frame> q;
  for (int i = 0; i < n; ++i) q.push_back(frame(i % 2 ? 0x100 : 0x180, static_cast<std::uint8_t>(i / 2)));
  return q;
}

std::vector<Frame> drain(FaultDriver& d) {
  std::vector<Frame> out;
  Frame f;
  while (d.receive(f, kPoll) == Status::kOk) out.push_back(f);
  return out;
}

std::unique_ptr<FaultDriver> make(const char* spec, std::deque<Frame> in) {
  std::array<FaultRule, kMaxFaultRules> rules{};
  int n = 0;
  std::uint64_t seed = 0;
  EXPECT_EQ(parse_fault_spec(spec, rules, n, seed), "");
  return std::make_unique<FaultDriver>(std::make_unique<Script>(std::move(in)), rules, n, seed);
}

int count_id(const std::vector<Frame>& v, std::uint32_t id) {
  int c = 0;
  for (const auto& f : v) c += f.id == id;
  return c;
}

TEST(FaultDriver, RandomDropHitsOnlyItsIdAtItsRate) {
  auto d = make("0x180:drop:0.05,seed=3", traffic(200000));
  const auto out = drain(*d);
  EXPECT_EQ(count_id(out, 0x100), 100000) << "another ID is untouched";
  const double lost = 1.0 - count_id(out, 0x180) / 100000.0;
  EXPECT_NEAR(lost, 0.05, 0.003);   // binomial sd 0.0007: 4 sd
  EXPECT_EQ(d->fault_stats().dropped, 100000u - static_cast<unsigned>(count_id(out, 0x180)));
}

TEST(FaultDriver, BurstDropsExactlyNConsecutiveFramesFromTheKth) {
  auto d = make("0x180:burst:20@50", traffic(400));
  const auto out = drain(*d);
  std::vector<int> seq;
  for (const auto& f : out)
    if (f.id == 0x180) seq.push_back(f.data[0]);
  ASSERT_EQ(seq.size(), 180u);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(seq[static_cast<std::size_t>(i)], i);
  EXPECT_EQ(seq[50], 70) << "frames 50..69 of the ID are gone";
  EXPECT_EQ(d->fault_stats().burst_dropped, 20u);
}

TEST(FaultDriver, DelayOneSwapsAFrameWithTheNextArrival) {
  auto d = make("0x180:delay:1:1", traffic(6));   // every 0x180 frame held for one arrival
  const auto out = drain(*d);
  ASSERT_EQ(out.size(), 6u) << "delayed, not lost";
  // arrivals 180/0, 100/0, 180/1, 100/1, 180/2, 100/2 -> 100/0, 180/0, 100/1, 180/1, ...
  EXPECT_EQ(out[0].id, 0x100u);
  EXPECT_EQ(out[1].id, 0x180u);
  EXPECT_EQ(out[1].data[0], 0);
  EXPECT_EQ(out[2].id, 0x100u);
  EXPECT_EQ(d->fault_stats().delayed, 3u);
}

TEST(FaultDriver, AHeldBackFrameIsDeliveredWhenTrafficStops) {
  auto d = make("0x180:delay:1:50", traffic(3));
  const auto out = drain(*d);
  EXPECT_EQ(out.size(), 3u);
  EXPECT_EQ(out.back().id, 0x180u);
}

TEST(FaultDriver, DuplicateDeliversTheSameFrameTwice) {
  auto d = make("0x100:dup:1", traffic(4));
  const auto out = drain(*d);
  ASSERT_EQ(out.size(), 6u);
  EXPECT_EQ(out[1].id, 0x100u);
  EXPECT_EQ(out[2].id, 0x100u);
  EXPECT_EQ(out[1].data, out[2].data);
  EXPECT_EQ(d->fault_stats().duplicated, 2u);
}

TEST(FaultDriver, FlipChangesExactlyOneBitOfThePayload) {
  auto d = make("0x180:flip:1", traffic(2000));
  const auto out = drain(*d);
  ASSERT_EQ(out.size(), 2000u);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const Frame want = frame(out[i].id, static_cast<std::uint8_t>(i / 2));
    int bits = 0;
    for (int b = 0; b < 8; ++b) bits += __builtin_popcount(static_cast<unsigned>(out[i].data[static_cast<std::size_t>(b)] ^ want.data[static_cast<std::size_t>(b)]));
    EXPECT_EQ(bits, out[i].id == 0x180 ? 1 : 0) << i;
  }
  EXPECT_EQ(d->fault_stats().flipped, 1000u);
}

TEST(FaultDriver, TheSameSeedGivesTheSameFaults) {
  auto a = make("0x180:drop:0.3,0x100:flip:0.2,seed=11", traffic(5000));
  auto b = make("0x180:drop:0.3,0x100:flip:0.2,seed=11", traffic(5000));
  auto c = make("0x180:drop:0.3,0x100:flip:0.2,seed=12", traffic(5000));
  const auto oa = drain(*a), ob = drain(*b), oc = drain(*c);
  ASSERT_EQ(oa.size(), ob.size());
  for (std::size_t i = 0; i < oa.size(); ++i) EXPECT_TRUE(oa[i].id == ob[i].id && oa[i].data == ob[i].data);
  EXPECT_NE(oa.size(), oc.size());
}

TEST(FaultDriver, BadSpecsAreRefusedNamingTheRule) {
  std::array<FaultRule, kMaxFaultRules> r{};
  int n = 0;
  std::uint64_t s = 0;
  EXPECT_NE(parse_fault_spec("0x180:drop:1.5", r, n, s).find("'0x180:drop:1.5'"), std::string::npos);
  EXPECT_NE(parse_fault_spec("0x180:melt:0.1", r, n, s).find("kind must be"), std::string::npos);
  EXPECT_NE(parse_fault_spec("zz:drop:0.1", r, n, s).find("CAN identifier"), std::string::npos);
  EXPECT_NE(parse_fault_spec("0x180:burst:0@3", r, n, s).find("burst:N@K"), std::string::npos);
  EXPECT_NE(parse_fault_spec("seed=4", r, n, s).find("no rule"), std::string::npos);
  std::string err;
  EXPECT_EQ(open_driver("udp+faults=0x180:drop:2", err), nullptr);
  EXPECT_NE(err.find("0x180:drop:2"), std::string::npos) << err;
}

}  // namespace
}  // namespace mic::bus

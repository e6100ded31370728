// E2E profile 5 layer and the receiver's checks (e2e.hpp): CRC definition, protect/check round
// trip, each rejection kind counted per message and in total, and the rule that a rejected frame
// changes nothing (so no replay or burst of bad frames can make the next genuine one fail).
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "mic/bus/e2e.hpp"
#include "mic.h"

namespace mic::bus {
namespace {

Frame make_sync(E2EProtector& p, std::uint32_t cycle) {
  Frame f;
  EXPECT_TRUE(E2EProtector::prepare(f, can::db::sync::kId));
  mic_sync_t m{};
  m.mode = 1;
  m.cycle = cycle;
  m.period_s = mic_sync_period_s_encode(0.001);
  EXPECT_EQ(mic_sync_pack(f.data.data(), &m, f.data.size()), can::db::sync::kLength);
  EXPECT_TRUE(p.protect(f));
  return f;
}

TEST(Crc16, StandardCheckValue) {
  // CRC-16/CCITT-FALSE catalogue check value (reveng): "123456789" -> 0x29B1.
  const char* s = "123456789";
  EXPECT_EQ(crc16_ccitt_false(reinterpret_cast<const std::uint8_t*>(s), 9), 0x29B1);
}

TEST(Crc16, DataIdEntersTheCrc) {
  // Profile 5: the same payload under another data ID must not verify (masquerade).
  std::uint8_t d[12] = {0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  EXPECT_NE(e2e_crc(d, 12, 0x1001), e2e_crc(d, 12, 0x1002));
}

TEST(E2E, ProtectedFramesPassAndCountersAdvanceByOne) {
  E2EProtector p;
  E2EMonitor mon;
  for (std::uint32_t k = 0; k < 300; ++k) {  // across the 255 -> 0 wrap
    const Frame f = make_sync(p, k);
    EXPECT_EQ(f.data[2], static_cast<std::uint8_t>(k));
    int idx = -1;
    ASSERT_EQ(mon.check(f, &idx), E2EResult::kOk) << "cycle " << k;
    EXPECT_EQ(idx, can::db::message_index(can::db::sync::kId));
  }
  EXPECT_EQ(mon.total(E2EResult::kOk), 300u);
  EXPECT_EQ(mon.total_rejected(), 0u);
}

TEST(E2E, EveryRejectionKindIsCountedPerMessage) {
  E2EProtector p;
  E2EMonitor mon;
  const auto si = static_cast<std::size_t>(can::db::message_index(can::db::sync::kId));
  Frame f0 = make_sync(p, 0);
  ASSERT_EQ(mon.check(f0), E2EResult::kOk);

  EXPECT_EQ(mon.check(f0), E2EResult::kStale);  // the same frame again: not later (default rule)
  // the same counter with a fresh value: a stuck sender
  p.set_next_counter(si, 0);
  EXPECT_EQ(mon.check(make_sync(p, 1)), E2EResult::kRepeated);

  Frame bad = make_sync(p, 1);
  bad.data[5] ^= 0x01;  // one payload bit flipped
  EXPECT_EQ(mon.check(bad), E2EResult::kBadCrc);

  Frame shortf = make_sync(p, 2);
  shortf.len = 8;
  EXPECT_EQ(mon.check(shortf), E2EResult::kWrongLength);

  Frame classic = make_sync(p, 3);
  classic.flags = 0;  // DBC says CAN FD
  EXPECT_EQ(mon.check(classic), E2EResult::kWrongLength);

  Frame unknown = f0;
  unknown.id = 0x123;
  EXPECT_EQ(mon.check(unknown), E2EResult::kUnknownId);

  const auto& st = mon.stats(si);
  EXPECT_EQ(st.by_result[static_cast<std::size_t>(E2EResult::kOk)], 1u);
  EXPECT_EQ(st.by_result[static_cast<std::size_t>(E2EResult::kStale)], 1u);
  EXPECT_EQ(st.by_result[static_cast<std::size_t>(E2EResult::kRepeated)], 1u);
  EXPECT_EQ(st.by_result[static_cast<std::size_t>(E2EResult::kBadCrc)], 1u);
  EXPECT_EQ(st.by_result[static_cast<std::size_t>(E2EResult::kWrongLength)], 2u);
  EXPECT_EQ(mon.total(E2EResult::kUnknownId), 1u);
  EXPECT_EQ(mon.total_rejected(), 6u);
}

TEST(E2E, AGapIsAcceptedAndCountedNotRejected) {
  // Freshness says whether a frame is current, the counter only whether it repeats: the frame
  // after lost ones is accepted (profile 5's OKSOMELOST) and the gap counted.
  E2EProtector p;
  E2EMonitor mon;
  ASSERT_EQ(mon.check(make_sync(p, 0)), E2EResult::kOk);
  make_sync(p, 1), make_sync(p, 2), make_sync(p, 3);  // sent, lost
  EXPECT_EQ(mon.check(make_sync(p, 4)), E2EResult::kOk);
  EXPECT_EQ(mon.total_gap(), 3u);
  EXPECT_EQ(mon.check(make_sync(p, 5)), E2EResult::kOk);
  EXPECT_EQ(mon.total_gap(), 3u);
  EXPECT_EQ(mon.total_rejected(), 0u);
}

TEST(E2E, ARejectedFrameChangesNothingSoTheNextGenuineOneIsAccepted) {
  // The replay of issue 24: old frames (any counter, an older Cycle), a copy of the last frame,
  // corrupted and truncated ones, in a burst between two genuine frames. The genuine frame after
  // the burst is accepted, with no gap, exactly as without the burst.
  E2EProtector p;
  std::vector<Frame> old;
  for (std::uint32_t k = 0; k < 300; ++k) old.push_back(make_sync(p, k));  // every counter value
  E2EMonitor mon;
  const auto si = static_cast<std::size_t>(can::db::message_index(can::db::sync::kId));
  // the node's rule: the next cycle only (the plant in lockstep)
  std::uint32_t expect = 300;
  const auto next_cycle = [&expect](const FreshnessQuery& q) { return q.value == expect; };
  p.set_next_counter(si, 7);
  ASSERT_EQ(mon.check(make_sync(p, 300), next_cycle), E2EResult::kOk);
  ++expect;
  for (const Frame& f : old) EXPECT_EQ(mon.check(f, next_cycle), E2EResult::kStale);
  const Frame last = make_sync(p, 301);
  p.set_next_counter(si, 8);
  ASSERT_EQ(mon.check(last, next_cycle), E2EResult::kOk);
  ++expect;
  EXPECT_EQ(mon.check(last, next_cycle), E2EResult::kStale);  // a copy of the last genuine one
  Frame bad = make_sync(p, 302);
  p.set_next_counter(si, 9);
  bad.data[9] ^= 0x80;
  EXPECT_EQ(mon.check(bad, next_cycle), E2EResult::kBadCrc);
  Frame trunc = old[5];
  trunc.len = 12;
  EXPECT_EQ(mon.check(trunc, next_cycle), E2EResult::kWrongLength);
  EXPECT_EQ(mon.check(make_sync(p, 302), next_cycle), E2EResult::kOk);
  EXPECT_EQ(mon.total_gap(), 0u);
  EXPECT_EQ(mon.stats(si).accepted(), 3u);
  EXPECT_EQ(mon.stats(si).rejected(), 303u);
}

TEST(E2E, ANodeRejectsFramesUnderItsOwnIdsAndAnObserverTakesAll) {
  E2EProtector p;
  E2EMonitor plant{can::db::Node::kPlant}, controller{can::db::Node::kController}, observer;
  const Frame f = make_sync(p, 0);  // sent by the controller
  EXPECT_EQ(plant.check(f), E2EResult::kOk);
  EXPECT_EQ(controller.check(f), E2EResult::kNotReceiver);
  EXPECT_EQ(observer.check(f), E2EResult::kOk);
}

TEST(E2E, HeartbeatFreshnessIsWrittenByTheProtectorAndMustAdvance) {
  E2EProtector p;
  E2EMonitor mon{can::db::Node::kController};
  const auto hi = static_cast<std::size_t>(can::db::message_index(can::db::hb_plant::kId));
  std::vector<Frame> hb;
  for (int n = 0; n < 3; ++n) {
    Frame f;
    ASSERT_TRUE(E2EProtector::prepare(f, can::db::hb_plant::kId));
    ASSERT_TRUE(p.protect(f));
    EXPECT_EQ(freshness_value(f, hi), static_cast<std::uint32_t>(n));
    hb.push_back(f);
  }
  EXPECT_EQ(mon.check(hb[0]), E2EResult::kOk);
  EXPECT_EQ(mon.check(hb[2]), E2EResult::kOk);   // hb[1] lost: a gap of 1
  EXPECT_EQ(mon.check(hb[1]), E2EResult::kStale);  // late or replayed: older than hb[2]
  EXPECT_EQ(mon.check(hb[0]), E2EResult::kStale);
  EXPECT_EQ(mon.total_gap(), 1u);
  mon.resync_sender(can::db::Node::kPlant);          // the plant was lost: a new sequence
  EXPECT_EQ(mon.check(hb[0]), E2EResult::kOk);
}

TEST(E2E, GarbagePayloadsAreRejectedNotAccepted) {
  // 10000 random payloads under a DBC ID and length: a 16-bit CRC lets about
  // 1/65536 through, so none of these fixed-seed ones may pass.
  E2EMonitor mon;
  Frame f;
  ASSERT_TRUE(E2EProtector::prepare(f, can::db::sensor_arms::kId));
  std::uint32_t x = 12345;
  for (int n = 0; n < 10000; ++n) {
    for (std::size_t i = 0; i < f.len; ++i) {
      x = x * 1664525u + 1013904223u;
      f.data[i] = static_cast<std::uint8_t>(x >> 24);
    }
    const E2EResult r = mon.check(f);
    EXPECT_NE(r, E2EResult::kOk);
  }
  EXPECT_EQ(mon.total(E2EResult::kBadCrc), 10000u);
}

TEST(E2E, ProtectRefusesUnknownIdAndWrongLength) {
  E2EProtector p;
  Frame f;
  EXPECT_FALSE(E2EProtector::prepare(f, 0x7FF));
  ASSERT_TRUE(E2EProtector::prepare(f, can::db::cmd_actuators::kId));
  f.len = 31;
  EXPECT_FALSE(p.protect(f));
  f.id = 0x7FF;
  f.len = 48;
  EXPECT_FALSE(p.protect(f));
}

}  // namespace
}  // namespace mic::bus

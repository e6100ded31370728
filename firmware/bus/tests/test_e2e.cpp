// E2E profile 5 layer: CRC definition, protect/check round trip, and each
// rejection kind counted per message and in total.
#include <gtest/gtest.h>

#include <cstring>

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

  EXPECT_EQ(mon.check(f0), E2EResult::kRepeated);  // same counter again

  Frame bad = make_sync(p, 1);
  bad.data[5] ^= 0x01;  // one payload bit flipped
  EXPECT_EQ(mon.check(bad), E2EResult::kBadCrc);

  Frame shortf = make_sync(p, 2);
  shortf.len = 8;
  EXPECT_EQ(mon.check(shortf), E2EResult::kWrongLength);

  Frame classic = make_sync(p, 3);
  classic.flags = 0;  // DBC says CAN FD
  EXPECT_EQ(mon.check(classic), E2EResult::kWrongLength);

  // Counters 1, 2, 3 were consumed above without being accepted: 4 skips 1..3.
  Frame skipped = make_sync(p, 4);
  EXPECT_EQ(mon.check(skipped), E2EResult::kSkipped);
  // ... and resynchronises: the next one in sequence passes.
  EXPECT_EQ(mon.check(make_sync(p, 5)), E2EResult::kOk);

  Frame unknown = f0;
  unknown.id = 0x123;
  EXPECT_EQ(mon.check(unknown), E2EResult::kUnknownId);

  const auto& st = mon.stats(si);
  EXPECT_EQ(st.by_result[static_cast<std::size_t>(E2EResult::kOk)], 2u);
  EXPECT_EQ(st.by_result[static_cast<std::size_t>(E2EResult::kRepeated)], 1u);
  EXPECT_EQ(st.by_result[static_cast<std::size_t>(E2EResult::kBadCrc)], 1u);
  EXPECT_EQ(st.by_result[static_cast<std::size_t>(E2EResult::kWrongLength)], 2u);
  EXPECT_EQ(st.by_result[static_cast<std::size_t>(E2EResult::kSkipped)], 1u);
  EXPECT_EQ(mon.total(E2EResult::kUnknownId), 1u);
  EXPECT_EQ(mon.total_rejected(), 6u);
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
  f.len = 32;
  EXPECT_FALSE(p.protect(f));
}

}  // namespace
}  // namespace mic::bus

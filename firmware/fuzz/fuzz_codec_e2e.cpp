// Fuzz target: E2E check (mic/bus/e2e.hpp) and the generated cantools codec
// (mic.h) on a stream of arbitrary frames, as the controller's receive path
// sees them after the driver.
//
// Input: a sequence of records [selector][flags][len][payload: len bytes].
// selector picks a DBC message (or an unknown ID); bit 7 of flags asks the
// harness to protect the payload with a valid CRC and the next alive counter
// (so the checks past the CRC are reached too).
//
// Properties checked (abort = finding):
//  - E2EMonitor::check() accepts (kOk) only a frame of a DBC ID, of the DBC
//    length, FD, whose CRC is the profile-5 CRC over it and the data ID;
//  - a frame protected by E2EProtector is never rejected for length or CRC;
//  - the per-message and total counters add up to the number of frames checked;
//  - a rejected frame changes nothing: every verdict equals that of a monitor which saw only the
//    frames accepted before (replays, forgeries and bursts cannot make a later frame fail or pass);
//  - for an accepted frame, unpack -> pack -> unpack is a fixed point of the
//    generated codec (pack of the first unpack equals pack of the second).
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "mic/bus/codec.hpp"

namespace {
namespace db = mic::can::db;
using mic::bus::E2EResult;
using mic::bus::Frame;

template <typename Msg>
void fixed_point(const Frame& f, int (*unpack)(Msg*, const std::uint8_t*, std::size_t),
                 int (*pack)(std::uint8_t*, const Msg*, std::size_t)) {
  Msg a{}, b{};
  if (unpack(&a, f.data.data(), f.len) != 0) std::abort();
  std::uint8_t p1[64] = {}, p2[64] = {};
  if (pack(p1, &a, f.len) != static_cast<int>(f.len)) std::abort();
  if (unpack(&b, p1, f.len) != 0) std::abort();
  if (pack(p2, &b, f.len) != static_cast<int>(f.len)) std::abort();
  if (std::memcmp(p1, p2, f.len) != 0) std::abort();
}

void check_codec(const Frame& f) {
  switch (f.id) {
    case db::sync::kId: fixed_point(f, mic_sync_unpack, mic_sync_pack); break;
    case db::cmd_actuators::kId: fixed_point(f, mic_cmd_actuators_unpack, mic_cmd_actuators_pack); break;
    case db::sensor_nav::kId: fixed_point(f, mic_sensor_nav_unpack, mic_sensor_nav_pack); break;
    case db::sensor_arms::kId: fixed_point(f, mic_sensor_arms_unpack, mic_sensor_arms_pack); break;
    case db::hb_controller::kId: fixed_point(f, mic_hb_controller_unpack, mic_hb_controller_pack); break;
    case db::hb_plant::kId: fixed_point(f, mic_hb_plant_unpack, mic_hb_plant_pack); break;
    default: std::abort();  // accepted, yet not a message of the DBC
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  mic::bus::E2EMonitor mon;
  mic::bus::E2EMonitor accepted_only;  // the same checks, fed only the frames mon accepted
  mic::bus::E2EProtector prot;
  std::size_t i = 0, checked = 0;
  while (i + 3 <= size && checked < 64) {
    const std::uint8_t sel = data[i], flags = data[i + 1];
    std::uint8_t len = static_cast<std::uint8_t>(data[i + 2] % (mic::bus::kMaxPayload + 1));
    i += 3;
    Frame f;
    const std::size_t m = sel % (db::kMessageCount + 1);
    f.id = m < db::kMessageCount ? db::kMessages[m].id : (static_cast<std::uint32_t>(sel) << 3) & 0x7ffu;
    f.flags = static_cast<std::uint8_t>(flags & 0x0fu);
    const bool protect = (flags & 0x80u) != 0 && m < db::kMessageCount;
    if (protect) {
      len = db::kMessages[m].length;
      f.flags = mic::bus::kFlagFd | mic::bus::kFlagBrs;
    }
    const std::size_t take = len <= size - i ? len : size - i;
    f.len = len;
    std::memcpy(f.data.data(), data + i, take);
    i += take;
    if (protect && !prot.protect(f)) std::abort();
    int index = -2;
    const E2EResult r = mon.check(f, &index);
    ++checked;
    mic::bus::E2EMonitor probe = accepted_only;
    if (probe.check(f) != r) std::abort();  // the rejected frames before this one changed mon's state
    if (r == E2EResult::kOk) accepted_only = probe;
    if (protect && (r == E2EResult::kWrongLength || r == E2EResult::kBadCrc || r == E2EResult::kUnknownId))
      std::abort();
    if (r == E2EResult::kOk) {
      if (index < 0) std::abort();
      const auto& msg = db::kMessages[static_cast<std::size_t>(index)];
      if (f.extended() || f.id != msg.id || f.len != msg.length || !f.fd()) std::abort();
      const auto crc = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
      if (crc != mic::bus::e2e_crc(f.data.data(), f.len, msg.data_id)) std::abort();
      check_codec(f);
    }
  }
  std::uint64_t sum = 0;
  for (std::size_t k = 0; k < mic::bus::kE2EResultCount; ++k) sum += mon.total(static_cast<E2EResult>(k));
  if (sum != checked) std::abort();
  std::uint64_t per = mon.total(E2EResult::kUnknownId);
  for (std::size_t k = 0; k < db::kMessageCount; ++k) per += mon.stats(k).accepted() + mon.stats(k).rejected();
  if (per != checked) std::abort();
  return 0;
}

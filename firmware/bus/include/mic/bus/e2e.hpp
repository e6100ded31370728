// End-to-end protection of every frame of mic.dbc, as in AUTOSAR E2E profile 5, and the
// receiver's checks of docs/cycle-contract.md ("Receiving a frame").
//
// Layout (checked against the DBC at build time by gen_db_header.py):
//   bytes 0-1  E2eCrc      CRC-16/CCITT-FALSE, little endian
//   byte  2    E2eCounter  alive counter, +1 per transmission, wraps 255 -> 0
//   bytes 3..  payload (cantools layout), with one 32-bit freshness value (Cycle, written by the
//              node, or Freshness, +1 per transmission, written here) and SecOcMac last
// CRC = CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0)
// over bytes 2..len-1, then the message's data ID (DBC attribute E2EDataID)
// low byte, high byte.
//
// The receiver (E2EMonitor) checks, in this order, after the driver's MAC check (secoc.hpp):
//   1 the ID is in the DBC               kUnknownId
//   2 the message is addressed to us     kNotReceiver (a frame under our own ID: an impostor)
//   3 the length is the DBC length, FD   kWrongLength
//   4 the CRC                            kBadCrc
//   5 freshness: the receiving node's rule for the message's freshness value (a callable; the
//     default: later than the last accepted value, modulo 2^32, or any value as the first of a
//     sequence)                          kStale
//   6 the alive counter is not the last accepted one (a repeated frame or a stuck sender)
//                                        kRepeated
// A frame that fails any check changes nothing but the counts: the last accepted counter and
// freshness value are committed only when every check passed. A counter gap (frames of the
// sender this receiver did not accept in between: lost, late or rejected) is accepted and
// counted (gap()), never rejected: freshness says whether a frame is current, the counter only
// whether it repeats. Every outcome is counted per message and per kind. No heap, no
// exceptions, O(messages) lookup.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "mic/bus/frame.hpp"
#include "mic_can_db.hpp"  // generated from mic.dbc

namespace mic::bus {

namespace detail {
constexpr std::array<std::uint16_t, 256> make_crc16_table() {
  std::array<std::uint16_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i << 8;
    for (int b = 0; b < 8; ++b) c = (c & 0x8000u) ? ((c << 1) ^ 0x1021u) : (c << 1);
    t[i] = static_cast<std::uint16_t>(c & 0xffffu);
  }
  return t;
}
inline constexpr std::array<std::uint16_t, 256> kCrc16Table = make_crc16_table();
}  // namespace detail

/// CRC-16/CCITT-FALSE, continued from `crc` (0xFFFF to start). Check: "123456789" -> 0x29B1.
constexpr std::uint16_t crc16_ccitt_false(const std::uint8_t* p, std::size_t n,
                                          std::uint16_t crc = 0xffffu) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    crc = static_cast<std::uint16_t>((crc << 8) ^ detail::kCrc16Table[((crc >> 8) ^ p[i]) & 0xffu]);
  }
  return crc;
}

/// The profile 5 CRC of a frame of `len` bytes with data ID `data_id`.
constexpr std::uint16_t e2e_crc(const std::uint8_t* data, std::size_t len,
                                std::uint16_t data_id) noexcept {
  std::uint16_t crc = crc16_ccitt_false(data + 2, len - 2);
  const std::uint8_t id_bytes[2] = {static_cast<std::uint8_t>(data_id & 0xffu),
                                    static_cast<std::uint8_t>(data_id >> 8)};
  return crc16_ccitt_false(id_bytes, 2, crc);
}

enum class E2EResult : std::uint8_t {
  kOk = 0,
  kUnknownId,    ///< ID not in mic.dbc
  kWrongLength,  ///< length differs from the DBC
  kBadCrc,
  kRepeated,     ///< same counter as the last accepted frame
  kStale,        ///< freshness value not the one the receiver's rule expects (a replay, or late)
  kNotReceiver,  ///< a message this node does not receive (sent under its own ID)
  kCount
};
inline constexpr std::size_t kE2EResultCount = static_cast<std::size_t>(E2EResult::kCount);

inline const char* to_string(E2EResult r) noexcept {
  switch (r) {
    case E2EResult::kOk: return "ok";
    case E2EResult::kUnknownId: return "unknown id";
    case E2EResult::kWrongLength: return "wrong length";
    case E2EResult::kBadCrc: return "bad crc";
    case E2EResult::kRepeated: return "repeated counter";
    case E2EResult::kStale: return "stale";
    case E2EResult::kNotReceiver: return "not addressed to this node";
    case E2EResult::kCount: break;
  }
  return "?";
}

/// Sender side: one alive counter per message of the DBC.
class E2EProtector {
 public:
  /// Set up `f` as a frame of DBC message `id` (length, FD+BRS flags, zeroed payload)
  /// ready for the cantools pack function. False if `id` is not in the DBC.
  static bool prepare(Frame& f, std::uint32_t id) noexcept {
    const int i = can::db::message_index(id);
    if (i < 0) return false;
    f.id = id;
    f.len = can::db::kMessages[static_cast<std::size_t>(i)].length;
    f.flags = kFlagFd | kFlagBrs;
    f.data.fill(0);
    f.rx_time_ns = 0;
    return true;
  }

  /// Write the next alive counter (and, for a Freshness message, the next freshness value) and
  /// the CRC into a packed frame. False (frame untouched) if the ID is unknown or the length is
  /// not the DBC length.
  bool protect(Frame& f) noexcept {
    const int i = can::db::message_index(f.id);
    if (i < 0) return false;
    const auto k = static_cast<std::size_t>(i);
    const auto& m = can::db::kMessages[k];
    if (f.len != m.length) return false;
    f.data[2] = counters_[k]++;
    if (m.fresh_counter) {
      const std::uint32_t v = freshness_[k]++;
      for (int b = 0; b < 4; ++b) f.data[m.fresh_offset + static_cast<std::size_t>(b)] = static_cast<std::uint8_t>(v >> (8 * b));
    }
    const std::uint16_t crc = e2e_crc(f.data.data(), f.len, m.data_id);
    f.data[0] = static_cast<std::uint8_t>(crc & 0xffu);
    f.data[1] = static_cast<std::uint8_t>(crc >> 8);
    return true;
  }

  /// Next counter `protect()` will write for message index `i` (for tests / restarts).
  std::uint8_t next_counter(std::size_t i) const noexcept { return counters_[i]; }
  void set_next_counter(std::size_t i, std::uint8_t c) noexcept { counters_[i] = c; }
  /// Next Freshness `protect()` will write for message index `i` (Freshness messages only).
  void set_next_freshness(std::size_t i, std::uint32_t v) noexcept { freshness_[i] = v; }

 private:
  std::array<std::uint8_t, can::db::kMessageCount> counters_{};
  std::array<std::uint32_t, can::db::kMessageCount> freshness_{};
};

/// The 32-bit freshness value (Cycle or Freshness) of a frame of DBC message index `i`.
inline std::uint32_t freshness_value(const Frame& f, std::size_t i) noexcept {
  const std::size_t o = can::db::kMessages[i].fresh_offset;
  return static_cast<std::uint32_t>(f.data[o]) | (static_cast<std::uint32_t>(f.data[o + 1]) << 8) |
         (static_cast<std::uint32_t>(f.data[o + 2]) << 16) | (static_cast<std::uint32_t>(f.data[o + 3]) << 24);
}

/// `value` is later than `last` on the 32-bit freshness circle (less than 2^31 ahead).
constexpr bool later_than(std::uint32_t value, std::uint32_t last) noexcept {
  return static_cast<std::int32_t>(value - last) > 0;
}

/// What a node's freshness rule is asked about one frame (all of it already passed checks 1-4).
struct FreshnessQuery {
  std::size_t index;   ///< kMessages index
  std::uint32_t value; ///< the frame's freshness value
  bool has_last;       ///< a frame of this message was accepted since the start or the last resync
  std::uint32_t last;  ///< the freshness value of that frame
  /// The default rule: later than the last accepted value (modulo 2^32, less than 2^31 ahead),
  /// or any value as the first of a sequence.
  bool later() const noexcept { return !has_last || later_than(value, last); }
};

/// Per-message receive statistics.
struct E2EMessageStats {
  std::array<std::uint64_t, kE2EResultCount> by_result{};  ///< index = E2EResult
  std::uint64_t gap = 0;  ///< frames of the sender missing before accepted ones (counter gaps)
  std::uint64_t accepted() const noexcept { return by_result[0]; }
  std::uint64_t rejected() const noexcept {
    std::uint64_t s = 0;
    for (std::size_t k = 1; k < kE2EResultCount; ++k) s += by_result[k];
    return s;
  }
};

/// Receiver side: checks and counts every frame (the order in the header comment).
class E2EMonitor {
 public:
  /// An observer (tools, tests): every message of the DBC is addressed to it.
  E2EMonitor() = default;
  /// A node: the messages it sends itself are not addressed to it (kNotReceiver).
  explicit E2EMonitor(can::db::Node self) noexcept : self_(self), observer_(false) {}

  /// Check one received frame with the default freshness rule (FreshnessQuery::later).
  E2EResult check(const Frame& f, int* index = nullptr) noexcept {
    return check(f, [](const FreshnessQuery& q) { return q.later(); }, index);
  }

  /// Check one received frame; `fresh(const FreshnessQuery&) -> bool` is the node's freshness
  /// rule, asked only for frames that passed checks 1-4. On kOk the frame's counter and
  /// freshness value are the message's last accepted ones; on any other result nothing changes
  /// but the counts. `*index` (if given) is the frame's kMessages index (-1: unknown ID).
  template <class Fresh>
  E2EResult check(const Frame& f, Fresh&& fresh, int* index = nullptr) noexcept {
    const int i = can::db::message_index(f.extended() ? 0xffffffffu : f.id);
    if (index != nullptr) *index = i;
    if (i < 0) return count_unknown();
    const auto k = static_cast<std::size_t>(i);
    const auto& m = can::db::kMessages[k];
    E2EResult r = E2EResult::kOk;
    State& s = state_[k];
    std::uint8_t delta = 0;
    if (!observer_ && m.sender == self_) {
      r = E2EResult::kNotReceiver;
    } else if (f.len != m.length || !f.fd()) {
      r = E2EResult::kWrongLength;
    } else if (static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8)) != e2e_crc(f.data.data(), f.len, m.data_id)) {
      r = E2EResult::kBadCrc;
    } else {
      const FreshnessQuery q{k, freshness_value(f, k), s.synced, s.fresh};
      delta = static_cast<std::uint8_t>(f.data[2] - s.last);
      if (!fresh(static_cast<const FreshnessQuery&>(q))) {
        r = E2EResult::kStale;
      } else if (s.synced && delta == 0) {
        r = E2EResult::kRepeated;
      } else {
        if (s.synced) {
          stats_[k].gap += static_cast<std::uint64_t>(delta - 1u);
          gap_ += static_cast<std::uint64_t>(delta - 1u);
        }
        s.synced = true;
        s.last = f.data[2];
        s.fresh = q.value;
      }
    }
    ++stats_[k].by_result[static_cast<std::size_t>(r)];
    ++totals_[static_cast<std::size_t>(r)];
    return r;
  }

  /// Forget the history of message index `i`: its next frame starts a new sequence (a sender
  /// restart is known).
  void resync(std::size_t i) noexcept { state_[i] = State{}; }
  void resync_all() noexcept { state_.fill(State{}); }
  /// Every message a node sends: `sender`'s next frames start new sequences.
  void resync_sender(can::db::Node sender) noexcept {
    for (std::size_t i = 0; i < can::db::kMessageCount; ++i) {
      if (can::db::kMessages[i].sender == sender) resync(i);
    }
  }

  const E2EMessageStats& stats(std::size_t i) const noexcept { return stats_[i]; }
  /// Totals over all messages, index = E2EResult (unknown IDs only here).
  std::uint64_t total(E2EResult r) const noexcept { return totals_[static_cast<std::size_t>(r)]; }
  std::uint64_t total_rejected() const noexcept {
    std::uint64_t s = 0;
    for (std::size_t k = 1; k < kE2EResultCount; ++k) s += totals_[k];
    return s;
  }
  /// Frames missing before accepted ones, over all messages (counter gaps; not rejections).
  std::uint64_t total_gap() const noexcept { return gap_; }

 private:
  struct State {
    bool synced = false;
    std::uint8_t last = 0;
    std::uint32_t fresh = 0;
  };
  E2EResult count_unknown() noexcept {
    ++totals_[static_cast<std::size_t>(E2EResult::kUnknownId)];
    return E2EResult::kUnknownId;
  }
  can::db::Node self_ = can::db::Node::kController;
  bool observer_ = true;
  std::array<State, can::db::kMessageCount> state_{};
  std::array<E2EMessageStats, can::db::kMessageCount> stats_{};
  std::array<std::uint64_t, kE2EResultCount> totals_{};
  std::uint64_t gap_ = 0;
};

}  // namespace mic::bus

// mic::bus::FaultDriver: bus fault injection behind the Driver seam, for `make faults`.
//
// Wraps any Driver (udp or SocketCAN, so it works on the netns udp bus and on vcan0 alike) and
// applies, on RECEPTION, per-ID rules to the frames this node gets; send() is passed through.
// Every node of a run gets the same rules, so a rule on an ID hits exactly that ID's receivers
// (SENSOR_* the controller, SYNC / CMD_ACTUATORS the plant). Seeded (PCG32): a lockstep run
// under faults is reproducible. Fixed-size state, no heap and no exceptions after start-up.
//
// Spec (the part after "+faults=" of a bus spec, see factory.hpp), comma-separated rules:
//   ID:drop:P        drop each frame of ID with probability P
//   ID:burst:N@K     drop N consecutive frames of ID, from its K-th (0-based) on
//   ID:delay:P:N     with probability P, hold a frame back until N more frames have arrived
//                    (N = 1: swapped with the next one, a reorder)
//   ID:dup:P         with probability P, deliver a frame twice
//   ID:flip:P        with probability P, flip one random bit of the payload
//   seed=S           the generator's seed (default 1)
// ID is decimal or 0x-hex. Example: udp+faults=0x180:drop:0.01,0x181:drop:0.01,seed=7
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "mic/bus/driver.hpp"

namespace mic::bus {

enum class FaultKind : std::uint8_t { kDrop, kBurst, kDelay, kDuplicate, kFlip };

struct FaultRule {
  std::uint32_t id = 0;
  FaultKind kind = FaultKind::kDrop;
  double p = 0.0;           ///< probability (drop, delay, dup, flip)
  std::uint32_t n = 0;      ///< burst length / delay in frames
  std::uint64_t at = 0;     ///< burst start, the ID's frame index
};

/// What was injected, per kind (printed by the nodes at exit).
struct FaultStats {
  std::uint64_t seen = 0;         ///< frames received from the inner driver
  std::uint64_t dropped = 0;      ///< drop rules
  std::uint64_t burst_dropped = 0;
  std::uint64_t delayed = 0;
  std::uint64_t duplicated = 0;
  std::uint64_t flipped = 0;
};

inline constexpr int kMaxFaultRules = 16;
inline constexpr int kMaxDelayedFrames = 16;

/// Parses a fault spec into `rules` and `seed`; "" on success, else one line naming the rule.
std::string parse_fault_spec(std::string_view spec, std::array<FaultRule, kMaxFaultRules>& rules, int& n_rules,
                             std::uint64_t& seed);

class FaultDriver final : public Driver {
 public:
  FaultDriver(std::unique_ptr<Driver> inner, const std::array<FaultRule, kMaxFaultRules>& rules, int n_rules,
              std::uint64_t seed);
  ~FaultDriver() override;   // prints "mic_bus_faults: {json}" to stderr (what was injected)

  Status send(const Frame& frame) noexcept override { return inner_->send(frame); }
  Status receive(Frame& out, std::int64_t deadline_ns) noexcept override;
  const DriverStats& stats() const noexcept override { return inner_->stats(); }
  const char* name() const noexcept override { return inner_->name(); }
  int rx_fd() const noexcept override { return inner_->rx_fd(); }
  const FaultStats& fault_stats() const noexcept { return fs_; }

 private:
  struct Delayed {
    Frame frame;
    std::uint32_t left = 0;   ///< frames still to arrive before this one is delivered
    bool used = false;
  };
  double uniform() noexcept;            // [0, 1)
  std::uint32_t next_u32() noexcept;    // PCG32
  /// Counts one arrival against every held-back frame; true (and the frame in out) when one is due.
  bool take_due(Frame& out) noexcept;

  std::unique_ptr<Driver> inner_;
  std::array<FaultRule, kMaxFaultRules> rules_{};
  std::array<std::uint64_t, kMaxFaultRules> count_{};   // frames of each rule's ID so far
  int n_rules_ = 0;
  std::uint64_t state_ = 0, inc_ = 0;
  std::array<Delayed, kMaxDelayedFrames> delayed_{};
  Frame pending_{};           // a frame to return on the next call (duplicate, or one displaced by a due frame)
  bool has_pending_ = false;
  FaultStats fs_{};
};

}  // namespace mic::bus

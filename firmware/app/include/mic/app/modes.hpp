// Mode mapping of the controller application: the core's Mode/Reason to the
// bus NodeState (mic.dbc VAL_ table: SYNC Mode, HB_CONTROLLER State) and to
// the telemetry constants (lcm_types/controller_status_t.lcm MODE_*, REASON_*).
// NodeState's numbers come from the DBC (the generated *_CHOICE constants);
// the LCM MODE_* constants are the same numbers (checked below at compile time).
#pragma once

#include <cstdint>

#include "mic/can/node_state.hpp"  // NodeState: the DBC value table (generated MIC_*_CHOICE)
#include "mic/controller.hpp"
#include "mic_lcm/controller_status_t.hpp"

namespace mic::app {

using mic::can::NodeState;
using mic::can::to_string;

// One numbering for the bus and the telemetry.
using LcmStatus_ = mic_lcm::controller_status_t;
static_assert(LcmStatus_::MODE_INIT == static_cast<int>(NodeState::kInit), "LCM MODE_INIT != DBC NodeState INIT");
static_assert(LcmStatus_::MODE_RUN == static_cast<int>(NodeState::kRun), "LCM MODE_RUN != DBC NodeState RUN");
static_assert(LcmStatus_::MODE_HOLD == static_cast<int>(NodeState::kHold), "LCM MODE_HOLD != DBC NodeState HOLD");
static_assert(LcmStatus_::MODE_SAFE == static_cast<int>(NodeState::kSafe), "LCM MODE_SAFE != DBC NodeState SAFE");
static_assert(LcmStatus_::MODE_FAULT == static_cast<int>(NodeState::kFault), "LCM MODE_FAULT != DBC NodeState FAULT");
static_assert(LcmStatus_::MODE_STOPPED == static_cast<int>(NodeState::kStopped),
              "LCM MODE_STOPPED != DBC NodeState STOPPED");

constexpr NodeState to_node_state(Mode m) noexcept {
  switch (m) {
    case Mode::kInit: return NodeState::kInit;
    case Mode::kRun: return NodeState::kRun;
    case Mode::kHold: return NodeState::kHold;
    case Mode::kSafe: return NodeState::kSafe;
  }
  return NodeState::kFault;
}

inline std::int8_t to_lcm_mode(Mode m) noexcept {
  using S = mic_lcm::controller_status_t;
  switch (m) {
    case Mode::kInit: return S::MODE_INIT;
    case Mode::kRun: return S::MODE_RUN;
    case Mode::kHold: return S::MODE_HOLD;
    case Mode::kSafe: return S::MODE_SAFE;
  }
  return S::MODE_SAFE;
}

/// Why a cycle's sensor set was incomplete (what the application saw on the bus).
enum class LossCause : std::uint8_t { kNone, kMissing, kStale, kE2e, kPeerLost };

/// The LCM REASON_* of a transition the core reported (out.reason != kNone).
/// `cause`: what made this cycle's set incomplete (for the loss transitions);
/// `recovering`: the application reset the controller out of a sensor-loss
/// safe state, so the init -> run transition is a recovery.
inline std::int8_t to_lcm_reason(Reason r, LossCause cause, bool recovering) noexcept {
  using S = mic_lcm::controller_status_t;
  switch (r) {
    case Reason::kNone: return S::REASON_NONE;
    case Reason::kNotConfigured:
    case Reason::kConfigured:
    case Reason::kReset: return S::REASON_STARTUP;
    case Reason::kSensorsValid: return recovering ? S::REASON_RECOVERED : S::REASON_NONE;
    case Reason::kSensorsRecovered: return S::REASON_RECOVERED;
    case Reason::kSensorMissing:
    case Reason::kSensorLossPersistent:
      switch (cause) {
        case LossCause::kStale: return S::REASON_SENSOR_STALE;
        case LossCause::kE2e: return S::REASON_E2E;
        case LossCause::kPeerLost: return S::REASON_PEER_LOST;
        case LossCause::kNone:
        case LossCause::kMissing: return S::REASON_SENSOR_MISSING;
      }
      return S::REASON_SENSOR_MISSING;
    case Reason::kNonFinite:
    case Reason::kBadPeriod: return S::REASON_NON_FINITE;  // no closer constant; period is checked at start-up
    case Reason::kExternalRequest: return S::REASON_OPERATOR;
    case Reason::kLossOfControl: return S::REASON_LOSS_OF_CONTROL;
    case Reason::kHoldsTooFrequent: return S::REASON_HOLDS_TOO_FREQUENT;
  }
  return S::REASON_NONE;
}

}  // namespace mic::app

// mic::bus::Driver: the seam between the firmware and a CAN transport.
//
// Two implementations: SocketCanDriver (raw CAN FD socket, any interface) and
// UdpMulticastDriver (python-can's udp_multicast wire format). Pick one with
// open_driver() (factory.hpp). Both are opened at start-up (may allocate);
// after that send() and receive() allocate nothing and throw nothing.
//
// Semantics shared by both drivers (the SocketCAN defaults):
// - a driver never receives the frames it sent itself; other drivers on the
//   same host and bus do;
// - receive() returns the next valid frame, or kTimeout once the absolute
//   deadline (CLOCK_MONOTONIC ns, see monotonic_ns()) has passed; a deadline
//   in the past polls once without blocking (use kPoll);
// - anything undecodable on the wire (a garbage datagram, a truncated read) is
//   counted in stats().rx_malformed and skipped, never returned, never fatal.
#pragma once

#include <cstdint>

#include "mic/bus/frame.hpp"

namespace mic::bus {

enum class Status : std::uint8_t {
  kOk = 0,
  kTimeout,       ///< receive(): nothing arrived before the deadline
  kInvalidFrame,  ///< send(): the frame fails is_valid() (ID range, FD length)
  kError,         ///< the OS call failed (errno-level); counted in stats()
};

inline const char* to_string(Status s) noexcept {
  switch (s) {
    case Status::kOk: return "ok";
    case Status::kTimeout: return "timeout";
    case Status::kInvalidFrame: return "invalid frame";
    case Status::kError: return "error";
  }
  return "?";
}

/// Monotonic counters of one driver since it was opened.
struct DriverStats {
  std::uint64_t tx_frames = 0;       ///< frames handed to the OS
  std::uint64_t tx_errors = 0;       ///< send() calls that failed (kError, kInvalidFrame)
  std::uint64_t rx_frames = 0;       ///< frames returned by receive()
  std::uint64_t rx_malformed = 0;    ///< wire units that did not decode (bad msgpack, bad size)
  std::uint64_t rx_own = 0;          ///< own transmissions seen on the wire and dropped
  std::uint64_t rx_unsupported = 0;  ///< remote / error frames, dropped
  std::uint64_t rx_errors = 0;       ///< failed OS receive calls
  std::uint64_t rx_auth_failed = 0;  ///< secured frames with a wrong MAC or length (SecOcDriver), dropped
};

/// Absolute deadline meaning "do not wait".
inline constexpr std::int64_t kPoll = 0;

class Driver {
 public:
  virtual ~Driver() = default;
  Driver() = default;
  Driver(const Driver&) = delete;
  Driver& operator=(const Driver&) = delete;

  /// Queue one frame for transmission; never blocks.
  virtual Status send(const Frame& frame) noexcept = 0;
  /// Next frame into `out`, waiting until `deadline_ns` (CLOCK_MONOTONIC) at most.
  virtual Status receive(Frame& out, std::int64_t deadline_ns) noexcept = 0;
  virtual const DriverStats& stats() const noexcept = 0;
  /// Human-readable endpoint, e.g. "socketcan:vcan0" or "udp:239.74.163.2:43113".
  virtual const char* name() const noexcept = 0;
  /// The file descriptor to poll for reception (for event loops).
  virtual int rx_fd() const noexcept = 0;
};

}  // namespace mic::bus

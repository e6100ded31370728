// open_driver(): the one place a transport is chosen, from a flag string.
//   "vcan0", "can0", any interface name -> SocketCanDriver on that interface
//   "udp"                              -> UdpMulticastDriver, 239.74.163.2:43113, TTL 0
//   "udp:GROUP" / "udp:GROUP:PORT"     -> UdpMulticastDriver on that group/port
//   "" or "auto"                       -> "vcan0" if that interface exists, else "udp"
//   any of these + "+faults=RULES"     -> that driver inside a FaultDriver (fault_driver.hpp):
//                                         per-ID loss, bursts, delay, duplicates, bit flips
//   any of these + "+secoc=KEYFILE"    -> inside a SecOcDriver (secoc.hpp): SYNC and CMD_ACTUATORS
//                                         signed on send, verified on receive (AES-128-CMAC)
//   both may be given, in any order; the faults act first on reception, SecOC verifies after
// Start-up only (allocates the driver). Returns nullptr and a message in
// `error` (naming the spec and the OS error) when it cannot open.
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "mic/bus/driver.hpp"

namespace mic::bus {

inline constexpr const char* kBusSpecHelp =
    "bus: vcan0 | can0 | <ifname> (SocketCAN) | udp[:GROUP[:PORT]] (python-can udp_multicast) "
    "| auto (vcan0 if present, else udp)";

/// The spec "auto" resolves to on this host: "vcan0" or "udp".
std::string resolve_bus_spec(std::string_view spec);

std::unique_ptr<Driver> open_driver(std::string_view spec, std::string& error);

}  // namespace mic::bus

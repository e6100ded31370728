// The transport a node reports in its node_health_t (lcm_types/node_health_t.lcm): from the --bus
// spec both nodes take (firmware/bus factory.hpp): "udp..." is python-can's udp_multicast, any
// other spec a SocketCAN interface. The one rule, for mic_controller and mic_plant.
#pragma once

#include <cstdint>
#include <string>

#include "mic_lcm/node_health_t.hpp"

namespace mic::telemetry {

inline std::int8_t transport_of(const std::string& bus_spec) {
  return bus_spec.rfind("udp", 0) == 0 ? mic_lcm::node_health_t::TRANSPORT_UDP_MULTICAST
                                       : mic_lcm::node_health_t::TRANSPORT_SOCKETCAN;
}

}  // namespace mic::telemetry

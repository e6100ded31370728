#include "mic/bus/factory.hpp"

#include <net/if.h>

#include <charconv>
#include <cstdint>
#include <string>

#include "mic/bus/fault_driver.hpp"
#include "mic/bus/socketcan_driver.hpp"
#include "mic/bus/udp_multicast_driver.hpp"

namespace mic::bus {

std::string resolve_bus_spec(std::string_view spec) {
  if (spec.empty() || spec == "auto") return if_nametoindex("vcan0") != 0 ? "vcan0" : "udp";
  return std::string(spec);
}

namespace {
std::unique_ptr<Driver> open_plain(std::string_view requested, std::string& error);
}  // namespace

std::unique_ptr<Driver> open_driver(std::string_view requested, std::string& error) {
  const auto plus = requested.find("+faults=");
  if (plus == std::string_view::npos) return open_plain(requested, error);
  std::array<FaultRule, kMaxFaultRules> rules{};
  int n = 0;
  std::uint64_t seed = 1;
  if (std::string e = parse_fault_spec(requested.substr(plus + 8), rules, n, seed); !e.empty()) {
    error = "bus '" + std::string(requested) + "': " + e;
    return nullptr;
  }
  auto inner = open_plain(requested.substr(0, plus), error);
  if (!inner) return nullptr;
  return std::make_unique<FaultDriver>(std::move(inner), rules, n, seed);
}

namespace {

std::unique_ptr<Driver> open_plain(std::string_view requested, std::string& error) {
  const std::string spec = resolve_bus_spec(requested);
  char msg[256] = {0};
  if (spec == "udp" || spec.rfind("udp:", 0) == 0) {
    std::string group = "239.74.163.2";
    UdpMulticastConfig cfg;
    if (spec.size() > 4) {
      const std::string rest = spec.substr(4);
      const auto colon = rest.find(':');
      group = rest.substr(0, colon);
      if (colon != std::string::npos) {
        unsigned port = 0;
        const std::string p = rest.substr(colon + 1);
        const auto [ptr, ec] = std::from_chars(p.data(), p.data() + p.size(), port);
        if (ec != std::errc() || ptr != p.data() + p.size() || port == 0 || port > 65535) {
          error = "bus '" + spec + "': bad port '" + p + "'";
          return nullptr;
        }
        cfg.port = static_cast<std::uint16_t>(port);
      }
    }
    cfg.group = group.c_str();
    auto d = std::make_unique<UdpMulticastDriver>();
    if (!d->open(cfg, msg, sizeof msg)) {
      error = "bus '" + spec + "': " + msg;
      return nullptr;
    }
    return d;
  }
  auto d = std::make_unique<SocketCanDriver>();
  if (!d->open(spec.c_str(), msg, sizeof msg)) {
    error = "bus '" + spec + "': " + msg;
    return nullptr;
  }
  return d;
}

}  // namespace

}  // namespace mic::bus

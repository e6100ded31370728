#include "mic/bus/factory.hpp"

#include <net/if.h>

#include <charconv>
#include <cstdint>
#include <string>

#include "mic/bus/fault_driver.hpp"
#include "mic/bus/secoc.hpp"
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
  // BASE[+faults=RULES][+secoc=KEYFILE], in any order: faults act on what the wire delivers,
  // SecOC then verifies it (a flipped bit of a secured frame is an authentication failure)
  std::string_view base = requested, faults, key;
  bool has_faults = false, has_key = false;
  for (std::size_t p = requested.find('+'); p != std::string_view::npos;) {
    const std::size_t next = requested.find('+', p + 1);
    const std::string_view part = requested.substr(p + 1, next == std::string_view::npos ? next : next - p - 1);
    if (base.size() == requested.size()) base = requested.substr(0, p);
    if (part.rfind("faults=", 0) == 0) {
      faults = part.substr(7);
      has_faults = true;
    } else if (part.rfind("secoc=", 0) == 0) {
      key = part.substr(6);
      has_key = true;
    } else {
      error = "bus '" + std::string(requested) + "': unknown option '+" + std::string(part) +
              "' (expected +faults=RULES or +secoc=KEYFILE)";
      return nullptr;
    }
    p = next;
  }
  std::unique_ptr<SecOc> secoc;
  if (has_key) {
    if (key.empty()) {
      error = "bus '" + std::string(requested) + "': +secoc= needs a key file";
      return nullptr;
    }
    secoc = std::make_unique<SecOc>();
    if (std::string e = secoc->load_key_file(std::string(key)); !e.empty()) {
      error = e;
      return nullptr;
    }
  }
  std::array<FaultRule, kMaxFaultRules> rules{};
  int n = 0;
  std::uint64_t seed = 1;
  if (has_faults) {
    if (std::string e = parse_fault_spec(faults, rules, n, seed); !e.empty()) {
      error = "bus '" + std::string(requested) + "': " + e;
      return nullptr;
    }
  }
  auto drv = open_plain(base, error);
  if (!drv) return nullptr;
  if (has_faults) drv = std::make_unique<FaultDriver>(std::move(drv), rules, n, seed);
  if (secoc) drv = std::make_unique<SecOcDriver>(std::move(drv), std::move(secoc));
  return drv;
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

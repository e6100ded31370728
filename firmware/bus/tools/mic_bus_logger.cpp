// mic_bus_logger: every frame on the bus, in candump's -l log format, from a native process.
//
//   mic_bus_logger --bus udp|vcan0|IF -o bus.log [--channel NAME]
//
// One line per frame: `(SECONDS.USEC) CHANNEL ID#DATA` (classic) or `(..) CHANNEL ID##F DATA` (CAN
// FD, F = flags nibble: 1 BRS, 2 ESI), wall time at reception (CLOCK_REALTIME at start plus
// CLOCK_MONOTONIC since, so a clock step cannot reorder the log): what `candump -l` writes and
// `cantools decode`, `canplayer` and python-can's log reader read. CHANNEL: the bus's own name
// (`udp` for the udp_multicast transport, the interface name for SocketCAN) unless --channel.
// Writes through a 1 MB stdio buffer; SIGINT/SIGTERM stop it after the frames still queued in the
// socket (flushing). Exit 0; 2 on a bad
// flag or a bus that cannot be opened. On exit one line on stderr: frames logged and the driver's
// counters of what it could not decode (malformed, unsupported): counted, never logged.
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <memory>
#include <string>
#include <vector>

#include "mic/bus/factory.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_signal(int) { g_stop = 1; }
}  // namespace

int main(int argc, char** argv) {
  std::string bus_spec = "auto", out, channel;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--bus" || a == "-o" || a == "--output" || a == "--channel") && i + 1 < argc) {
      (a == "--bus" ? bus_spec : a == "--channel" ? channel : out) = argv[++i];
    } else {
      std::fprintf(stderr, "mic_bus_logger: unknown or incomplete argument '%s'\n"
                           "usage: mic_bus_logger --bus SPEC -o FILE [--channel NAME]\n", a.c_str());
      return 2;
    }
  }
  if (out.empty()) {
    std::fprintf(stderr, "mic_bus_logger: -o FILE is required\n");
    return 2;
  }
  std::string err;
  const std::string spec = mic::bus::resolve_bus_spec(bus_spec);
  std::unique_ptr<mic::bus::Driver> bus = mic::bus::open_driver(bus_spec, err);
  if (!bus) {
    std::fprintf(stderr, "mic_bus_logger: bus: %s\n", err.c_str());
    return 2;
  }
  if (channel.empty()) channel = spec.rfind("udp", 0) == 0 ? "udp" : spec;
  std::FILE* f = std::fopen(out.c_str(), "w");
  if (f == nullptr) {
    std::fprintf(stderr, "mic_bus_logger: %s: %s\n", out.c_str(), std::strerror(errno));
    return 2;
  }
  std::vector<char> buf(1 << 20);
  std::setvbuf(f, buf.data(), _IOFBF, buf.size());
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::fprintf(stderr, "mic_bus_logger: listening: %s -> %s\n", bus->name(), out.c_str());
  timespec rt{};
  clock_gettime(CLOCK_REALTIME, &rt);
  const std::int64_t mono0_ns = mic::bus::monotonic_ns();
  const std::int64_t real0_ns = static_cast<std::int64_t>(rt.tv_sec) * 1000000000LL + rt.tv_nsec;
  static const char* hex = "0123456789ABCDEF";
  std::uint64_t frames = 0;
  mic::bus::Frame fr;
  char line[256];
  // On SIGINT/SIGTERM: what is still queued in the socket is logged first (the stack stops the
  // loggers after the nodes: their last frames may not have been read yet).
  for (bool draining = false;;) {
    if (g_stop) draining = true;
    const std::int64_t deadline = draining ? mic::bus::kPoll : mic::bus::monotonic_ns() + 50'000'000;
    if (bus->receive(fr, deadline) != mic::bus::Status::kOk) {
      if (draining) break;
      continue;
    }
    // wall time of reception on the monotonic clock's steps (a stepped CLOCK_REALTIME, seen on
    // this VM, would put an answer before its SYNC): realtime at start + monotonic since start
    const std::int64_t t_ns = real0_ns + (mic::bus::monotonic_ns() - mono0_ns);
    int n = std::snprintf(line, sizeof line, "(%lld.%06lld) %s %0*X#", static_cast<long long>(t_ns / 1000000000LL),
                          static_cast<long long>((t_ns % 1000000000LL) / 1000), channel.c_str(),
                          fr.extended() ? 8 : 3, fr.id);
    if (fr.fd()) {
      line[n++] = '#';
      line[n++] = hex[(fr.brs() ? 1 : 0) | ((fr.flags & mic::bus::kFlagEsi) ? 2 : 0)];
    }
    for (std::uint8_t i = 0; i < fr.len && n < static_cast<int>(sizeof line) - 3; ++i) {
      line[n++] = hex[fr.data[i] >> 4];
      line[n++] = hex[fr.data[i] & 0xf];
    }
    line[n++] = '\n';
    std::fwrite(line, 1, static_cast<std::size_t>(n), f);
    ++frames;
  }
  std::fclose(f);
  const auto& s = bus->stats();
  std::fprintf(stderr, "mic_bus_logger: %llu frames, %llu malformed, %llu unsupported\n",
               static_cast<unsigned long long>(frames), static_cast<unsigned long long>(s.rx_malformed),
               static_cast<unsigned long long>(s.rx_unsupported));
  return 0;
}

// mic_bus_pingpong: round-trip latency of one CAN FD frame between two
// processes on the same transport (input for the timing issue).
//
//   mic_bus_pingpong [--bus SPEC] pong [--answers N] [--answer-len L]   # echo each SYNC N times
//   mic_bus_pingpong [--bus SPEC] ping [--count N] [--answers N]
// ping sends SYNC (E2E-protected), waits for the echo, and prints the round
// trip median / p99 / max in microseconds as JSON. The echo is a frame of an ID outside the DBC
// carrying the same bytes (so neither side reads its own frames). With --answers N the pong
// sends N echoes per SYNC (IDs one after the other, each --answer-len bytes: the SYNC's bytes,
// zero-padded) and ping waits for all N: the bus's own cost of the loop's SYNC -> sensor frames
// exchange (one frame in, two 64-byte frames out) with no work between them.
// While it runs, ping holds the PM QoS request cpu_dma_latency = 0 (mic/rt/cpu_latency.hpp), as
// both nodes do in real time: the baseline sees the same CPU idle states as the loop it is
// compared with (the request is system-wide; "cpu_dma_latency_0" in the JSON says if it held).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "mic/bus/codec.hpp"
#include "mic/bus/factory.hpp"
#include "mic/rt/cpu_latency.hpp"

using namespace mic::bus;
namespace db = mic::can::db;

int main(int argc, char** argv) {
  std::string bus = "auto", mode;
  long count = 10000;
  double timeout_s = 10.0;
  int answers = 1;
  std::size_t answer_len = 0;  // 0: the SYNC's own length
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--bus" && i + 1 < argc) bus = argv[++i];
    else if (a == "--count" && i + 1 < argc) count = std::atol(argv[++i]);
    else if (a == "--timeout-s" && i + 1 < argc) timeout_s = std::atof(argv[++i]);
    else if (a == "--answers" && i + 1 < argc) answers = std::atoi(argv[++i]);
    else if (a == "--answer-len" && i + 1 < argc) answer_len = static_cast<std::size_t>(std::atol(argv[++i]));
    else if (a == "ping" || a == "pong") mode = a;
    else { std::fprintf(stderr, "usage: mic_bus_pingpong [--bus SPEC] ping [--count N] [--answers N] | pong [--timeout-s T] [--answers N] [--answer-len L]\n"); return 1; }
  }
  if (answers < 1 || answers > 8) { std::fprintf(stderr, "mic_bus_pingpong: --answers must be 1..8 (got %d)\n", answers); return 1; }
  if (answer_len != 0 && (answer_len > 64 || !is_valid_fd_length(static_cast<std::uint8_t>(answer_len)))) {
    std::fprintf(stderr, "mic_bus_pingpong: --answer-len %zu is not a CAN FD length (0-8, 12, 16, 20, 24, 32, 48, 64)\n", answer_len);
    return 1;
  }
  if (mode.empty()) { std::fprintf(stderr, "mic_bus_pingpong: ping or pong?\n"); return 1; }
  std::string err;
  auto d = open_driver(bus, err);
  if (!d) { std::fprintf(stderr, "mic_bus_pingpong: %s\n", err.c_str()); return 2; }
  Frame f;
  if (mode == "pong") {
    // echo until no ping for timeout_s
    long echoed = 0;
    while (d->receive(f, monotonic_ns() + static_cast<std::int64_t>(timeout_s * 1e9)) == Status::kOk) {
      if (f.id != db::sync::kId) continue;
      Frame e = f;
      if (answer_len != 0) {
        for (std::size_t b = f.len; b < answer_len; ++b) e.data[b] = 0;
        e.len = static_cast<std::uint8_t>(std::max<std::size_t>(answer_len, f.len));
        if (e.len > 8) e.flags |= kFlagFd;
      }
      for (int i = 0; i < answers; ++i) {
        e.id = db::hb_plant::kId + 0x10 + static_cast<std::uint32_t>(i);  // IDs outside the DBC: bench frames
        d->send(e);
      }
      ++echoed;
    }
    std::printf("{\"echoed\": %ld}\n", echoed);
    return 0;
  }
  mic::rt::CpuLatencyRequest qos;
  qos.hold(0);
  E2EProtector prot;
  std::vector<double> rtt_us;  // start-up allocation
  rtt_us.reserve(static_cast<std::size_t>(count));
  long lost = 0;
  // let the pong side come up: ping until the first echo
  for (long k = 0; k < count + 1000 && rtt_us.size() < static_cast<std::size_t>(count); ++k) {
    mic_sync_t s{};
    s.cycle = static_cast<std::uint32_t>(k);
    pack_frame(f, db::sync::kId, s, mic_sync_pack, prot);
    const std::int64_t t0 = monotonic_ns();
    d->send(f);
    Frame r;
    bool got = false;
    int seen = 0;  // echoes of this SYNC (its bytes in front), one per answer ID
    while (d->receive(r, t0 + 100000000LL) == Status::kOk) {  // 100 ms
      if (r.id >= db::hb_plant::kId + 0x10 && r.id < db::hb_plant::kId + 0x10 + static_cast<std::uint32_t>(answers) &&
          r.len >= f.len && std::equal(f.data.begin(), f.data.begin() + f.len, r.data.begin()) && ++seen == answers) {
        got = true;
        break;
      }
    }
    if (got) rtt_us.push_back(static_cast<double>(r.rx_time_ns - t0) * 1e-3);
    else if (!rtt_us.empty()) ++lost;
  }
  if (rtt_us.empty()) { std::fprintf(stderr, "mic_bus_pingpong: no echo (is pong running?)\n"); return 3; }
  std::sort(rtt_us.begin(), rtt_us.end());
  const auto q = [&](double p) { return rtt_us[std::min(rtt_us.size() - 1, static_cast<std::size_t>(p * static_cast<double>(rtt_us.size())))]; };
  std::printf("{\"transport\": \"%s\", \"answers\": %d, \"round_trips\": %zu, \"lost\": %ld, \"rtt_us\": {\"median\": %.1f, \"p99\": %.1f, \"p999\": %.1f, \"max\": %.1f, \"min\": %.1f}, \"cpu_dma_latency_0\": %s}\n",
              d->name(), answers, rtt_us.size(), lost, q(0.5), q(0.99), q(0.999), rtt_us.back(), rtt_us.front(),
              qos.held() ? "true" : "false");
  return 0;
}

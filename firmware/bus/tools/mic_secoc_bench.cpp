// mic_secoc_bench: cost of SecOC per frame (secoc.hpp): sign and verify of a CMD_ACTUATORS
// frame (48 bytes, 38 bytes MACed), timed one call at a time with the steady clock.
//   mic_secoc_bench [N]               JSON {"frames", "sign_ns": {...}, "verify_ns": {...}}
//   mic_secoc_bench N --no-timing     N sign + verify pairs, no clock (callgrind instruction counts)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "mic/bus/secoc.hpp"
#include "mic_can_db.hpp"

int main(int argc, char** argv) {
  const long n = argc > 1 ? std::atol(argv[1]) : 100000;
  const bool timing = !(argc > 2 && std::strcmp(argv[2], "--no-timing") == 0);
  if (n < 1) {
    std::fprintf(stderr, "usage: mic_secoc_bench [N >= 1] [--no-timing]\n");
    return 2;
  }
  mic::bus::SecOc s;
  std::array<std::uint8_t, 16> key{};
  for (std::size_t i = 0; i < key.size(); ++i) key[i] = static_cast<std::uint8_t>(0x11 * i + 3);
  if (std::string e = s.set_key(key); !e.empty()) {
    std::fprintf(stderr, "mic_secoc_bench: %s\n", e.c_str());
    return 1;
  }
  mic::bus::Frame f;
  f.id = mic::can::db::cmd_actuators::kId;
  f.len = mic::can::db::cmd_actuators::kLength;
  f.flags = mic::bus::kFlagFd | mic::bus::kFlagBrs;
  std::vector<double> ts(timing ? static_cast<std::size_t>(n) : 0), tv(ts.size());
  bool ok = true;
  for (long k = 0; k < n; ++k) {
    f.data[4] = static_cast<std::uint8_t>(k);
    if (!timing) {
      ok = s.sign(f) && s.verify(f) && ok;
      continue;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const bool a = s.sign(f);
    const auto t1 = std::chrono::steady_clock::now();
    const bool b = s.verify(f);
    const auto t2 = std::chrono::steady_clock::now();
    ok = ok && a && b;
    ts[static_cast<std::size_t>(k)] = static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count());
    tv[static_cast<std::size_t>(k)] = static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(t2 - t1).count());
  }
  if (!ok) {
    std::fprintf(stderr, "mic_secoc_bench: a signed frame did not verify\n");
    return 1;
  }
  if (!timing) {
    std::printf("{\"frames\": %ld}\n", n);
    return 0;
  }
  auto stats = [](std::vector<double>& v, const char* name) {
    std::sort(v.begin(), v.end());
    const auto q = [&](double p) { return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))]; };
    std::printf("\"%s\": {\"median\": %.0f, \"p99\": %.0f, \"max\": %.0f}", name, q(0.5), q(0.99), v.back());
  };
  std::printf("{\"frames\": %ld, ", n);
  stats(ts, "sign_ns");
  std::printf(", ");
  stats(tv, "verify_ns");
  std::printf("}\n");
  return 0;
}

// mic_telemetry_bench: drives the Publisher like the control task would and
// prints the figures of the telemetry path as one JSON line:
//   push cost (ns per try_push of a CycleRecord, mean/p50/p99/max), records
//   accepted and dropped, messages published, achieved publish rate.
// Usage: mic_telemetry_bench [--url URL] [--cycles N] [--rate-hz R]
//   R = 0 pushes back to back (stress: shows the overflow accounting);
//   R > 0 pushes on an absolute-time schedule (clock_nanosleep TIMER_ABSTIME).
// Also pushes one node_health_t at the start and one at the end, so a log of
// a run holds every controller-side message type (tests/telemetry uses this).
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "publisher.h"
#include "sized.h"

namespace {
std::int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}
[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr, "mic_telemetry_bench: %s\nusage: mic_telemetry_bench [--url URL] "
                       "[--cycles N] [--rate-hz R]\n", why);
  std::exit(2);
}
}  // namespace

int main(int argc, char** argv) {
  mic::telemetry::PublisherConfig cfg;
  long cycles = 10'000;
  double rate_Hz = 1000.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) usage(("missing value after " + a).c_str());
    if (a == "--url") cfg.lcm_url = argv[++i];
    else if (a == "--cycles") cycles = std::strtol(argv[++i], nullptr, 10);
    else if (a == "--rate-hz") rate_Hz = std::strtod(argv[++i], nullptr);
    else usage(("unknown option " + a).c_str());
  }
  if (cycles <= 0 || rate_Hz < 0.0) usage("--cycles must be > 0 and --rate-hz >= 0");

  mic::telemetry::Publisher pub(cfg);
  mic::telemetry::CycleRecord r{};
  mic::telemetry::size_status(r.status, 8, 5, 2);   // the paper's robot
  if (!pub.start(r)) {
    std::fprintf(stderr, "mic_telemetry_bench: %s\n", pub.error());
    return 1;
  }
  std::vector<std::int64_t> cost_ns(static_cast<std::size_t>(cycles));
  mic_lcm::node_health_t health{};
  health.node = mic_lcm::node_health_t::NODE_CONTROLLER;
  health.peer_state = -1;
  health.peer_heartbeat_age_s = -1.0;
  health.bus_load_percent = -1.0;
  pub.try_push(health);

  const std::int64_t period_ns = rate_Hz > 0.0 ? static_cast<std::int64_t>(1e9 / rate_Hz) : 0;
  const std::int64_t t0 = now_ns();
  timespec wake{};
  clock_gettime(CLOCK_MONOTONIC, &wake);
  for (long c = 0; c < cycles; ++c) {
    if (period_ns > 0) {
      wake.tv_nsec += period_ns;
      while (wake.tv_nsec >= 1'000'000'000) { wake.tv_nsec -= 1'000'000'000; ++wake.tv_sec; }
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, nullptr);
    }
    const std::int64_t woke = now_ns();
    // the scheduled wake-up, as the controller stamps it (controller_status_t.utime): strictly
    // increasing at any rate, also when a stall makes the next wake-ups come at once
    const std::int64_t scheduled = period_ns > 0 ? static_cast<std::int64_t>(wake.tv_sec) * 1'000'000'000 + wake.tv_nsec
                                                 : woke;
    r.status.utime = (scheduled - t0) / 1000;
    r.status.cycle = c;
    r.status.sensor_plant_utime = r.status.utime;
    r.status.mode = mic_lcm::controller_status_t::MODE_RUN;
    r.status.object_error_m[0] = 1e-6 * static_cast<double>(c);
    r.timing.utime = r.status.utime;
    r.timing.cycle = c;
    r.timing.period_ns = static_cast<std::int32_t>(period_ns);
    r.timing.telemetry_overflows_total = static_cast<std::int64_t>(pub.overflows());
    const std::int64_t a = now_ns();
    pub.try_push(r);
    cost_ns[static_cast<std::size_t>(c)] = now_ns() - a;
  }
  const std::int64_t t_pushed = now_ns();
  health.utime = (t_pushed - t0) / 1000;
  pub.try_push(health);
  pub.stop();
  const double elapsed_s = static_cast<double>(now_ns() - t0) * 1e-9;

  std::vector<std::int64_t> sorted = cost_ns;
  std::sort(sorted.begin(), sorted.end());
  double mean = 0.0;
  for (std::int64_t v : cost_ns) mean += static_cast<double>(v);
  mean /= static_cast<double>(cycles);
  const auto pct = [&](double p) {
    return sorted[static_cast<std::size_t>(p * static_cast<double>(sorted.size() - 1))];
  };
  std::printf("{\"url\": \"%s\", \"cycles\": %ld, \"rate_Hz\": %.1f, \"push_ns_mean\": %.1f, "
              "\"push_ns_p50\": %lld, \"push_ns_p99\": %lld, \"push_ns_max\": %lld, "
              "\"overflows\": %llu, \"published\": %llu, \"publish_errors\": %llu, "
              "\"elapsed_s\": %.3f, \"publish_rate_msgs_per_s\": %.0f}\n",
              cfg.lcm_url.c_str(), cycles, rate_Hz, mean, static_cast<long long>(pct(0.5)),
              static_cast<long long>(pct(0.99)), static_cast<long long>(sorted.back()),
              static_cast<unsigned long long>(pub.overflows()),
              static_cast<unsigned long long>(pub.published()),
              static_cast<unsigned long long>(pub.publish_errors()), elapsed_s,
              static_cast<double>(pub.published()) / elapsed_s);
  return pub.publish_errors() == 0 ? 0 : 1;
}

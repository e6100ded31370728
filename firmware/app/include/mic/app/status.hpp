// The status line and the exit summary of mic_controller (contract: "Status
// line"). Formatting only; the status line is printed by a low-priority
// thread from a Seqlock snapshot, never by the control task; the summary is
// printed after the loop ended.
#pragma once

#include <cmath>
#include <cstdio>

#include "mic/app/cycle.hpp"

namespace mic::app {

/// `status t=12.345 cycle=12345 mode=run ex=+0.01234 ey=-0.00012 overruns=0 missed=0 e2e=0 late_p99_us=35`
/// (missed = cycles whose sensor set was incomplete at the deadline; e2e = frames
/// rejected by the E2E checks; then stale frames and the plant's state).
inline int format_status_line(const StatusSnapshot& s, double late_p99_us, char* buf, std::size_t n) {
  return std::snprintf(buf, n,
                       "status t=%.3f cycle=%llu mode=%s ex=%+.5f ey=%+.5f overruns=%llu missed=%llu e2e=%llu "
                       "late_p99_us=%.0f stale=%llu plant=%s\n",
                       s.t_s, static_cast<unsigned long long>(s.cycle),
                       to_string(static_cast<NodeState>(s.node_state)), s.ex_m, s.ey_m,
                       static_cast<unsigned long long>(s.overruns), static_cast<unsigned long long>(s.sensor_timeouts),
                       static_cast<unsigned long long>(s.e2e_rejected), late_p99_us,
                       static_cast<unsigned long long>(s.stale),
                       s.peer_lost ? "lost" : (s.peer_state < 0 ? "none" : to_string(static_cast<NodeState>(s.peer_state))));
}

struct SummaryExtra {
  const char* end_reason = "end";  ///< "end" (duration reached) or "signal"
  const char* bus = "";
  const char* mode = "";
  double period_s = 0.0;
  double wall_s = 0.0;             ///< loop wall time
  double controller_s = 0.0;       ///< controller time reached
  bool rt_active = false;          ///< SCHED_FIFO in force
  bool mlocked = false;
  bool idle_polling = false;       ///< cpu_dma_latency 0 held (mic/rt/cpu_latency.hpp)
  std::uint64_t telemetry_published = 0, telemetry_overflows = 0;
  const char* scalar = "double";    ///< the controller's scalar (double, float, fixed_q31_32)
  std::uint64_t fixed_saturations = 0;  ///< mic::Fixed operations clamped to the range (fixed only)
};

template <class S>
void print_summary(std::FILE* out, const ControlCycle<S>& c, const SummaryExtra& x, double final_t_s) {
  using mic::bus::E2EResult;
  const auto& n = c.counters();
  const auto u = [](std::uint64_t v) { return static_cast<unsigned long long>(v); };
  const double met = n.cycles == 0 ? 0.0 : static_cast<double>(n.cycles - n.sensor_timeouts) / static_cast<double>(n.cycles);
  const auto& o = c.output();
  const double ex = static_cast<double>(o.object_error_m[0]), ey = static_cast<double>(o.object_error_m[1]);
  std::fprintf(out,
               "summary {\"end\": \"%s\", \"mode\": \"%s\", \"bus\": \"%s\", \"period_s\": %.9g, \"cycles\": %llu, "
               "\"controller_time_s\": %.6f, \"wall_s\": %.3f, \"cycles_per_s\": %.1f, \"realtime_factor\": %.3f, "
               "\"sched_fifo\": %s, \"mlockall\": %s, \"cpu_dma_latency_0\": %s, "
               "\"overruns\": %llu, \"skipped_releases\": %llu, \"sensor_timeouts\": %llu, \"stale_frames\": %llu, "
               "\"deadline_share_met\": %.6f, "
               "\"e2e\": {\"ok\": %llu, \"bad_crc\": %llu, \"repeated\": %llu, \"stale\": %llu, \"wrong_length\": %llu, "
               "\"unknown_id\": %llu, \"not_receiver\": %llu, \"counter_gap\": %llu}, "
               "\"garbage\": {\"bad_envelope\": %llu, \"unsupported\": %llu, \"wrong_length\": %llu, \"unknown_id\": %llu, "
               "\"auth_failed\": %llu}, "
               "\"saturated_sensor_frames\": %llu, \"tx_errors\": %llu, \"rx_errors\": %llu, "
               "\"recoveries\": %llu, \"rejoins\": %llu, \"read_at_exit\": %llu, \"joined_running_plant\": %s, \"trajectory_anchors\": %u, \"heartbeats_sent\": %llu, \"plant_heartbeats\": %llu, \"plant_lost\": %s, "
               "\"final_mode\": \"%s\", \"final_reason\": \"%s\", \"final_error_m\": [%.6g, %.6g], \"final_error_norm_m\": %.6g, "
               "\"lateness_us\": {\"p50\": %.0f, \"p99\": %.0f, \"max\": %.1f}, "
               "\"execution_us\": {\"p50\": %.0f, \"p99\": %.0f, \"max\": %.1f}, "
               "\"sync_to_last_sensor_us\": {\"p50\": %.0f, \"p99\": %.0f, \"max\": %.1f}, "
               "\"telemetry\": {\"published\": %llu, \"overflows\": %llu}, \"scalar\": \"%s\", \"fixed_saturations\": %llu, \"law\": \"%s\"}\n",
               x.end_reason, x.mode, x.bus, x.period_s, u(n.cycles), x.controller_s, x.wall_s,
               x.wall_s > 0 ? static_cast<double>(n.cycles) / x.wall_s : 0.0,
               x.wall_s > 0 ? x.controller_s / x.wall_s : 0.0, x.rt_active ? "true" : "false",
               x.mlocked ? "true" : "false", x.idle_polling ? "true" : "false", u(n.overruns), u(n.skipped_releases), u(n.sensor_timeouts),
               u(c.e2e().total(E2EResult::kStale)), met, u(c.e2e().total(E2EResult::kOk)), u(c.e2e().total(E2EResult::kBadCrc)),
               u(c.e2e().total(E2EResult::kRepeated)), u(c.e2e().total(E2EResult::kStale)),
               u(c.e2e().total(E2EResult::kWrongLength)), u(c.e2e().total(E2EResult::kUnknownId)),
               u(c.e2e().total(E2EResult::kNotReceiver)), u(c.e2e().total_gap()),
               u(c.bus_stats().rx_malformed), u(c.bus_stats().rx_unsupported),
               u(c.e2e().total(E2EResult::kWrongLength)), u(c.e2e().total(E2EResult::kUnknownId)),
               u(c.bus_stats().rx_auth_failed), u(n.saturated_frames), u(n.tx_errors), u(n.rx_errors), u(n.recoveries), u(n.rejoins), u(c.drained_at_exit()),
               c.joined_running_plant() ? "true" : "false", static_cast<unsigned>(c.trajectory_anchors()),
               u(n.heartbeats_sent), u(n.plant_heartbeats), c.peer_lost(final_t_s) ? "true" : "false",
               to_string(o.mode), to_string(o.mode_reason), ex, ey, std::hypot(ex, ey),
               c.lateness().quantile_us(0.5), c.lateness().quantile_us(0.99), static_cast<double>(c.lateness().max_ns()) / 1e3,
               c.execution().quantile_us(0.5), c.execution().quantile_us(0.99), static_cast<double>(c.execution().max_ns()) / 1e3,
               c.sync_latency().quantile_us(0.5), c.sync_latency().quantile_us(0.99),
               c.sync_latency().count() ? static_cast<double>(c.sync_latency().max_ns()) / 1e3 : -1.0,
               u(x.telemetry_published), u(x.telemetry_overflows), x.scalar, u(x.fixed_saturations),
               to_string(c.law()));
}

}  // namespace mic::app

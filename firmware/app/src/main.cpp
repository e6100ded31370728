// mic_controller: the controller firmware as a Linux process. Flags, start-up,
// real-time set-up, signals and the periodic loop; the cycle itself is
// mic::app::ControlCycle (include/mic/app/cycle.hpp). Contract:
// docs/cycle-contract.md.
//
// Start-up (may allocate, may fail with exit 2 and one line on stderr): flags,
// scenario, controller configure, bus, LCM, status thread, SCHED_FIFO +
// mlockall. After that the loop allocates nothing and throws nothing: the
// cycle, clock_nanosleep and the Publisher's lock-free try_push only.
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <memory>
#include <string>
#include <thread>

#include "mic/app/cycle.hpp"
#include "mic/app/options.hpp"
#include "mic/app/status.hpp"
#include "mic/bus/factory.hpp"
#include "mic/rt/cpu_latency.hpp"
#include "mic/rt/realtime.hpp"
#include "transport.h"
#include "mic/scenario.hpp"
#include "mic_version.h"
#include "publisher.h"

#ifndef MIC_SCENARIO_DIR
#define MIC_SCENARIO_DIR "scenarios"
#endif

// The controller's scalar, one executable each (firmware/app/CMakeLists.txt): mic_controller
// (double, the reference), mic_controller_float, mic_controller_fixed (mic::Fixed, Q31.32).
// The bus, the cycle and the telemetry are the same; only Controller<S> and its conversions
// at the seam change.
#if defined(MIC_CONTROLLER_FIXED)
#include "mic/fixed.hpp"
using Scalar = mic::Fixed;
constexpr const char* kScalarName = "fixed_q31_32";
#elif defined(MIC_CONTROLLER_FLOAT)
using Scalar = float;
constexpr const char* kScalarName = "float";
#else
using Scalar = double;
constexpr const char* kScalarName = "double";
#endif

namespace {

using namespace mic::app;

std::atomic<bool> g_stop{false};  // lock-free: async-signal-safe
static_assert(std::atomic<bool>::is_always_lock_free, "signal flag must be lock-free");

extern "C" void on_signal(int) { g_stop.store(true, std::memory_order_relaxed); }

int startup_error(const std::string& what) {
  std::fprintf(stderr, "mic_controller: %s\n", what.c_str());
  return 2;
}

timespec to_timespec(std::int64_t ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(ns % 1000000000LL);
  return ts;
}

}  // namespace

int main(int argc, char** argv) {
  // ---- start-up ----------------------------------------------------------
  Options opt;
  if (std::string err = parse_options(argc, argv, opt); !err.empty()) return startup_error(err);
  if (opt.help) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  if (opt.version) {
    const char* self = argc > 0 && std::strrchr(argv[0], '/') ? std::strrchr(argv[0], '/') + 1
                                                               : (argc > 0 ? argv[0] : "mic_controller");
    std::printf("%s (mic-sffr %s, scalar %s)\n", self, MIC_SFFR_VERSION, kScalarName);
    return 0;
  }
  const std::string path = resolve_scenario_path(opt.scenario, MIC_SCENARIO_DIR);
  const mic::ScenarioResult sc = mic::load_scenario(path);
  if (!sc.ok) return startup_error(sc.error);
  const double rate_hz = opt.rate_hz > 0 ? opt.rate_hz : sc.config.rate_Hz;
  const double duration_s = opt.duration_s > 0 ? opt.duration_s : sc.duration_s;
  if (!(duration_s > 0))
    return startup_error(path + ": key 'scenario.duration_s': missing (or pass --duration S)");
  auto ctl = std::make_unique<mic::Controller<Scalar>>();
  mic::ControllerConfig cfg = sc.config;
  limit_to_bus(cfg);  // a bus-range clip is the controller's saturation, not a silent one
  if (const char* e = ctl->configure(cfg)) return startup_error(path + ": " + e);
  if (const char* e = check_fits_bus(*ctl)) return startup_error(path + ": " + e);

  std::string bus_err;
  const std::string bus_spec = mic::bus::resolve_bus_spec(opt.bus);
  std::unique_ptr<mic::bus::Driver> bus = mic::bus::open_driver(opt.bus, bus_err);
  if (!bus) return startup_error("bus: " + bus_err);

  mic::telemetry::PublisherConfig pc;
  pc.lcm_url = opt.lcm_url;
  mic::telemetry::Publisher telemetry(pc);
  auto rec = std::make_unique<mic::telemetry::CycleRecord>();
  mic::app::size_record(*rec);  // the robot's array sizes, once: no heap in the cycle
  if (!telemetry.start(*rec)) return startup_error(telemetry.error());

  const double period_s = 1.0 / rate_hz;
  const auto period_ns = static_cast<std::int64_t>(std::llround(period_s * 1e9));
  CycleConfig cc;
  cc.period_s = period_s;
  cc.lockstep = opt.lockstep;
  // heartbeat every GenMsgCycleTime of controller time (100 ms), at any rate: at 100 cycles a
  // heartbeat period below 333 Hz exceeded the peers' 3 x 100 ms loss timeout
  cc.heartbeat_every = static_cast<std::uint32_t>(
      std::max(1L, std::lround(mic::can::db::hb_controller::kCycleTime_ms * 1e-3 / period_s)));
  cc.sensor_deadline_frac = opt.sensor_deadline_frac;
  cc.lockstep_timeout_s = opt.lockstep_timeout_s;
  cc.transport = mic::telemetry::transport_of(bus_spec);
  cc.stop = &g_stop;
  auto snapshot = std::make_unique<Seqlock<StatusSnapshot>>();
  auto cycle = std::make_unique<ControlCycle<Scalar>>(*bus, *ctl, cc, &mic::bus::monotonic_ns, snapshot.get());
  mic_lcm::node_health_t health{};

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: clock_nanosleep returns EINTR
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  // Status thread (SCHED_OTHER: created before the control thread turns FIFO).
  std::atomic<bool> status_done{false};
  std::thread status_thread;
  if (opt.status_period_s > 0) {
    status_thread = std::thread([&] {
      const auto period = std::chrono::duration<double>(opt.status_period_s);
      auto next = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
      char line[256];
      while (!status_done.load(std::memory_order_acquire)) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        if (std::chrono::steady_clock::now() < next) continue;
        next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
        StatusSnapshot s;
        if (!snapshot->read(s)) continue;
        format_status_line(s, cycle->lateness().quantile_us(0.99), line, sizeof line);
        std::fputs(line, stdout);
        std::fflush(stdout);
      }
    });
  }

  // real time: idle CPUs poll while the task runs (mic/rt/cpu_latency.hpp: what cyclictest does)
  mic::rt::CpuLatencyRequest qos;
  // SCHED_FIFO for the calling (control) thread, mlockall, cpu_dma_latency 0 in real time
  // (mic/rt/realtime.hpp, the set-up the plant makes too); threads created before keep SCHED_OTHER
  mic::rt::RealtimeSetup rt;
  if (opt.rt) {
    rt = mic::rt::setup_realtime({opt.priority, -1, true}, opt.lockstep ? nullptr : &qos);
    if (!rt.failed.empty())
      std::fprintf(stderr,
                   "mic_controller: warning: running without full real-time set-up (%s); needs root or "
                   "CAP_SYS_NICE/CAP_IPC_LOCK, --no-rt silences this\n",
                   rt.failed.c_str());
  }

  // ---- the periodic task (no heap, no exceptions from here) ---------------
  const auto n_releases = static_cast<std::uint64_t>(std::llround(duration_s * rate_hz));
  const std::int64_t wall0 = mic::bus::monotonic_ns();
  double t_reached = 0.0;
  if (!opt.lockstep) {
    ReleaseGrid grid{wall0 + period_ns, period_ns};
    std::uint64_t r = 0, prev_r = 0, k = 0;
    while (r < n_releases && !g_stop.load(std::memory_order_relaxed)) {
      const std::int64_t sched = grid.release_ns(r);
      const timespec ts = to_timespec(sched);
      int e = 0;
      while ((e = ::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr)) == EINTR &&
             !g_stop.load(std::memory_order_relaxed)) {
      }
      if (g_stop.load(std::memory_order_relaxed)) break;
      CycleInput in;
      in.wake_ns = mic::bus::monotonic_ns();
      in.k = k;
      in.t_s = static_cast<double>(r) * period_s;
      in.dt_s = k == 0 ? period_s : static_cast<double>(r - prev_r) * period_s;
      in.sched_ns = sched;
      in.next_sched_ns = grid.release_ns(r + 1);
      in.telemetry_overflows = telemetry.overflows();
      const CycleResult res = cycle->run(in, *rec, health);
      telemetry.try_push(*rec);
      if (res.health_ready) telemetry.try_push(health);
      t_reached = in.t_s + period_s;
      prev_r = r;
      r = grid.next_release(r, mic::bus::monotonic_ns());
      cycle->counters().skipped_releases += r - prev_r - 1;
      ++k;
    }
  } else {
    for (std::uint64_t k = 0; k < n_releases && !g_stop.load(std::memory_order_relaxed); ++k) {
      CycleInput in;
      in.wake_ns = mic::bus::monotonic_ns();
      in.k = k;
      in.t_s = static_cast<double>(k) * period_s;  // controller clock = k * T
      in.dt_s = period_s;
      in.sched_ns = in.wake_ns;
      in.telemetry_overflows = telemetry.overflows();
      const CycleResult res = cycle->run(in, *rec, health);
      if (res.aborted) break;
      telemetry.try_push(*rec);
      if (res.health_ready) telemetry.try_push(health);
      t_reached = in.t_s + period_s;
    }
  }
  const double wall_s = static_cast<double>(mic::bus::monotonic_ns() - wall0) * 1e-9;

  // ---- shutdown: stop sending (the plant's watchdog zeroes its actuators); count what is queued ---
  const bool signalled = g_stop.load(std::memory_order_relaxed);
  cycle->drain_queued();
  status_done.store(true, std::memory_order_release);
  if (status_thread.joinable()) status_thread.join();
  health.state = static_cast<std::int8_t>(NodeState::kStopped);
  health.utime = static_cast<std::int64_t>(std::llround(t_reached * 1e6));
  telemetry.try_push(health);
  telemetry.stop();

  SummaryExtra x;
  x.end_reason = signalled ? "signal" : "end";
  x.bus = bus->name();
  x.mode = opt.lockstep ? "lockstep" : "realtime";
  x.period_s = period_s;
  x.wall_s = wall_s;
  x.controller_s = t_reached;
  x.rt_active = rt.fifo;
  x.mlocked = rt.mlocked;
  x.idle_polling = rt.idle_polling;
  x.telemetry_published = telemetry.published();
  x.telemetry_overflows = telemetry.overflows();
  x.scalar = kScalarName;
#if defined(MIC_CONTROLLER_FIXED)
  x.fixed_saturations = mic::fixed_saturations();
#endif
  print_summary(stdout, *cycle, x, t_reached);
  std::fflush(stdout);
  return signalled ? 130 : 0;
}

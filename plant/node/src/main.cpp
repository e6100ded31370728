// mic_plant: the native plant node. Loads the plant's compiled MJCF (written by
// `python -m mic_sffr.plant mjcf`) and its mic.forces plugin, then runs mic::plant::PlantNode on the
// bus until the end of the run. Contract: docs/cycle-contract.md.
//
//   mic_plant --model RUN/plant.xml [--plugin LIB] [--bus auto|udp|vcan0|IF]
//             [--mode realtime|lockstep] [--duration S] [--lcm-url URL] [--no-telemetry]
//             [--rt-priority P] [--cpu N]
//
// Start-up (may allocate; on error one line on stderr naming the file or flag, exit 2): flags,
// library/header version check, plugin, model, bus, LCM, SCHED_FIFO + mlockall (real time). Then
// the loop allocates nothing and throws nothing: driver receive/send, MuJoCo steps on a
// preallocated mjData, lock-free telemetry queues. Exit 0 at the end of the run, 3 when the
// simulation diverged (MuJoCo's instability warning; the run ends there, one line on stderr
// names the plant time), 130 on SIGINT/SIGTERM; a `summary {json}` line on stdout at exit.
#include <dlfcn.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <lcm/lcm-cpp.hpp>
#include <memory>
#include <string>
#include <thread>

#include "mic/bus/factory.hpp"
#include "mic/plant/node.hpp"
#include "mic/rt/cpu_latency.hpp"
#include "mic/rt/histogram.hpp"
#include "mic/rt/realtime.hpp"
#include "transport.h"  // firmware/telemetry
#include "mic_lcm_channels.h"
#include "mic_version.h"
#include "publisher.h"  // firmware/telemetry

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true, std::memory_order_relaxed); }

constexpr const char* kUsage =
    "usage: mic_plant --model PLANT.xml [--plugin LIB] [--bus auto|udp|vcan0|IF] [--mode realtime|lockstep]\n"
    "                 [--duration S] [--lcm-url URL] [--no-telemetry] [--rt-priority P] [--cpu N] [--version]\n"
    "  --model        the plant's MJCF, compiled from a scenario by `python -m mic_sffr.plant mjcf`\n"
    "  --plugin       the mic.forces plugin library (default: libmic_forces.so beside this binary)\n"
    "  --mode         realtime (default: plant time follows the wall clock) or lockstep\n"
    "  --duration     plant seconds (default: the model's mic_duration_s)\n"
    "  --lcm-url      default: lcm_types/channels.txt's url (LCM's group, ttl=0)\n"
    "  --rt-priority  real time: SCHED_FIFO priority, below the controller's 80 (default 70; 0 = none)\n"
    "  --cpu          real time: pin to CPU N\n";

int startup_error(const std::string& what) {
  std::fprintf(stderr, "mic_plant: error: %s\n", what.c_str());
  return 2;
}

struct Options {
  std::string model, plugin, bus = "auto", lcm_url = mic_lcm::kDefaultUrl;
  bool lockstep = false, telemetry = true;
  double duration_s = 0.0;
  int rt_priority = 70, cpu = -1;
};

std::string parse(int argc, char** argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](std::string& out) -> bool {
      if (i + 1 >= argc) return false;
      out = argv[++i];
      return true;
    };
    std::string v;
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (a == "--version") {
      std::printf("mic_plant (mic-sffr %s, MuJoCo %s)\n", MIC_SFFR_VERSION, mj_versionString());
      std::exit(0);
    } else if (a == "--no-telemetry") {
      o.telemetry = false;
    } else if (a == "--model" || a == "--plugin" || a == "--bus" || a == "--lcm-url" || a == "--mode" ||
               a == "--duration" || a == "--rt-priority" || a == "--cpu") {
      if (!value(v)) return a + ": missing value";
      if (a == "--model") o.model = v;
      else if (a == "--plugin") o.plugin = v;
      else if (a == "--bus") o.bus = v;
      else if (a == "--lcm-url") o.lcm_url = v;
      else if (a == "--mode") {
        if (v != "realtime" && v != "lockstep") return "--mode: expected realtime or lockstep, got '" + v + "'";
        o.lockstep = v == "lockstep";
      } else {
        char* end = nullptr;
        const double x = std::strtod(v.c_str(), &end);
        if (end == v.c_str() || *end != '\0') return a + ": not a number: '" + v + "'";
        if (a == "--duration") {
          if (!(x > 0) || !std::isfinite(x)) return "--duration must be > 0 (got " + v + ")";
          o.duration_s = x;
        } else if (a == "--rt-priority") {
          o.rt_priority = static_cast<int>(x);
        } else {
          o.cpu = static_cast<int>(x);
        }
      }
    } else {
      return "unknown argument '" + a + "' (--help lists them)";
    }
  }
  if (o.model.empty()) return "--model PLANT.xml is required (python -m mic_sffr.plant mjcf writes it)";
  return {};
}

std::string exe_dir() {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return ".";
  buf[n] = '\0';
  std::string s(buf);
  const auto p = s.rfind('/');
  return p == std::string::npos ? "." : s.substr(0, p);
}

double custom_numeric(const mjModel* m, const char* name, double fallback, bool* found = nullptr) {
  const int id = mj_name2id(m, mjOBJ_NUMERIC, name);
  if (found) *found = id >= 0;
  return id >= 0 ? m->numeric_data[m->numeric_adr[id]] : fallback;
}

std::string custom_text(const mjModel* m, const char* name) {
  const int id = mj_name2id(m, mjOBJ_TEXT, name);
  return id >= 0 ? std::string(m->text_data + m->text_adr[id]) : std::string("?");
}

/// Telemetry of the plant: the node runtime's publisher (firmware/telemetry/publisher.h, the
/// controller's too) for its truth and health records, behind the node's sink seam.
class Telemetry final : public mic::plant::TelemetrySink {
 public:
  /// proto: a truth record with the robot's array sizes; the queue's slots are sized from it.
  bool start(const std::string& url, const mic_lcm::plant_truth_t& proto, std::string& err) {
    mic::telemetry::PublisherConfig c;
    c.lcm_url = url;
    c.health_channel = mic_lcm::channels::kMIC_HEALTH_PLANT;
    pub_ = std::make_unique<mic::telemetry::TruthPublisher>(c);
    if (!pub_->start(proto)) {
      err = pub_->error();
      return false;
    }
    return true;
  }
  void stop() {
    if (pub_) pub_->stop();
  }
  bool push(const mic_lcm::plant_truth_t& t) noexcept override { return pub_->try_push(t); }
  bool push(const mic_lcm::node_health_t& h) noexcept override { return pub_->try_push(h); }
  std::uint64_t published() const noexcept { return pub_ ? pub_->published() : 0; }
  std::uint64_t errors() const noexcept { return pub_ ? pub_->publish_errors() : 0; }

 private:
  std::unique_ptr<mic::telemetry::TruthPublisher> pub_;
};

/// Durations in 1 us bins up to 20 ms (beyond: the overflow bin): the node runtime's histogram.
using Histogram = mic::rt::DurationHistogram<20000>;

std::int64_t thread_cpu_ns() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

/// Names of E2E outcomes in the summary, as the Python tools spell them (E2EResult names).
const char* kind_name(mic::bus::E2EResult r) {
  switch (r) {
    case mic::bus::E2EResult::kUnknownId: return "UNKNOWN_ID";
    case mic::bus::E2EResult::kWrongLength: return "WRONG_LENGTH";
    case mic::bus::E2EResult::kBadCrc: return "BAD_CRC";
    case mic::bus::E2EResult::kRepeated: return "REPEATED";
    case mic::bus::E2EResult::kStale: return "STALE";
    case mic::bus::E2EResult::kNotReceiver: return "NOT_RECEIVER";
    default: return "OK";
  }
}

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += c;
  }
  return o;
}

}  // namespace

// MuJoCo times every stage of a step with the clock (mjData.timer: profiling statistics only,
// never read here). A constant clock saves those reads (about 30 a step), which are system calls
// where the kernel has no vDSO (user-mode Linux: 100-200 us each). The physics is unchanged.
static mjtNum no_clock() { return 0.0; }

int main(int argc, char** argv) {
  Options o;
  mjcb_time = no_clock;
  if (std::string e = parse(argc, argv, o); !e.empty()) return startup_error(e);
  if (mj_version() != mjVERSION_HEADER) {
    return startup_error("MuJoCo library " + std::to_string(mj_version()) + " does not match the headers " +
                         std::to_string(mjVERSION_HEADER) + " this node was built with (rebuild: make build)");
  }
  if (o.plugin.empty()) o.plugin = exe_dir() + "/libmic_forces.so";
  // dlopen it here first: MuJoCo's loader reports a library that does not load through
  // mju_error, whose default handler exits 1 with a multi-line message
  if (void* h = ::dlopen(o.plugin.c_str(), RTLD_NOW | RTLD_LOCAL)) {
    ::dlclose(h);
  } else {
    const char* why = ::dlerror();
    return startup_error(o.plugin + ": plugin library does not load: " + (why ? why : "dlopen failed"));
  }
  const int before = mjp_pluginCount();
  mj_loadPluginLibrary(o.plugin.c_str());
  if (mjp_getPlugin("mic.forces", nullptr) == nullptr) {
    return startup_error(o.plugin + ": does not register the mic.forces plugin (" +
                         std::to_string(mjp_pluginCount() - before) + " plugins registered)");
  }
  if (FILE* f = std::fopen(o.model.c_str(), "rb")) {
    std::fclose(f);
  } else {
    return startup_error(o.model + ": " + std::strerror(errno));
  }
  char err[1024] = {0};
  mjModel* m = mj_loadXML(o.model.c_str(), nullptr, err, sizeof err);
  if (m == nullptr) {
    for (char& ch : err) ch = (ch == '\n') ? ' ' : ch;  // one line
    return startup_error(o.model + ": " + err);
  }
  mjData* d = mj_makeData(m);
  if (d == nullptr) return startup_error(o.model + ": mj_makeData failed (plugin init?)");

  bool have_duration = false;
  mic::plant::NodeConfig cfg;
  cfg.lockstep = o.lockstep;
  cfg.duration_s = o.duration_s > 0 ? o.duration_s : custom_numeric(m, "mic_duration_s", 0.0, &have_duration);
  if (!(cfg.duration_s > 0)) return startup_error(o.model + ": no custom numeric mic_duration_s (or pass --duration S)");
  bool ok = true;
  cfg.command_timeout_s = custom_numeric(m, "mic_command_timeout_s", 0.0, &ok);
  if (!ok || !(cfg.command_timeout_s > 0)) return startup_error(o.model + ": custom numeric mic_command_timeout_s missing or <= 0");
  cfg.control_rate_Hz = custom_numeric(m, "mic_control_rate_Hz", 1000.0);
  const double delay = custom_numeric(m, "mic_sensor_delay_cycles", 0.0);
  cfg.sensor_delay_cycles = delay >= 0.0 && delay <= 1e6 ? static_cast<int>(delay) : -1;  // configure() names the range
  cfg.seed = static_cast<std::uint64_t>(custom_numeric(m, "mic_seed", 0.0, &ok));
  if (!ok) return startup_error(o.model + ": custom numeric mic_seed missing");
  cfg.telemetry = o.telemetry;
  const std::string scenario = custom_text(m, "mic_scenario");

  std::string bus_err;
  const std::string bus_spec = mic::bus::resolve_bus_spec(o.bus);
  std::unique_ptr<mic::bus::Driver> bus = mic::bus::open_driver(o.bus, bus_err);
  if (!bus) return startup_error("bus: " + bus_err);
  const std::int8_t transport = mic::telemetry::transport_of(bus_spec);
  auto telemetry = std::make_unique<Telemetry>();
  auto node = std::make_unique<mic::plant::PlantNode>(m, d, *bus, o.telemetry ? telemetry.get() : nullptr);
  if (std::string e = node->configure(cfg, transport); !e.empty()) return startup_error(o.model + ": " + e);
  if (o.telemetry) {
    std::string e;
    if (!telemetry->start(o.lcm_url, node->truth_record(), e)) return startup_error(e);
  }

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  mic::rt::CpuLatencyRequest qos;  // held until exit
  // the node runtime's set-up (mic/rt/realtime.hpp, the controller's too); real time only
  std::string rt;
  if (!o.lockstep) {
    const mic::rt::RealtimeSetup s = mic::rt::setup_realtime({o.rt_priority, o.cpu, true}, &qos);
    rt = s.done + (s.failed.empty() ? "" : (s.done.empty() ? "failed: " : "; failed: ") + s.failed);
    if (!s.failed.empty())
      std::fprintf(stderr, "mic_plant: warning: real-time set-up incomplete (%s; needs root or CAP_SYS_NICE)\n",
                   s.failed.c_str());
  }
  std::fprintf(stderr, "mic_plant: listening: model %s (scenario %s), %s, bus %s, duration %g s, telemetry %s\n",
               o.model.c_str(), scenario.c_str(), o.lockstep ? "lockstep" : "realtime", bus->name(), cfg.duration_s,
               o.telemetry ? "on" : "off");

  // ---- the loop (no heap, no exceptions) ----
  auto sync_to_sensors = std::make_unique<Histogram>();
  auto cycle_cpu = std::make_unique<Histogram>();  // the node's CPU from one SYNC to the next (whole cycle)
  const std::int64_t wall0 = mic::bus::monotonic_ns();
  const std::int64_t cpu0 = thread_cpu_ns();
  std::int64_t cpu_first_sync = -1, cpu_prev_sync = -1;
  std::int64_t cpu_before_first = cpu0;
  std::int64_t deadline = wall0;
  mic::bus::Frame f;
  std::uint64_t frame_wakes = 0, deadline_wakes = 0;
  // event-driven (docs/cycle-contract.md): wait for the next frame until the node's next duty;
  // the physics runs inside on_frame (a command's burst) and at those duties, never on a timer.
  // The clock is read once per SYNC, after its answer: the wall clock (sync_to_sensors, and the
  // time of the duties that follow) and the thread's CPU (cycle_cpu, SYNC to SYNC); between a
  // SYNC's arrival and its answer the only clock read is the driver's receive time. After other
  // frames only the duties' wall clock. Each read is a system call where the kernel has no vDSO
  // (user-mode Linux: about 30 us each, as much as a frame's send).
  while (!g_stop.load(std::memory_order_relaxed) && !node->finished()) {
    const mic::bus::Status st = bus->receive(f, deadline);
    ++(st == mic::bus::Status::kOk ? frame_wakes : deadline_wakes);
    std::int64_t now = -1;
    if (st == mic::bus::Status::kOk) {
      const std::uint64_t syncs = node->counters().syncs;
      const std::int64_t rx = f.rx_time_ns != 0 ? f.rx_time_ns : mic::bus::monotonic_ns();
      node->on_frame(f, rx);
      if (node->counters().syncs != syncs) {
        now = mic::bus::monotonic_ns();
        const std::int64_t c1 = thread_cpu_ns();
        sync_to_sensors->add(now - rx);
        if (cpu_first_sync < 0) cpu_first_sync = cpu_before_first;
        if (cpu_prev_sync >= 0) cycle_cpu->add(c1 - cpu_prev_sync);
        cpu_prev_sync = c1;
      } else if (cpu_first_sync < 0) {
        cpu_before_first = thread_cpu_ns();  // before the first SYNC only: the run's CPU starts there
      }
    }
    deadline = node->tick(now >= 0 ? now : mic::bus::monotonic_ns());
  }
  const bool signalled = g_stop.load(std::memory_order_relaxed) && !node->finished();
  node->stop(mic::bus::monotonic_ns());
  const double wall_s = static_cast<double>(mic::bus::monotonic_ns() - wall0) * 1e-9;
  const double cpu_s = static_cast<double>(thread_cpu_ns() - cpu0) * 1e-9;
  telemetry->stop();

  const auto& c = node->counters();
  const auto& ds = bus->stats();
  std::string kinds;
  for (std::size_t i = 0; i < mic::can::db::kMessageCount; ++i) {
    const auto& s = node->monitor().stats(i);
    for (std::size_t r = 1; r < mic::bus::kE2EResultCount; ++r) {
      if (s.by_result[r] == 0) continue;
      kinds += std::string(kinds.empty() ? "" : ", ") + "\"" + mic::can::db::kMessages[i].name + ":" +
               kind_name(static_cast<mic::bus::E2EResult>(r)) + "\": " + std::to_string(s.by_result[r]);
    }
  }
  const std::uint64_t unknown = node->monitor().total(mic::bus::E2EResult::kUnknownId);
  if (unknown) kinds += std::string(kinds.empty() ? "" : ", ") + "\"?:UNKNOWN_ID\": " + std::to_string(unknown);
  if (ds.rx_malformed) kinds += std::string(kinds.empty() ? "" : ", ") + "\"?:MALFORMED\": " + std::to_string(ds.rx_malformed);
  if (ds.rx_auth_failed)
    kinds += std::string(kinds.empty() ? "" : ", ") + "\"?:AUTH_FAILED\": " + std::to_string(ds.rx_auth_failed);
  const double cpu_per_sync_ms =
      c.syncs && cpu_first_sync >= 0 ? static_cast<double>(thread_cpu_ns() - cpu_first_sync) * 1e-6 / static_cast<double>(c.syncs) : 0.0;
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  std::printf(
      "summary {\"node\": \"plant\", \"implementation\": \"native\", \"scenario\": \"%s\", \"model\": \"%s\", "
      "\"mode\": \"%s\", \"bus\": \"%s\", \"forces\": \"mic.forces plugin\", \"finished\": %s, \"plant_time_s\": %.6f, "
      "\"wall_s\": %.3f, \"syncs\": %llu, \"last_cycle\": %lld, \"commands_applied\": %llu, "
      "\"command_cycle_mismatch\": %llu, \"frames_rx\": %llu, \"frames_tx\": %llu, \"tx_errors\": %llu, "
      "\"rejected\": %llu, \"rejected_by_kind\": {%s}, \"counter_gap\": %llu, \"rx_malformed\": %llu, "
      "\"own_frames_dropped\": %llu, \"watchdog_tripped\": %s, \"wall_watchdog_trips\": %llu, "
      "\"wall_watchdog_resumed\": %llu, \"sync_missing_episodes\": %llu, \"sensor_saturated_frames\": %llu, "
      "\"physics_errors\": %llu, \"physics_diverged_at_s\": %s, \"sync_to_sensors_us\": %s, \"cycle_cpu_us\": %s, \"cpu_per_sync_ms\": %.4f, "
      "\"process_cpu_s\": %.3f, \"max_rss_kB\": %ld, \"realtime_lag_max_ms\": %s, "
      "\"steps\": {\"arrival\": %llu, \"burst\": %llu, \"late_sync\": %llu, \"idle\": %llu, \"rolled_back\": %llu}, "
      "\"rollbacks\": %llu, \"wakeups\": {\"frames\": %llu, \"deadlines\": %llu}, "
      "\"realtime_setup\": \"%s\", \"telemetry_published\": %llu, \"telemetry_dropped\": %llu, "
      "\"telemetry_errors\": %llu, \"secoc\": %s, \"driver\": \"%s\"}\n",
      esc(scenario).c_str(), esc(o.model).c_str(), o.lockstep ? "lockstep" : "realtime",
      esc(bus_spec.substr(0, bus_spec.find('+'))).c_str(),  // the transport; its options below
      node->finished() ? "true" : "false", node->t_s(), wall_s, static_cast<unsigned long long>(c.syncs),
      c.syncs ? static_cast<long long>(node->last_cycle()) : -1LL, static_cast<unsigned long long>(c.commands_applied),
      static_cast<unsigned long long>(c.command_cycle_mismatch), static_cast<unsigned long long>(c.frames_rx),
      static_cast<unsigned long long>(c.frames_tx), static_cast<unsigned long long>(c.tx_errors),
      static_cast<unsigned long long>(node->rejected()), kinds.c_str(), static_cast<unsigned long long>(node->monitor().total_gap()),
      static_cast<unsigned long long>(ds.rx_malformed), static_cast<unsigned long long>(ds.rx_own),
      node->command_timeout() ? "true" : "false", static_cast<unsigned long long>(c.wall_watchdog_trips),
      static_cast<unsigned long long>(c.wall_watchdog_resumed), static_cast<unsigned long long>(c.sync_missing_episodes),
      static_cast<unsigned long long>(c.sensor_saturated_frames), static_cast<unsigned long long>(c.physics_errors),
      node->diverged_at_s() < 0 ? "null" : std::to_string(node->diverged_at_s()).c_str(), sync_to_sensors->json().c_str(), cycle_cpu->json().c_str(), cpu_per_sync_ms, cpu_s, ru.ru_maxrss,
      o.lockstep ? "null" : std::to_string(node->max_lag_s() * 1e3).c_str(),
      static_cast<unsigned long long>(c.arrival_steps), static_cast<unsigned long long>(c.burst_steps),
      static_cast<unsigned long long>(c.late_sync_steps), static_cast<unsigned long long>(c.idle_steps),
      static_cast<unsigned long long>(c.rolled_back_steps), static_cast<unsigned long long>(c.rollbacks),
      static_cast<unsigned long long>(frame_wakes), static_cast<unsigned long long>(deadline_wakes),
      esc(rt).c_str(), static_cast<unsigned long long>(telemetry->published()),
      static_cast<unsigned long long>(c.truth_dropped + c.health_dropped),
      static_cast<unsigned long long>(telemetry->errors()), bus_spec.find("+secoc=") != std::string::npos ? "true" : "false",
      esc(bus->name()).c_str());
  std::fflush(stdout);
  mj_deleteData(d);
  mj_deleteModel(m);
  if (node->diverged_at_s() >= 0.0) {
    std::fprintf(stderr,
                 "mic_plant: the simulation diverged at plant time %.4f s (MuJoCo: NaN, Inf or huge "
                 "position, velocity or acceleration; it reset the state): the run ends there, its "
                 "physics after that point would not be the robot's\n",
                 node->diverged_at_s());
    return 3;
  }
  return signalled ? 130 : 0;
}

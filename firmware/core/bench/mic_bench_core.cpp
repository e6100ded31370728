// mic_bench_core: compute time of one full control cycle (Controller::step:
// model, task-space terms, estimator, MIC law, actuator mapping) for double and
// float, median and p99 over N cycles (default 100000), for the paper's robot
// and for trees of 1, 2, 4, 8 two-joint arms.
//   mic_bench_core [scenario.toml] [cycles]            table: paper robot + 1/2/4/8 arms
//   mic_bench_core [--scenario PATH] [--cycles N] [--scalar double|float]
//                  [--arms N] [--no-timing] --json     one run, one JSON line
// --scalar fixed: Controller<mic::Fixed> (Q31.32). --no-timing: no clock read around the steps
// (for instruction counts under callgrind: mic_sffr/bench/instructions.py takes the difference of
// two cycle counts, so start-up cancels); per_cycle_ns is then absent.
// --arms N: the built-in tree of N two-joint pivot arms (copies of the
// scenario's first appendage, mounted at 2 pi i / N, no antenna); without it
// the scenario's own tree. JSON: {"scenario", "tree", "arms", "dof", "scalar",
// "cycles", "per_cycle_ns": {"median", "p99", "p999", "max", "min", "count"}, "supervisor"}.
// The timing uses the host's steady clock around each step (the core itself
// reads no clock). Single thread; pin it (taskset -c 1) for stable figures.
#include "mic/controller.hpp"
#include "mic/fixed.hpp"
#include "mic/initial.hpp"
#include "mic/scenario.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

namespace {

mic::ControllerConfig arms_config(const mic::ControllerConfig& base, int n_arms) {
  mic::ControllerConfig c = base;
  c.n_appendages = n_arms;
  const mic::AppendageConfig arm = base.appendage[0];
  for (int i = 0; i < n_arms; ++i) {
    auto& a = c.appendage[static_cast<std::size_t>(i)];
    a = arm;
    a.end_effector = mic::EndEffector::kPivot;
    a.mount_angle_rad = 2.0 * 3.14159265358979 * i / n_arms;
    const double ga = 2.0 * 3.14159265358979 * i / n_arms;
    c.grasp_point_m[static_cast<std::size_t>(i)] = {0.2 * std::cos(ga), 0.2 * std::sin(ga)};
    c.grasp_weights[static_cast<std::size_t>(i)] = 1.0;
    a.initial_joint_angle_rad = {0.5 + 0.1 * i, -1.0, 0.0, 0.0};
  }
  return c;
}

/// The benchmark's input is not a maneuver (a slowly moving state, the object where it started),
/// so the supervisor's loss-of-control bounds would end the run in safe, where a step costs less.
/// Each bound that is on is lifted to 1e9: every check still runs on every step (its cost is in
/// the figure) and none trips. The JSON says so ("supervisor": "bounds lifted").
mic::ControllerConfig bench_config(mic::ControllerConfig c) {
  for (double* b : {&c.supervisor_object_error_max_m, &c.supervisor_task_position_error_max_m,
                    &c.supervisor_task_angle_error_max_rad, &c.supervisor_base_rate_max_rad_per_s}) {
    if (*b > 0.0) *b = 1e9;
  }
  return c;
}

const char* supervisor_note(const mic::ControllerConfig& c) { return c.supervisor_enabled ? "bounds lifted" : "off"; }

volatile double g_sink = 0.0;

struct JsonOut {
  bool on = false;
  bool timing = true;
  std::string scenario;
  int arms = 0;  // 0: the scenario's tree
};

template <class S>
const char* scalar_name() {
  if constexpr (std::is_same_v<S, mic::Fixed>) return "fixed";
  else if constexpr (sizeof(S) == 8) return "double";
  else return "float";
}

template <class S>
bool bench(const char* label, const mic::ControllerConfig& scenario_cfg, int cycles, const JsonOut& json = JsonOut{}) {
  const mic::ControllerConfig cfg = bench_config(scenario_cfg);
  mic::Controller<S> ctl;
  if (const char* e = ctl.configure(cfg)) {
    std::fprintf(stderr, "mic_bench_core: %s: %s\n", label, e);
    return false;
  }
  const auto& model = ctl.model();
  // the initial state in double, for every scalar (initial_state's Eigen expressions do not
  // compile for mic::Fixed), then rounded to S as the bus decoder would
  auto ref = std::make_unique<mic::Controller<double>>();
  if (const char* e = ref->configure(cfg)) {
    std::fprintf(stderr, "mic_bench_core: %s: %s\n", label, e);
    return false;
  }
  const auto init = mic::initial_state(ref->model(), ref->object_model(), cfg.base_initial_angle_rad);
  mic::Measurements<S> m;
  const mic::SensorStatus ok{true, true};
  for (int i = 0; i < 3; ++i) {
    m.base_pose[static_cast<std::size_t>(i)] = static_cast<S>(init.q(i));
    m.object_pose[static_cast<std::size_t>(i)] = static_cast<S>(init.object(i));
  }
  for (int j = 0; j < model.nq - 3; ++j) m.joint_angle[static_cast<std::size_t>(j)] = static_cast<S>(init.q(3 + j));
  m.base_pose_status = m.base_rate_status = m.joint_status = m.object_pose_status = m.object_rate_status = ok;
  for (auto& st : m.ee_force_status) st = ok;
  std::vector<double> ns(json.timing ? static_cast<std::size_t>(cycles) : 0);
  mic::Output<S> out;
  const double period = 1.0 / cfg.rate_Hz;
  for (int k = 0; k < cycles; ++k) {
    // a slowly moving state, so no two cycles see the same numbers
    const S w = static_cast<S>(0.01 * std::sin(1e-3 * k));
    for (int j = 0; j < model.nq - 3; ++j) m.joint_rate[static_cast<std::size_t>(j)] = w;
    m.object_rate[0] = w;
    m.ee_force[0][0] = static_cast<S>(10) * w;
    if (!json.timing) {
      ctl.step(m, period * k, period, out);
    } else {
      const auto t0 = std::chrono::steady_clock::now();
      ctl.step(m, period * k, period, out);
      const auto t1 = std::chrono::steady_clock::now();
      ns[static_cast<std::size_t>(k)] = static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count());
    }
    g_sink = g_sink + static_cast<double>(out.joint_torque_Nm[0]);
  }
  if (out.mode != mic::Mode::kRun) {
    std::fprintf(stderr, "mic_bench_core: %s: controller left run (%s)\n", label, mic::to_string(out.mode_reason));
    return false;
  }
  if (json.on && !json.timing) {
    std::printf("{\"scenario\": \"%s\", \"tree\": \"%s\", \"arms\": %d, \"dof\": %d, \"scalar\": \"%s\", "
                "\"cycles\": %d, \"fixed_saturations\": %u, \"supervisor\": \"%s\"}\n",
                json.scenario.c_str(), json.arms ? "builtin_arms" : "scenario", json.arms ? json.arms : cfg.n_appendages,
                model.nq, scalar_name<S>(), cycles, static_cast<unsigned>(mic::fixed_saturations()), supervisor_note(cfg));
    return true;
  }
  std::sort(ns.begin(), ns.end());
  if (json.on) {
    // 'higher' percentiles: the sample at ceil(p n) - 1 (a value that occurred)
    const auto q = [&](double p) {
      const auto i = static_cast<std::size_t>(std::ceil(p * static_cast<double>(ns.size())));
      return ns[std::min(ns.size() - 1, i == 0 ? 0 : i - 1)];
    };
    std::printf("{\"scenario\": \"%s\", \"tree\": \"%s\", \"arms\": %d, \"dof\": %d, \"scalar\": \"%s\", "
                "\"cycles\": %d, \"per_cycle_ns\": {\"median\": %.0f, \"p99\": %.0f, \"p999\": %.0f, "
                "\"max\": %.0f, \"min\": %.0f, \"count\": %zu}, \"supervisor\": \"%s\"}\n",
                json.scenario.c_str(), json.arms ? "builtin_arms" : "scenario", json.arms ? json.arms : cfg.n_appendages,
                model.nq, scalar_name<S>(), cycles, q(0.5), q(0.99), q(0.999), ns.back(),
                ns.front(), ns.size(), supervisor_note(cfg));
    return true;
  }
  const double med = ns[ns.size() / 2] * 1e-3;
  const double p99 = ns[static_cast<std::size_t>(0.99 * static_cast<double>(ns.size()))] * 1e-3;
  const double mx = ns.back() * 1e-3;
  std::printf("%-16s %-6s N=%2d  median %7.2f us  p99 %7.2f us  max %8.2f us  (%d cycles)\n", label,
              scalar_name<S>(), model.nq, med, p99, mx, cycles);
  return true;
}

}  // namespace

int usage() {
  std::fprintf(stderr,
               "usage: mic_bench_core [scenario.toml] [cycles]\n"
               "       mic_bench_core [--scenario PATH] [--cycles N] [--scalar double|float|fixed] [--arms N]\n"
               "                      [--no-timing] --json\n");
  return 2;
}

int main(int argc, char** argv) {
  std::string path = std::string(MIC_SCENARIO_DIR) + "/base.toml";
  int cycles = 100000;
  std::string scalar = "double";
  JsonOut json;
  int positional = 0;
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    const bool has_value = i + 1 < argc;
    if (std::strcmp(a, "--json") == 0) {
      json.on = true;
    } else if (std::strcmp(a, "--no-timing") == 0) {
      json.timing = false;
    } else if (std::strcmp(a, "--scenario") == 0 && has_value) {
      path = argv[++i];
    } else if (std::strcmp(a, "--cycles") == 0 && has_value) {
      cycles = std::atoi(argv[++i]);
    } else if (std::strcmp(a, "--scalar") == 0 && has_value) {
      scalar = argv[++i];
    } else if (std::strcmp(a, "--arms") == 0 && has_value) {
      json.arms = std::atoi(argv[++i]);
    } else if (a[0] != '-' && positional == 0) {
      path = a;
      ++positional;
    } else if (a[0] != '-' && positional == 1) {
      cycles = std::atoi(a);
      ++positional;
    } else {
      std::fprintf(stderr, "mic_bench_core: unknown or incomplete argument '%s'\n", a);
      return usage();
    }
  }
  if (cycles < 1) {
    std::fprintf(stderr, "mic_bench_core: --cycles must be >= 1\n");
    return usage();
  }
  if (scalar != "double" && scalar != "float" && scalar != "fixed") {
    std::fprintf(stderr, "mic_bench_core: --scalar must be double, float or fixed, got '%s'\n", scalar.c_str());
    return usage();
  }
  if (json.arms < 0 || json.arms > static_cast<int>(mic::kMaxManipulators)) {
    std::fprintf(stderr, "mic_bench_core: --arms must be 1..%d\n", static_cast<int>(mic::kMaxManipulators));
    return usage();
  }
  const mic::ScenarioResult r = mic::load_scenario(path);
  if (!r.ok) {
    std::fprintf(stderr, "mic_bench_core: %s\n", r.error.c_str());
    return 1;
  }
  if (json.on || json.arms > 0) {  // one run
    json.on = true;
    json.scenario = path;
    const mic::ControllerConfig c = json.arms > 0 ? arms_config(r.config, json.arms) : r.config;
    const std::string label = json.arms > 0 ? std::to_string(json.arms) + " arm(s)" : "scenario";
    const bool ok = scalar == "double" ? bench<double>(label.c_str(), c, cycles, json)
                    : scalar == "float" ? bench<float>(label.c_str(), c, cycles, json)
                                        : bench<mic::Fixed>(label.c_str(), c, cycles, json);
    return ok ? 0 : 1;
  }
  bool ok = bench<double>("paper robot", r.config, cycles) && bench<float>("paper robot", r.config, cycles);
  for (const int n : {1, 2, 4, 8}) {
    const std::string label = std::to_string(n) + " arm(s)";
    const mic::ControllerConfig c = arms_config(r.config, n);
    ok = ok && bench<double>(label.c_str(), c, cycles) && bench<float>(label.c_str(), c, cycles);
  }
  return ok ? 0 : 1;
}

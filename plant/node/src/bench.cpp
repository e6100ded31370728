// mic_plant_bench: the plant node's per-cycle physics without the bus, for `make bench`:
// per control period, its RK4 steps (sensors off, as the node steps: up to plant time (k+1) T on
// the step grid, so 2.5 steps a cycle at 4 kHz are 2 and 3 in turn) + mj_forward + the sampler,
// on the compiled MJCF with its plugin, from the keyframe with a constant mid-range command.
//
//   mic_plant_bench --model PLANT.xml [--plugin LIB] [--cycles N] [--rate-hz 1000]
//
// Prints one JSON line: thread CPU per cycle (median, p99, max in us) and wall time. Under
// `valgrind --tool=callgrind` the instruction count per cycle is the noise-free figure.
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

#include "mic_sampler.h"

static long long cpu_ns() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<long long>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

// MuJoCo times every stage of a step with the clock (mjData.timer: profiling statistics only,
// never read here). A constant clock saves those reads (about 30 a step), which are system calls
// where the kernel has no vDSO (user-mode Linux: 100-200 us each). The physics is unchanged.
static mjtNum no_clock() { return 0.0; }

int main(int argc, char** argv) {
  mjcb_time = no_clock;
  std::string model, plugin;
  int cycles = 2000;
  double rate = 1000.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--model") model = argv[i + 1];
    else if (a == "--plugin") plugin = argv[i + 1];
    else if (a == "--cycles") cycles = std::atoi(argv[i + 1]);
    else if (a == "--rate-hz") rate = std::atof(argv[i + 1]);
    else {
      std::fprintf(stderr, "mic_plant_bench: unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  if (model.empty() || plugin.empty() || cycles <= 0 || !(rate > 0)) {
    std::fprintf(stderr, "usage: mic_plant_bench --model PLANT.xml --plugin LIB [--cycles N] [--rate-hz HZ]\n");
    return 2;
  }
  mj_loadPluginLibrary(plugin.c_str());
  char err[1000] = {0};
  mjModel* m = mj_loadXML(model.c_str(), nullptr, err, sizeof err);
  if (!m) {
    std::fprintf(stderr, "mic_plant_bench: %s: %s\n", model.c_str(), err);
    return 2;
  }
  mjData* d = mj_makeData(m);
  mj_resetDataKeyframe(m, d, mj_name2id(m, mjOBJ_KEY, "t0"));
  // every sensor signal (all named components of sensors with user data)
  std::vector<std::string> names;
  for (int i = 0; i < m->nsensor; ++i) {
    std::string n = mj_id2name(m, mjOBJ_SENSOR, i);
    if (m->sensor_user[i * m->nuser_sensor + 2] == 0 && m->sensor_user[i * m->nuser_sensor + 1] == 0 &&
        n.find("rcc_") == 0) continue;  // the diagnostics sensor
    size_t p = 0;
    while (p <= n.size()) {
      const size_t q = n.find('+', p);
      const std::string c = n.substr(p, q == std::string::npos ? std::string::npos : q - p);
      if (c != "_") names.push_back(c);
      if (q == std::string::npos) break;
      p = q + 1;
    }
  }
  std::vector<const char*> cn;
  for (auto& s : names) cn.push_back(s.c_str());
  static mic_sampler s;
  if (mic_sampler_init(&s, m, cn.data(), static_cast<int>(cn.size()), 1, err, sizeof err) != 0) {
    std::fprintf(stderr, "mic_plant_bench: %s\n", err);
    return 2;
  }
  for (int a = 0; a < m->nu; ++a) d->ctrl[a] = 0.3 * m->actuator_ctrlrange[2 * a + 1];
  // the node's rule (PlantNode::step_to): the step of plant time t is llround(t / dt)
  auto step_of_cycle = [&](int k) { return static_cast<long long>(std::llround(k / rate / m->opt.timestep)); };
  const double steps = static_cast<double>(step_of_cycle(cycles)) / cycles;
  std::vector<double> out(cn.size()), us(static_cast<size_t>(cycles));
  timespec w0{}, w1{};
  clock_gettime(CLOCK_MONOTONIC, &w0);
  for (int k = 0; k < cycles; ++k) {
    const long long c0 = cpu_ns();
    m->opt.disableflags |= mjDSBL_SENSOR;
    for (long long i = step_of_cycle(k); i < step_of_cycle(k + 1); ++i) mj_step(m, d);
    m->opt.disableflags &= ~mjDSBL_SENSOR;
    mj_forward(m, d);
    mic_sampler_sample(&s, m, d, out.data());
    us[static_cast<size_t>(k)] = static_cast<double>(cpu_ns() - c0) * 1e-3;
  }
  clock_gettime(CLOCK_MONOTONIC, &w1);
  std::vector<double> sorted = us;
  std::sort(sorted.begin(), sorted.end());
  auto q = [&](double f) { return sorted[std::min(sorted.size() - 1, static_cast<size_t>(f * static_cast<double>(sorted.size())))]; };
  std::printf("{\"cycles\": %d, \"steps_per_cycle\": %g, \"signals\": %zu, \"cpu_us\": {\"median\": %.2f, \"p99\": %.2f, "
              "\"max\": %.2f}, \"wall_s\": %.4f, \"final_x0\": %.6f}\n",
              cycles, steps, cn.size(), q(0.5), q(0.99), sorted.back(),
              static_cast<double>(w1.tv_sec - w0.tv_sec) + 1e-9 * static_cast<double>(w1.tv_nsec - w0.tv_nsec), d->qpos[0]);
  mj_deleteData(d);
  mj_deleteModel(m);
  return 0;
}

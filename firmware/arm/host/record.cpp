// mic_replay_record SCENARIO.toml OUT.bin [SECONDS]: records the measurements
// of a closed loop of Controller<double> (1 kHz) with the core's test plant
// (firmware/core/tests/plant.hpp: the controller's own model as the robot,
// the object as a free planar body, ideal force transmission, RK4 with 10
// substeps, zero-order hold) and the scenario's wall ([obstacle] x_m,
// stiffness_N_per_m: a unilateral spring on grasp point 2, the object's right
// edge, or on its CM, by contact_point, as in mic_sffr). The replay harness feeds these records to the controller on
// the host and on the target (format: harness/replay_format.hpp).
#include <cstdio>
#include <cstdlib>
#include <string>

#include "plant.hpp"
#include "replay_format.hpp"

namespace {

void put(FILE* f, double v) { std::fwrite(&v, sizeof v, 1, f); }

}  // namespace

int main(int argc, char** argv) {
  using namespace mic;
  using namespace mic::test;
  if (argc < 3 || argc > 4) {
    std::fprintf(stderr, "usage: mic_replay_record SCENARIO.toml OUT.bin [SECONDS]\n");
    return 2;
  }
  const ScenarioResult sc = load_scenario(argv[1]);
  if (!sc.ok) {
    std::fprintf(stderr, "%s\n", sc.error.c_str());
    return 1;
  }
  const double seconds = argc == 4 ? std::atof(argv[3]) : sc.duration_s;
  if (!(seconds > 0)) {
    std::fprintf(stderr, "mic_replay_record: SECONDS must be > 0 (or the scenario's duration_s)\n");
    return 2;
  }
  const double xw = sc.obstacle.x_m, kw = sc.obstacle.stiffness_N_per_m;
  const bool at_cm = sc.obstacle.at_cm;
  const ControllerConfig& cfg = sc.config;
  TestPlant plant(cfg);
  PlantState s = plant.initial(cfg);
  // The wall acts on grasp point 2, the object's right grasp edge, or on the CM
  // (obstacle.contact_point; the mic.forces plugin's wall_site).
  const Vec2<double> grasp = at_cm ? Vec2<double>::Zero() : Vec2<double>(plant.obj.grasp[1]);
  plant.contact = [xw, kw, grasp](const PlantState& st) {
    const Vec2<double> edge = st.y.head<2>() + rot2(st.y(2)) * grasp;
    const double pen = edge.x() - xw;
    Vec3<double> f = Vec3<double>::Zero();
    if (pen > 0) {
      f(0) = -kw * pen;
      f(2) = cross2<double>(edge - st.y.head<2>(), f.head<2>());
    }
    return f;
  };
  static Controller<double> ctl;
  if (const char* err = ctl.configure(cfg)) {
    std::fprintf(stderr, "configure: %s\n", err);
    return 1;
  }
  const double period = 1.0 / cfg.rate_Hz;
  const int n = plant.model.nq;
  const int cycles = static_cast<int>(seconds * cfg.rate_Hz + 0.5);
  FILE* f = std::fopen(argv[2], "wb");
  if (!f) {
    std::perror(argv[2]);
    return 1;
  }
  const replay::Header h{replay::kMeasMagic, replay::kVersion, static_cast<std::uint32_t>(cycles),
                         static_cast<std::uint32_t>(n), static_cast<std::uint32_t>(plant.model.n_manip), 0};
  std::fwrite(&h, sizeof h, 1, f);
  PlantInput u;
  u.Q.setZero(n);
  double peak = 0;
  int safe = 0;
  int first_safe = -1;
  const char* safe_reason = "none";
  for (int k = 0; k < cycles; ++k) {
    const Measurements<double> m = measure<double>(s, u, plant.model.n_manip);
    put(f, s.t);
    put(f, period);
    for (double v : m.base_pose) put(f, v);
    for (double v : m.base_rate) put(f, v);
    for (int j = 0; j < n - 3; ++j) put(f, m.joint_angle[static_cast<std::size_t>(j)]);
    for (int j = 0; j < n - 3; ++j) put(f, m.joint_rate[static_cast<std::size_t>(j)]);
    for (double v : m.object_pose) put(f, v);
    for (double v : m.object_rate) put(f, v);
    for (int e = 0; e < plant.model.n_manip; ++e)
      for (double v : m.ee_force[static_cast<std::size_t>(e)]) put(f, v);
    const Output<double> o = ctl.step(m, s.t, period);
    safe += o.mode == Mode::kSafe;
    if (o.mode == Mode::kSafe && first_safe < 0) {
      first_safe = k;
      safe_reason = mic::to_string(o.mode_reason);
    }
    u = input_from(o, s, n);
    for (int j = 0; j < 10; ++j) plant.rk4(s, period / 10, [&](const PlantState&) { return u; });
    peak = std::min(peak, plant.contact(s)(0));
  }
  if (std::fclose(f) != 0) {
    std::perror(argv[2]);
    return 1;
  }
  std::printf("mic_replay_record: %d cycles of '%s' -> %s; wall x = %.3f m, k = %.3g N/m, peak contact %.1f N, "
              "safe cycles %d (from cycle %d, %s), final object x %.4f m\n",
              cycles, sc.name.c_str(), argv[2], xw, kw, peak, safe, first_safe, safe_reason, s.y(0));
  return 0;
}

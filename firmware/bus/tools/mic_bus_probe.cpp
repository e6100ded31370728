// mic_bus_probe: test traffic on any transport of the bus seam.
//
//   mic_bus_probe [--bus SPEC] tx --cycles N [--period-us P]
//       per cycle k = 1..N: SYNC (Cycle k, RUN, lockstep, 1 ms) then
//       CMD_ACTUATORS (Cycle k, BaseFx_N = 0.001 k, BaseFy_N = -0.002 k,
//       BaseTau_Nm = 0.001 k, TauTh11..31_Nm = 0.5, -0.5, 1.25, -1.25, 0.01 k);
//       one HB_CONTROLLER (RUN) first. Summary JSON on stdout at the end.
//   mic_bus_probe [--bus SPEC] rx [--count N] [--timeout-s T]
//       receive, E2E-check, unpack with the generated codec; one JSON line per
//       frame ({"id":..,"result":"ok",...} with decoded fields of the sensor
//       frames), then a summary line with E2E counts by kind and driver stats.
//       Stops after N accepted frames or T seconds.
//   mic_bus_probe [--bus SPEC] garbage --count N
//       N datagrams of non-msgpack bytes (udp transport only).
// Exit status: 0 ok, 1 usage, 2 cannot open the bus, 3 rx got fewer than --count.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>

#include "mic/bus/codec.hpp"
#include "mic/bus/factory.hpp"
#include "mic/bus/udp_multicast_driver.hpp"

using namespace mic::bus;
namespace db = mic::can::db;

namespace {

void print_driver_stats(const Driver& d) {
  const DriverStats& s = d.stats();
  std::printf("\"driver\": {\"name\": \"%s\", \"tx_frames\": %llu, \"tx_errors\": %llu, \"rx_frames\": %llu, "
              "\"rx_malformed\": %llu, \"rx_own\": %llu, \"rx_unsupported\": %llu, \"rx_errors\": %llu}",
              d.name(), static_cast<unsigned long long>(s.tx_frames), static_cast<unsigned long long>(s.tx_errors),
              static_cast<unsigned long long>(s.rx_frames), static_cast<unsigned long long>(s.rx_malformed),
              static_cast<unsigned long long>(s.rx_own), static_cast<unsigned long long>(s.rx_unsupported),
              static_cast<unsigned long long>(s.rx_errors));
}

int run_tx(Driver& d, long cycles, long period_us) {
  E2EProtector prot;
  Frame f;
  mic_hb_controller_t hb{};
  hb.state = 1;
  if (!pack_frame(f, db::hb_controller::kId, hb, mic_hb_controller_pack, prot) || d.send(f) != Status::kOk) {
    std::fprintf(stderr, "mic_bus_probe: send HB_CONTROLLER failed\n");
  }
  std::int64_t next = monotonic_ns();
  long failed = 0;
  for (long k = 1; k <= cycles; ++k) {
    const double kd = static_cast<double>(k);
    mic_sync_t s{};
    s.mode = 1;
    s.lockstep = 1;
    s.cycle = static_cast<std::uint32_t>(k);
    s.period_s = mic_sync_period_s_encode(0.001);
    if (!pack_frame(f, db::sync::kId, s, mic_sync_pack, prot) || d.send(f) != Status::kOk) ++failed;
    mic_cmd_actuators_t c{};
    bool sat = false;
    c.cycle = static_cast<std::uint32_t>(k);
    c.base_fx_n = mic_cmd_actuators_base_fx_n_encode(saturate(0.001 * kd, db::cmd_actuators::kBaseFx_N, sat));
    c.base_fy_n = mic_cmd_actuators_base_fy_n_encode(saturate(-0.002 * kd, db::cmd_actuators::kBaseFy_N, sat));
    c.base_tau_nm = mic_cmd_actuators_base_tau_nm_encode(saturate(0.001 * kd, db::cmd_actuators::kBaseTau_Nm, sat));
    c.tau_th11_nm = mic_cmd_actuators_tau_th11_nm_encode(0.5);
    c.tau_th12_nm = mic_cmd_actuators_tau_th12_nm_encode(-0.5);
    c.tau_th21_nm = mic_cmd_actuators_tau_th21_nm_encode(1.25);
    c.tau_th22_nm = mic_cmd_actuators_tau_th22_nm_encode(-1.25);
    c.tau_th31_nm = mic_cmd_actuators_tau_th31_nm_encode(saturate(0.01 * kd, db::cmd_actuators::kTauTh31_Nm, sat));
    if (!pack_frame(f, db::cmd_actuators::kId, c, mic_cmd_actuators_pack, prot) || d.send(f) != Status::kOk) ++failed;
    next += period_us * 1000;
    timespec ts{static_cast<time_t>(next / 1000000000LL), static_cast<long>(next % 1000000000LL)};
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
  }
  std::printf("{\"summary\": {\"cycles\": %ld, \"send_failures\": %ld, ", cycles, failed);
  print_driver_stats(d);
  std::printf("}}\n");
  return failed == 0 ? 0 : 4;
}

int run_rx(Driver& d, long count, double timeout_s) {
  E2EMonitor mon;
  const std::int64_t end = monotonic_ns() + static_cast<std::int64_t>(timeout_s * 1e9);
  long accepted = 0;
  Frame f;
  while (accepted < count && d.receive(f, end) == Status::kOk) {
    int idx = -1;
    const E2EResult r = mon.check(f, &idx);
    std::printf("{\"id\": %u, \"len\": %u, \"result\": \"%s\"", f.id, f.len, to_string(r));
    if (r == E2EResult::kOk) {
      ++accepted;
      std::printf(", \"counter\": %u", f.data[2]);
      if (f.id == db::sensor_nav::kId) {
        mic_sensor_nav_t m{};
        mic_sensor_nav_unpack(&m, f.data.data(), f.len);
        std::printf(", \"Cycle\": %u, \"SampleTime_s\": %.9g, \"BaseX_m\": %.9g, \"ObjX_m\": %.9g, \"ObjVx_m_per_s\": %.9g, \"Saturated\": %u",
                    m.cycle, mic_sensor_nav_sample_time_s_decode(m.sample_time_s), mic_sensor_nav_base_x_m_decode(m.base_x_m),
                    mic_sensor_nav_obj_x_m_decode(m.obj_x_m), mic_sensor_nav_obj_vx_m_per_s_decode(m.obj_vx_m_per_s), m.saturated);
      } else if (f.id == db::sensor_arms::kId) {
        mic_sensor_arms_t m{};
        mic_sensor_arms_unpack(&m, f.data.data(), f.len);
        std::printf(", \"Cycle\": %u, \"Th11_rad\": %.9g, \"Th22_rad\": %.9g, \"Ee2Fx_N\": %.9g, \"Ee2Nz_Nm\": %.9g",
                    m.cycle, mic_sensor_arms_th11_rad_decode(m.th11_rad), mic_sensor_arms_th22_rad_decode(m.th22_rad),
                    mic_sensor_arms_ee2_fx_n_decode(m.ee2_fx_n), mic_sensor_arms_ee2_nz_nm_decode(m.ee2_nz_nm));
      } else if (f.id == db::hb_plant::kId) {
        mic_hb_plant_t m{};
        mic_hb_plant_unpack(&m, f.data.data(), f.len);
        std::printf(", \"State\": %u, \"CommandTimeout\": %u", m.state, m.command_timeout);
      }
    }
    std::printf("}\n");
  }
  std::printf("{\"summary\": {\"accepted\": %ld, \"e2e\": {", accepted);
  for (std::size_t k = 0; k < kE2EResultCount; ++k) {
    std::printf("%s\"%s\": %llu", k ? ", " : "", to_string(static_cast<E2EResult>(k)),
                static_cast<unsigned long long>(mon.total(static_cast<E2EResult>(k))));
  }
  std::printf("}, \"gap\": %llu, ", static_cast<unsigned long long>(mon.total_gap()));
  print_driver_stats(d);
  std::printf("}}\n");
  std::fflush(stdout);
  return accepted >= count ? 0 : 3;
}

int run_garbage(Driver& d, long count) {
  auto* udp = dynamic_cast<UdpMulticastDriver*>(&d);
  if (udp == nullptr) {
    std::fprintf(stderr, "mic_bus_probe: garbage needs the udp transport\n");
    return 1;
  }
  std::uint8_t junk[40];
  for (long k = 0; k < count; ++k) {
    for (std::size_t i = 0; i < sizeof junk; ++i) junk[i] = static_cast<std::uint8_t>(0xc1 + k + static_cast<long>(i));
    junk[0] = 0xc1;  // never used in msgpack
    udp->send_raw(junk, sizeof junk);
  }
  std::printf("{\"summary\": {\"garbage_sent\": %ld}}\n", count);
  return 0;
}

[[noreturn]] void usage() {
  std::fprintf(stderr, "usage: mic_bus_probe [--bus SPEC] tx --cycles N [--period-us P] | rx [--count N] [--timeout-s T] | garbage --count N\n%s\n",
               kBusSpecHelp);
  std::exit(1);
}

}  // namespace

int main(int argc, char** argv) {
  std::string bus = "auto", mode;
  long cycles = 10, period_us = 1000, count = 1000000;
  double timeout_s = 5.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* { if (i + 1 >= argc) usage(); return argv[++i]; };
    if (a == "--bus") bus = next();
    else if (a == "--cycles") cycles = std::atol(next());
    else if (a == "--period-us") period_us = std::atol(next());
    else if (a == "--count") count = std::atol(next());
    else if (a == "--timeout-s") timeout_s = std::atof(next());
    else if (a == "tx" || a == "rx" || a == "garbage") mode = a;
    else usage();
  }
  if (mode.empty()) usage();
  std::string err;
  auto d = open_driver(bus, err);
  if (!d) {
    std::fprintf(stderr, "mic_bus_probe: %s\n", err.c_str());
    return 2;
  }
  std::fprintf(stderr, "mic_bus_probe: %s on %s\n", mode.c_str(), d->name());
  if (mode == "tx") return run_tx(*d, cycles, period_us);
  if (mode == "rx") return run_rx(*d, count, timeout_s);
  return run_garbage(*d, count);
}

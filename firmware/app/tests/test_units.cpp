// The small units of the application, each against the rule it implements:
//  - ReleaseGrid: releases on the absolute grid t0 + r T; an overrun skips the
//    missed releases and lands on the grid again (never "previous wake + T");
//  - DurationHistogram: quantiles of a known sample set (1 us bins);
//  - Seqlock: a reader never sees a torn snapshot while the writer runs;
//  - mode tables: core Mode -> NodeState (mic.dbc) and LCM MODE_* (they differ);
//  - frames: a sensor frame decodes into the Measurements slots of the q order;
//    commands clamp into the DBC range;
//  - options: contract defaults, and one-line errors naming the flag.
#include <gtest/gtest.h>

#include <thread>

#include "mic/app/frames.hpp"
#include "mic/app/modes.hpp"
#include "mic/app/options.hpp"
#include "mic/app/seqlock.hpp"
#include "mic/app/status.hpp"
#include "mic/app/timing.hpp"
#include "mic/scenario.hpp"

namespace mic::app {
namespace {

TEST(ReleaseGrid, NextReleaseStaysOnTheAbsoluteGrid) {
  const ReleaseGrid g{1'000'000'000, 1'000'000};
  EXPECT_EQ(g.release_ns(0), 1'000'000'000);
  EXPECT_EQ(g.release_ns(7), 1'007'000'000);
  EXPECT_EQ(g.next_release(3, g.release_ns(3) + 400'000), 4u) << "in time: the next release";
  EXPECT_EQ(g.next_release(3, g.release_ns(4)), 4u) << "ending exactly at the next release is no overrun";
  EXPECT_EQ(g.next_release(3, g.release_ns(4) + 1), 5u) << "overrun: release 4 is skipped";
  EXPECT_EQ(g.next_release(3, g.release_ns(6) + 999'999), 7u) << "2.99 periods late: releases 4..6 skipped";
}

TEST(DurationHistogram, QuantilesOfAKnownSet) {
  DurationHistogram h;
  EXPECT_EQ(h.quantile_us(0.5), -1.0);
  for (int i = 0; i < 100; ++i) h.add(i * 1000 + 500);  // 0.5 us .. 99.5 us, one per 1 us bin
  EXPECT_EQ(h.count(), 100u);
  EXPECT_EQ(h.quantile_us(0.5), 50.0);   // 50 samples are < 50 us
  EXPECT_EQ(h.quantile_us(0.99), 99.0);
  EXPECT_EQ(h.quantile_us(1.0), 100.0);
  EXPECT_EQ(h.max_ns(), 99'500);
  EXPECT_NEAR(h.mean_us(), 50.0, 1e-9);
  h.add(-5);          // negative lateness (early wake) -> bin 0
  h.add(10'000'000);  // 10 ms -> overflow bin, reported as the max
  EXPECT_EQ(h.quantile_us(1.0), 10'000.0);
}

struct Pair {
  std::uint64_t a, b;  // the writer keeps b == ~a
};

TEST(Seqlock, ReaderNeverSeesATornSnapshot) {
  // The writer keeps writing until the reader has made 1000 successful reads while it wrote
  // (at least 2e6 writes): on a loaded 2-core machine the reader may otherwise not be scheduled
  // before the writer is done, and the test would check nothing concurrent.
  Seqlock<Pair> s;
  Pair p{};
  EXPECT_FALSE(s.read(p));
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> reads{0};
  std::uint64_t written = 0;
  std::thread w([&] {
    for (std::uint64_t i = 1; i <= 2'000'000 || reads.load(std::memory_order_relaxed) < 1000; ++i) {
      s.write(Pair{i, ~i});
      written = i;
    }
    done = true;
  });
  std::uint64_t last = 0;
  while (!done) {
    if (s.read(p)) {
      ASSERT_EQ(p.b, ~p.a) << "torn read";
      ASSERT_GE(p.a, last) << "snapshots go forward";
      last = p.a;
      reads.fetch_add(1, std::memory_order_relaxed);
    }
  }
  w.join();
  EXPECT_GE(reads.load(), 1000u);
  ASSERT_TRUE(s.read(p));
  EXPECT_EQ(p.a, written);
  EXPECT_EQ(s.writes(), written);
}

TEST(Modes, CoreModeToBusNodeStateAndTelemetryMode) {
  using S = mic_lcm::controller_status_t;
  EXPECT_EQ(static_cast<int>(to_node_state(Mode::kInit)), 0);  // mic.dbc VAL_TABLE_ NodeState
  EXPECT_EQ(static_cast<int>(to_node_state(Mode::kRun)), 1);
  EXPECT_EQ(static_cast<int>(to_node_state(Mode::kHold)), 2);
  EXPECT_EQ(static_cast<int>(to_node_state(Mode::kSafe)), 3);
  EXPECT_EQ(static_cast<int>(NodeState::kFault), 4);
  EXPECT_EQ(static_cast<int>(NodeState::kStopped), 5);
  // one numbering: the LCM MODE_* are the DBC NodeState numbers (FAULT 4, STOPPED 5 too)
  EXPECT_EQ(S::MODE_FAULT, static_cast<int>(NodeState::kFault));
  EXPECT_EQ(S::MODE_STOPPED, static_cast<int>(NodeState::kStopped));
  for (Mode m : {Mode::kInit, Mode::kRun, Mode::kHold, Mode::kSafe})
    EXPECT_EQ(static_cast<int>(to_lcm_mode(m)), static_cast<int>(to_node_state(m)));
  EXPECT_EQ(to_lcm_mode(Mode::kRun), S::MODE_RUN);
  EXPECT_EQ(to_lcm_mode(Mode::kSafe), S::MODE_SAFE);
  EXPECT_EQ(to_lcm_reason(Reason::kSensorMissing, LossCause::kStale, false), S::REASON_SENSOR_STALE);
  EXPECT_EQ(to_lcm_reason(Reason::kSensorLossPersistent, LossCause::kPeerLost, false), S::REASON_PEER_LOST);
  EXPECT_EQ(to_lcm_reason(Reason::kSensorMissing, LossCause::kE2e, false), S::REASON_E2E);
  EXPECT_EQ(to_lcm_reason(Reason::kSensorsValid, LossCause::kNone, true), S::REASON_RECOVERED);
  EXPECT_EQ(to_lcm_reason(Reason::kSensorsValid, LossCause::kNone, false), S::REASON_NONE);
  EXPECT_EQ(to_lcm_reason(Reason::kConfigured, LossCause::kNone, false), S::REASON_STARTUP);
}

TEST(Frames, SensorFramesFillTheMeasurementSlotsInQOrder) {
  mic_sensor_arms_t a{};
  a.th11_rad = mic_sensor_arms_th11_rad_encode(2.7);
  a.th22_rad = mic_sensor_arms_th22_rad_encode(2.5);
  a.th31_rad = mic_sensor_arms_th31_rad_encode(-0.125);
  a.d_th21_rad_per_s = mic_sensor_arms_d_th21_rad_per_s_encode(0.5);
  a.ee2_fx_n = mic_sensor_arms_ee2_fx_n_encode(-12.345);
  a.ee1_nz_nm = mic_sensor_arms_ee1_nz_nm_encode(0.0042);
  Measurements<double> m;
  apply_arms(a, m);
  EXPECT_DOUBLE_EQ(m.joint_angle[0], 2.7);
  EXPECT_DOUBLE_EQ(m.joint_angle[3], 2.5);
  EXPECT_DOUBLE_EQ(m.joint_angle[4], -0.125);
  EXPECT_DOUBLE_EQ(m.joint_rate[2], 0.5);
  EXPECT_DOUBLE_EQ(m.ee_force[1][0], -12.345);
  EXPECT_DOUBLE_EQ(m.ee_force[0][2], 0.0042);
  EXPECT_TRUE(m.joint_status.ok() && m.ee_force_status[0].ok() && m.ee_force_status[1].ok());
  EXPECT_FALSE(m.base_pose_status.ok()) << "NAV groups untouched by ARMS";
  mic_sensor_nav_t n{};
  n.obj_x_m = mic_sensor_nav_obj_x_m_encode(-0.1791);
  n.base_psi_rad = mic_sensor_nav_base_psi_rad_encode(0.25);
  n.obj_omega_rad_per_s = mic_sensor_nav_obj_omega_rad_per_s_encode(-0.001);
  apply_nav(n, m);
  EXPECT_DOUBLE_EQ(m.object_pose[0], -0.1791);
  EXPECT_DOUBLE_EQ(m.base_pose[2], 0.25);
  EXPECT_DOUBLE_EQ(m.object_rate[2], -0.001);
  EXPECT_TRUE(m.base_pose_status.ok() && m.object_rate_status.ok());
  invalidate(m);
  EXPECT_FALSE(m.base_pose_status.ok() || m.joint_status.ok() || m.ee_force_status[1].ok());
}

TEST(Frames, CommandClampsIntoTheDbcRangeAndFlagsIt) {
  Output<double> o;
  o.base_force_body_N = {12.5, -3.25};
  o.joint_torque_Nm[4] = 1.0e4;  // beyond +-8388.607 N m of the DBC
  mic_cmd_actuators_t c{};
  EXPECT_TRUE(make_command(o, 77u, c));
  EXPECT_EQ(c.cycle, 77u);
  EXPECT_EQ(c.base_fx_n, 12500);  // 1e-3 N per bit
  EXPECT_EQ(c.base_fy_n, -3250);
  EXPECT_EQ(c.tau_th31_nm, 8388607);
  o.joint_torque_Nm[4] = 70.0;
  EXPECT_FALSE(make_command(o, 78u, c));
}

TEST(Frames, LimitsAreLoweredToTheDbcRange) {
  // A scenario limit beyond what CMD_ACTUATORS carries becomes the DBC's range (the
  // controller clips there and sets its saturation bit; the bus never clips silently);
  // a limit inside the range is kept.
  ControllerConfig cfg;
  cfg.thrust_limit_N = {1.0e5, 100.0};
  cfg.base_torque_limit_Nm = 2.0e4;
  cfg.n_appendages = 2;
  cfg.appendage[0].n_joints = 2;
  cfg.appendage[0].joint_torque_limit_Nm = {70.0, 1.0e6};
  cfg.appendage[1].n_joints = 3;
  cfg.appendage[1].joint_torque_limit_Nm = {9000.0, 70.0, 8388.0};
  limit_to_bus(cfg);
  const double r = -db::cmd_actuators::kBaseFx_N.min < db::cmd_actuators::kBaseFx_N.max
                       ? -db::cmd_actuators::kBaseFx_N.min
                       : db::cmd_actuators::kBaseFx_N.max;
  EXPECT_DOUBLE_EQ(cfg.thrust_limit_N[0], r);
  EXPECT_DOUBLE_EQ(cfg.thrust_limit_N[1], 100.0);
  EXPECT_DOUBLE_EQ(cfg.base_torque_limit_Nm, db::cmd_actuators::kBaseTau_Nm.max);
  EXPECT_DOUBLE_EQ(cfg.appendage[0].joint_torque_limit_Nm[0], 70.0);
  EXPECT_DOUBLE_EQ(cfg.appendage[0].joint_torque_limit_Nm[1], db::cmd_actuators::kTauTh12_Nm.max);
  EXPECT_DOUBLE_EQ(cfg.appendage[1].joint_torque_limit_Nm[0], db::cmd_actuators::kTauTh21_Nm.max);
  EXPECT_DOUBLE_EQ(cfg.appendage[1].joint_torque_limit_Nm[1], 70.0);
  EXPECT_DOUBLE_EQ(cfg.appendage[1].joint_torque_limit_Nm[2], 8388.0);
  // the limited value survives encoding unclipped
  Output<double> o;
  o.base_force_body_N = {cfg.thrust_limit_N[0], -cfg.thrust_limit_N[0]};
  mic_cmd_actuators_t c{};
  EXPECT_FALSE(make_command(o, 1u, c));
}

TEST(Frames, HeartbeatFaultBitsAreTheDbcBitsOfTheSameName) {
  // FaultBit i and the HB_CONTROLLER signal of the same name are one bit: set one
  // fault at a time and only that signal reads 1 (and the DBC's MicField index is i).
  const std::uint32_t bits[] = {kFaultSensorMissing, kFaultSensorStale,    kFaultE2eError,   kFaultOverrun,
                                kFaultCommandLimited, kFaultBusError,      kFaultConfigError, kFaultTelemetryDropped};
  for (std::uint32_t b : bits) {
    const mic_hb_controller_t h = make_heartbeat(NodeState::kRun, b, 70000u);
    const unsigned set = h.sensor_missing + h.sensor_stale + h.e2e_error + h.overrun + h.command_limited +
                         h.bus_error + h.config_error + h.telemetry_dropped;
    EXPECT_EQ(set, 1u) << "fault 0x" << std::hex << b;
    EXPECT_EQ(h.e2e_rejects, 65535u) << "the reject count saturates at its 16 bits";
  }
  EXPECT_EQ(make_heartbeat(NodeState::kRun, kFaultOverrun, 0).overrun, 1u);
  EXPECT_EQ(make_heartbeat(NodeState::kRun, kFaultTelemetryDropped, 0).telemetry_dropped, 1u);
  EXPECT_EQ(kFaultE2eError, 1u << db::hb_controller::kIndexE2eError);
  EXPECT_EQ(make_heartbeat(NodeState::kRun, ~kFaultBusError, 0).bus_error, 0u);
}

TEST(Frames, ScenarioThatDoesNotFitTheBusIsNamedWithBothCounts) {
  // The paper's robot without its antenna: 4 joints where the bus carries 5.
  ScenarioResult sc = load_scenario(MIC_SCENARIO_DIR "/fig4_mdes_1.toml");
  ASSERT_TRUE(sc.ok) << sc.error;
  ASSERT_EQ(sc.config.n_appendages, 3);
  sc.config.n_appendages = 2;
  Controller<double> ctl;
  ASSERT_EQ(ctl.configure(sc.config), nullptr);
  const char* e = check_fits_bus(ctl);
  ASSERT_NE(e, nullptr);
  EXPECT_NE(std::string(e).find("carries 5 joints"), std::string::npos) << e;
  EXPECT_NE(std::string(e).find("the scenario has 4 joints"), std::string::npos) << e;
}

TEST(Status, LineHasTheContractFields) {
  StatusSnapshot s;
  s.t_s = 12.345;
  s.cycle = 12345;
  s.node_state = 1;
  s.ex_m = 0.01234;
  s.ey_m = -0.00012;
  s.peer_state = 1;
  char buf[256];
  format_status_line(s, 35.0, buf, sizeof buf);
  EXPECT_EQ(std::string(buf),
            "status t=12.345 cycle=12345 mode=run ex=+0.01234 ey=-0.00012 overruns=0 missed=0 e2e=0 "
            "late_p99_us=35 stale=0 plant=run\n");
}

TEST(Options, DefaultsOfTheContractAndErrorsNamingTheFlag) {
  Options o;
  const char* ok[] = {"mic_controller", "--scenario", "x.toml"};
  EXPECT_EQ(parse_options(3, ok, o), "");
  EXPECT_EQ(o.bus, "auto");
  EXPECT_FALSE(o.lockstep);
  // the one default of lcm_types/channels.txt, and it keeps every packet on the host
  EXPECT_EQ(o.lcm_url, mic_lcm::kDefaultUrl);
  EXPECT_NE(o.lcm_url.find("ttl=0"), std::string::npos);
  EXPECT_DOUBLE_EQ(o.sensor_deadline_frac, 0.6);
  EXPECT_DOUBLE_EQ(o.lockstep_timeout_s, 2.0);
  EXPECT_DOUBLE_EQ(o.status_period_s, 0.2);
  EXPECT_EQ(o.priority, 80);
  EXPECT_TRUE(o.rt);
  const char* full[] = {"m", "--scenario", "s", "--bus", "udp", "--mode", "lockstep", "--duration", "1.5",
                        "--rate-hz", "500", "--no-rt", "--priority", "42", "--sensor-deadline-frac", "0.5"};
  Options f;
  EXPECT_EQ(parse_options(16, full, f), "");
  EXPECT_TRUE(f.lockstep);
  EXPECT_DOUBLE_EQ(f.duration_s, 1.5);
  EXPECT_DOUBLE_EQ(f.rate_hz, 500.0);
  EXPECT_FALSE(f.rt);
  EXPECT_EQ(f.priority, 42);
  const auto err = [](std::vector<const char*> v) {
    Options x;
    v.insert(v.begin(), "m");
    return parse_options(static_cast<int>(v.size()), v.data(), x);
  };
  EXPECT_NE(err({"--bus", "udp"}).find("--scenario"), std::string::npos);
  EXPECT_NE(err({"--scenario", "s", "--mode", "fast"}).find("--mode"), std::string::npos);
  EXPECT_NE(err({"--scenario", "s", "--rate-hz", "-1"}).find("--rate-hz"), std::string::npos);
  EXPECT_NE(err({"--scenario", "s", "--duration", "abc"}).find("--duration"), std::string::npos);
  EXPECT_NE(err({"--scenario", "s", "--priority", "120"}).find("--priority"), std::string::npos);
  EXPECT_NE(err({"--scenario", "s", "--bogus"}).find("--bogus"), std::string::npos);
  EXPECT_NE(err({"--scenario"}).find("missing value"), std::string::npos);
  EXPECT_EQ(resolve_scenario_path("fig4_mdes_1", MIC_SCENARIO_DIR), MIC_SCENARIO_DIR "/fig4_mdes_1.toml");
  EXPECT_EQ(resolve_scenario_path("no_such", MIC_SCENARIO_DIR), "no_such");
}

}  // namespace
}  // namespace mic::app

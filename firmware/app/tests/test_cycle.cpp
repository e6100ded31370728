// ControlCycle against the scripted fake plant (tests/fake_plant.hpp). Each
// test names the contract rule it checks (docs/cycle-contract.md):
//  - one SYNC and one CMD_ACTUATORS per cycle, both with Cycle = k; fresh sets -> run;
//  - missing sets -> hold from hold_after, safe from safe_after_missed_cycles,
//    counted as sensor timeouts; a complete set afterwards -> run again (recovery);
//  - a valid sensor frame of another cycle is stale: counted, never used;
//  - a CRC error is rejected and counted by kind, and the following frame of
//    that message is rejected as a skipped counter (profile 5, delta 1 only);
//  - heartbeats on k % 100 == 0 with the fault bits latched since the previous one;
//    the plant is lost after 3 heartbeat periods without HB_PLANT;
//  - no heap allocation inside run().
#include <gtest/gtest.h>

#include <memory>

#include "alloc_counter.hpp"  // firmware/testing
#include "fake_plant.hpp"
#include "mic/app/cycle.hpp"
#include "mic/scenario.hpp"

namespace mic::app::test {
namespace {

using mic_lcm::controller_status_t;

struct Rig {
  ScenarioResult sc = load_scenario(MIC_SCENARIO_DIR "/fig4_mdes_1.toml");
  std::unique_ptr<Controller<double>> ctl = std::make_unique<Controller<double>>();
  std::unique_ptr<FakePlant> plant;
  std::unique_ptr<ControlCycle<double>> cycle;
  telemetry::CycleRecord rec{};
  mic_lcm::node_health_t health{};
  CycleConfig cfg;
  std::uint64_t k = 0;

  explicit Rig(bool lockstep = true) {
    EXPECT_TRUE(sc.ok) << sc.error;
    const char* err = ctl->configure(sc.config);
    EXPECT_EQ(err, nullptr) << err;
    cfg.period_s = 1.0 / sc.config.rate_Hz;
    cfg.lockstep = lockstep;
    cfg.lockstep_timeout_s = 0.002;  // the fake answers at once: an empty queue is a timeout
    plant = std::make_unique<FakePlant>(PlantState::from(sc.config), cfg.period_s);
    cycle = std::make_unique<ControlCycle<double>>(*plant, *ctl, cfg);
    size_record(rec);
  }

  CycleResult step() {
    CycleInput in;
    in.k = k;
    in.t_s = static_cast<double>(k) * cfg.period_s;
    in.dt_s = cfg.period_s;
    in.wake_ns = mic::bus::monotonic_ns();
    in.sched_ns = in.wake_ns;
    ++k;
    return cycle->run(in, rec, health);
  }

  /// The CMD_ACTUATORS frames sent so far, unpacked, in order.
  std::vector<mic_cmd_actuators_t> commands() const {
    std::vector<mic_cmd_actuators_t> v;
    for (std::size_t i = 0; i < plant->sent_count(); ++i) {
      const auto& f = plant->sent(i);
      if (f.id != db::cmd_actuators::kId) continue;
      mic_cmd_actuators_t c{};
      mic_cmd_actuators_unpack(&c, f.data.data(), f.len);
      v.push_back(c);
    }
    return v;
  }
  std::vector<std::uint32_t> ids() const {
    std::vector<std::uint32_t> v;
    for (std::size_t i = 0; i < plant->sent_count(); ++i) v.push_back(plant->sent(i).id);
    return v;
  }
};

TEST(Cycle, FreshFramesRunWithOneSyncAndOneCommandPerCycleCarryingK) {
  Rig r;
  for (int i = 0; i < 5; ++i) {
    const CycleResult res = r.step();
    EXPECT_TRUE(res.complete);
    EXPECT_EQ(r.rec.status.mode, controller_status_t::MODE_RUN);
    EXPECT_EQ(r.rec.status.cycle, i);
    EXPECT_EQ(r.rec.timing.sensor_frames_received, 2);
    EXPECT_EQ(r.rec.status.sensor_plant_utime, i * 1000);  // the fake's SampleTime = k * T
    EXPECT_GE(r.rec.timing.sync_to_last_sensor_ns, 0);
    EXPECT_EQ(r.rec.timing.wake_lateness_ns, 0) << "lockstep: lateness 0";
  }
  // Wire order per cycle: SYNC, CMD (and HB_CONTROLLER on k = 0).
  const auto ids = r.ids();
  const std::vector<std::uint32_t> want = {0x080, 0x100, 0x701, 0x080, 0x100, 0x080, 0x100,
                                           0x080, 0x100, 0x080, 0x100};
  EXPECT_EQ(ids, want);
  const auto cmds = r.commands();
  ASSERT_EQ(cmds.size(), 5u);
  for (std::uint32_t i = 0; i < 5; ++i) EXPECT_EQ(cmds[i].cycle, i);
  // The law acts (the start pose is not the desired one at t = 0 exactly): a non-zero command.
  const auto& c = cmds.back();
  EXPECT_TRUE(c.base_fx_n != 0 || c.base_fy_n != 0 || c.tau_th11_nm != 0);
  EXPECT_EQ(r.cycle->counters().sensor_timeouts, 0u);
  EXPECT_EQ(r.cycle->e2e().total_rejected(), 0u);
  EXPECT_EQ(r.plant->syncs_seen(), 5u);
}

TEST(Cycle, MissingFramesHoldThenSafeAfterNThenRecover) {
  Rig r;
  const int hold_after = r.sc.config.hold_after_missed_cycles;  // 1
  const int safe_after = r.sc.config.safe_after_missed_cycles;  // 10
  ASSERT_EQ(hold_after, 1);
  int phase_missing_from = 3, phase_back_at = 3 + safe_after + 5;
  r.plant->script = [&](std::uint32_t k) {
    const int ki = static_cast<int>(k);
    return (ki >= phase_missing_from && ki < phase_back_at) ? Answer::kNothing : Answer::kFresh;
  };
  for (int i = 0; i < 3; ++i) r.step();
  ASSERT_EQ(r.rec.status.mode, controller_status_t::MODE_RUN);
  const auto last_run_cmd = r.commands().back();
  for (int m = 1; m <= safe_after + 5; ++m) {
    const CycleResult res = r.step();
    EXPECT_FALSE(res.complete);
    EXPECT_EQ(r.rec.status.missed_sensor_cycles, std::min(m, safe_after)) << "the core stops counting in safe";
    EXPECT_EQ(r.rec.status.sensor_plant_utime, -1);
    EXPECT_EQ(r.rec.timing.sync_to_last_sensor_ns, -1);
    if (m < safe_after) {
      EXPECT_EQ(r.rec.status.mode, controller_status_t::MODE_HOLD) << "missed " << m;
      const auto c = r.commands().back();  // hold: the last run command repeated
      EXPECT_EQ(c.base_fx_n, last_run_cmd.base_fx_n);
      EXPECT_EQ(c.tau_th22_nm, last_run_cmd.tau_th22_nm);
      EXPECT_EQ(r.rec.status.mode_reason, controller_status_t::REASON_SENSOR_MISSING);
    } else {
      EXPECT_EQ(r.rec.status.mode, controller_status_t::MODE_SAFE) << "missed " << m;
      const auto c = r.commands().back();  // safe: zero thrust and base torque
      EXPECT_EQ(c.base_fx_n, 0);
      EXPECT_EQ(c.base_fy_n, 0);
      EXPECT_EQ(c.base_tau_nm, 0);
    }
  }
  EXPECT_EQ(r.cycle->counters().sensor_timeouts, static_cast<std::uint64_t>(safe_after + 5));
  EXPECT_EQ(r.rec.timing.sensor_timeouts_total, safe_after + 5);
  // Data returns: run again in the same cycle, reason RECOVERED.
  const CycleResult res = r.step();
  EXPECT_TRUE(res.complete);
  EXPECT_EQ(r.rec.status.mode, controller_status_t::MODE_RUN);
  EXPECT_EQ(r.rec.status.mode_reason, controller_status_t::REASON_RECOVERED);
  EXPECT_EQ(r.cycle->counters().recoveries, 1u);
  for (int i = 0; i < 3; ++i) r.step();
  EXPECT_EQ(r.rec.status.mode, controller_status_t::MODE_RUN);
  EXPECT_EQ(r.rec.status.missed_sensor_cycles, 0);
  const auto cmds = r.commands();
  for (std::size_t i = 0; i < cmds.size(); ++i) EXPECT_EQ(cmds[i].cycle, i) << "one command per cycle, Cycle = k";
}

TEST(Cycle, StaleFramesAreCountedAndNotUsed) {
  Rig r;
  r.plant->script = [](std::uint32_t k) { return (k == 2 || k == 3) ? Answer::kStale : Answer::kFresh; };
  r.step();
  r.step();
  r.step();  // k = 2: both frames answer SYNC 1
  EXPECT_EQ(r.rec.timing.stale_frames_total, 2);
  EXPECT_EQ(r.rec.timing.sensor_frames_received, 0);
  EXPECT_EQ(r.rec.status.mode, controller_status_t::MODE_HOLD);
  EXPECT_EQ(r.rec.status.mode_reason, controller_status_t::REASON_SENSOR_STALE);
  r.step();
  EXPECT_EQ(r.rec.timing.stale_frames_total, 4);
  r.step();  // fresh again
  EXPECT_EQ(r.rec.status.mode, controller_status_t::MODE_RUN);
  EXPECT_EQ(r.rec.status.mode_reason, controller_status_t::REASON_RECOVERED);
  EXPECT_EQ(r.cycle->counters().sensor_timeouts, 2u);
  EXPECT_EQ(r.cycle->e2e().total(mic::bus::E2EResult::kStale), 4u);
  EXPECT_EQ(r.cycle->e2e().total_rejected(), 4u) << "stale frames fail the freshness check only";
}

TEST(Cycle, BadCrcIsRejectedCountedAndTheNextFrameOfThatMessageIsAcceptedWithTheGapCounted) {
  Rig r;
  r.plant->script = [](std::uint32_t k) { return k == 3 ? Answer::kBadCrcNav : Answer::kFresh; };
  for (int i = 0; i < 3; ++i) r.step();
  r.step();  // k = 3: NAV corrupted
  EXPECT_EQ(r.rec.timing.e2e_crc_errors_total, 1);
  EXPECT_EQ(r.rec.timing.sensor_frames_received, 1);
  EXPECT_EQ(r.rec.status.mode, controller_status_t::MODE_HOLD);
  EXPECT_EQ(r.rec.status.mode_reason, controller_status_t::REASON_E2E);
  r.step();  // k = 4: NAV counter jumped by 2 -> accepted, the gap of one counted: one lost frame costs one cycle
  EXPECT_EQ(r.rec.timing.e2e_counter_gap_total, 1);
  EXPECT_EQ(r.rec.timing.sensor_frames_received, 2);
  EXPECT_EQ(r.rec.status.mode, controller_status_t::MODE_RUN);
  r.step();
  EXPECT_EQ(r.rec.status.mode, controller_status_t::MODE_RUN);
  EXPECT_EQ(r.rec.timing.e2e_crc_errors_total, 1);
  EXPECT_EQ(r.rec.timing.e2e_counter_gap_total, 1);
  EXPECT_EQ(r.rec.timing.e2e_counter_repeated_total, 0);
  EXPECT_EQ(r.cycle->e2e().total_rejected(), 1u);
}

TEST(Cycle, AControllerJoiningAPlantFurtherOnContinuesItsCycleSequence) {
  // The plant accepted SYNCs up to Cycle 5000 (an earlier controller): this one's Cycles are stale
  // there; the plant's heartbeat says LastCycle = 5000, and the controller sends SYNC 5002 at once
  // (not 5001: the plant must not take it for the old controller, late) and goes on from there.
  Rig r;
  r.plant->script = [](std::uint32_t) { return Answer::kFresh; };
  r.plant->last_cycle_override = 5000;
  r.step();  // k = 0: the fake's heartbeat (LastCycle 5000) comes after its sensor frames
  EXPECT_EQ(r.cycle->counters().rejoins, 0u);
  r.step();  // k = 1: the heartbeat is read: rejoin, SYNC 5002 sent again in the same cycle
  EXPECT_EQ(r.cycle->counters().rejoins, 1u);
  const auto& f = r.plant->sent(r.plant->sent_count() - 1);  // its command
  ASSERT_EQ(f.id, db::cmd_actuators::kId);
  mic_cmd_actuators_t c{};
  mic_cmd_actuators_unpack(&c, f.data.data(), f.len);
  EXPECT_EQ(c.cycle, 5002u);
  EXPECT_EQ(r.rec.timing.sensor_frames_received, 2) << "the plant answers the continued sequence: no cycle lost";
  r.step();
  const auto& g = r.plant->sent(r.plant->sent_count() - 1);
  mic_cmd_actuators_unpack(&c, g.data.data(), g.len);
  EXPECT_EQ(c.cycle, 5003u);
  EXPECT_EQ(r.cycle->counters().rejoins, 1u) << "once";
}

TEST(Cycle, HeartbeatEvery100CyclesWithLatchedFaultBitsAndPeerLoss) {
  Rig r;
  // Cycles 1..2 miss their set; the plant stops its heartbeat after cycle 100.
  r.plant->script = [](std::uint32_t k) {
    if (k == 1 || k == 2) return Answer::kNothing;
    return k > 100 ? Answer::kNoHeartbeat : Answer::kFresh;
  };
  std::vector<std::uint64_t> hb_cycles;
  for (int i = 0; i <= 500; ++i) {
    const std::uint64_t k = r.k;
    if (r.step().health_ready) hb_cycles.push_back(k);
    if (k == 100) {
      // HB of cycle 100 reports the misses of cycles 1, 2 (latched since the HB of cycle 0).
      mic_hb_controller_t hb{};
      for (std::size_t j = r.plant->sent_count(); j-- > 0;) {
        if (r.plant->sent(j).id == db::hb_controller::kId) {
          mic_hb_controller_unpack(&hb, r.plant->sent(j).data.data(), r.plant->sent(j).len);
          break;
        }
      }
      EXPECT_EQ(hb.sensor_missing, 1);
      EXPECT_EQ(hb.state, static_cast<int>(NodeState::kRun));
      EXPECT_EQ(static_cast<unsigned>(r.health.fault_bits) & kFaultSensorMissing, kFaultSensorMissing);
      EXPECT_EQ(r.health.peer_state, 1) << "plant heartbeat seen, RUN";
    }
    if (k == 200) {
      EXPECT_EQ(static_cast<unsigned>(r.health.fault_bits) & (kFaultSensorMissing | kFaultSensorStale | kFaultE2eError), 0u)
          << "no sensor fault since cycle 100";
    }
  }
  EXPECT_EQ(hb_cycles, (std::vector<std::uint64_t>{0, 100, 200, 300, 400, 500}));
  // The last HB_PLANT (sent on SYNC 100 after the sensor frames) is read in cycle 101
  // (t = 0.101 s); the plant counts as lost 0.3 s later.
  EXPECT_FALSE(r.cycle->peer_lost(0.400));
  EXPECT_TRUE(r.cycle->peer_lost(0.402));
  EXPECT_EQ(r.health.peer_state, -1) << "cycle 500: plant lost";
  EXPECT_NEAR(r.health.peer_heartbeat_age_s, 0.399, 1e-9);
}

TEST(Cycle, RealtimeDeadlineAndLatenessAgainstTheScheduledWake) {
  Rig r(/*lockstep=*/false);
  CycleInput in;
  in.k = 0;
  in.t_s = 0.0;
  in.dt_s = r.cfg.period_s;
  in.sched_ns = mic::bus::monotonic_ns() - 20'000;  // woke 20 us late
  in.wake_ns = in.sched_ns + 20'000;
  in.next_sched_ns = in.sched_ns - 1;  // the next release already passed: overrun
  const CycleResult res = r.cycle->run(in, r.rec, r.health);
  EXPECT_TRUE(res.complete);
  EXPECT_EQ(r.rec.timing.wake_lateness_ns, 20'000);
  EXPECT_TRUE(res.overrun);
  EXPECT_TRUE(r.rec.timing.overrun);
  EXPECT_EQ(r.rec.timing.overruns_total, 1);
  EXPECT_GT(r.rec.timing.execution_ns, 0);
  EXPECT_LT(r.rec.timing.execution_ns, 1'000'000) << "wake to command well inside the period";
}

// The object angle in telemetry (and the one the core gets) is continuous: a sensor that
// reports it wrapped into (-pi, pi] (3.10 -> -3.10 rad is a turn of +0.083 rad) gives
// 3.10, 3.1832; its error against the nominal angle grows past pi without a 2 pi jump.
TEST(Cycle, ObjectAngleIsUnwrappedAcrossPlusMinusPi) {
  Rig r;
  const double kPi = 3.14159265358979323846;
  const double steps[] = {3.00, 3.10, -3.10, -3.00, 3.10};  // the last one: back across +-pi
  const double want[] = {3.00, 3.10, 2 * kPi - 3.10, 2 * kPi - 3.00, 3.10};
  for (int i = 0; i < 5; ++i) {
    r.plant->state_.object_pose[2] = steps[i];
    r.step();
    EXPECT_NEAR(r.rec.status.object_angle_rad, want[i], 2e-6) << "cycle " << i;
    const double nominal = r.sc.config.object_initial_angle_rad;
    EXPECT_NEAR(r.rec.status.object_angle_error_rad, nominal - want[i], 2e-6) << "cycle " << i;
  }
}

// Garbage per kind reaches telemetry: the driver's dropped datagrams (bad envelope,
// unsupported) and the E2E layer's unknown IDs / wrong lengths, as running totals.
TEST(Cycle, GarbageCountsPerKindInTelemetry) {
  Rig r;
  r.step();
  r.plant->drop_garbage(7, 2);
  r.step();
  EXPECT_EQ(r.rec.timing.bus_malformed_total, 7);
  EXPECT_EQ(r.rec.timing.bus_unsupported_total, 2);
  EXPECT_EQ(r.cycle->bus_stats().rx_malformed, 7u);
  EXPECT_EQ(r.rec.timing.unknown_id_total, 0);
}

TEST(Cycle, NoHeapAllocationInsideRun) {
  MIC_REQUIRE_ALLOC_COUNTER();
  Rig r;
  r.plant->script = [](std::uint32_t k) {
    switch (k % 7) {
      case 2: return Answer::kNothing;
      case 4: return Answer::kStale;
      case 5: return Answer::kBadCrcNav;
      default: return Answer::kFresh;
    }
  };
  r.step();  // first cycle outside the count (lazy static init in libc, if any)
  mic::testing::start_counting_allocs();
  for (int i = 0; i < 300; ++i) r.step();
  EXPECT_EQ(mic::testing::stop_counting_allocs(), 0);
  EXPECT_GT(r.cycle->counters().sensor_timeouts, 0u);
}

}  // namespace
}  // namespace mic::app::test

// PlantNode behind the bus seam, in process: a recording driver collects what the node sends and
// the test feeds it frames built with the generated codec, on the compiled MJCF of fig4_mdes_1
// (written at build time by `python -m mic_sffr.plant mjcf`). Properties of docs/cycle-contract.md.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "mic/plant/node.hpp"

namespace {

namespace db = mic::can::db;
using mic::plant::NodeConfig;
using mic::plant::PlantNode;
using mic::can::NodeState;

class Recorder final : public mic::bus::Driver {
 public:
  std::vector<mic::bus::Frame> sent;
  mic::bus::DriverStats st;
  mic::bus::Status send(const mic::bus::Frame& f) noexcept override {
    sent.push_back(f);
    return mic::bus::Status::kOk;
  }
  mic::bus::Status receive(mic::bus::Frame&, std::int64_t) noexcept override { return mic::bus::Status::kTimeout; }
  const mic::bus::DriverStats& stats() const noexcept override { return st; }
  const char* name() const noexcept override { return "recorder"; }
  int rx_fd() const noexcept override { return -1; }
  std::vector<mic::bus::Frame> of(std::uint32_t id) const {
    std::vector<mic::bus::Frame> out;
    for (const auto& f : sent)
      if (f.id == id) out.push_back(f);
    return out;
  }
};

class Sink final : public mic::plant::TelemetrySink {
 public:
  std::vector<mic_lcm::plant_truth_t> truth;
  bool push(const mic_lcm::plant_truth_t& t) noexcept override {
    truth.push_back(t);
    return true;
  }
  bool push(const mic_lcm::node_health_t&) noexcept override { return true; }
};

struct Fixture : ::testing::Test {
  mjModel* m = nullptr;
  mjData* d = nullptr;
  Recorder bus;
  Sink sink;
  mic::bus::E2EProtector ctl;  // the controller's alive counters
  std::int64_t now = 1'000'000'000;

  void SetUp() override {
    mj_loadPluginLibrary(MIC_FORCES_PLUGIN);
    char err[1000] = {0};
    m = mj_loadXML(MIC_TEST_MODEL, nullptr, err, sizeof err);
    ASSERT_NE(m, nullptr) << err;
    d = mj_makeData(m);
  }
  void TearDown() override {
    mj_deleteData(d);
    mj_deleteModel(m);
  }
  mic::bus::E2EProtector rogue;  // another sender (replays carry their own, old counters)
  mic::bus::Frame sync(std::uint32_t cycle, double period, mic::bus::E2EProtector* by = nullptr) {
    mic_sync_t s{};
    s.cycle = cycle;
    s.mode = 1;
    s.lockstep = 1;
    s.period_s = mic_sync_period_s_encode(period);
    mic::bus::Frame f;
    EXPECT_TRUE(mic::bus::pack_frame(f, db::sync::kId, s, mic_sync_pack, by ? *by : ctl));
    return f;
  }
  mic::bus::Frame cmd(std::uint32_t cycle, double fx, mic::bus::E2EProtector* by = nullptr) {
    mic_cmd_actuators_t c{};
    c.cycle = cycle;
    c.base_fx_n = mic_cmd_actuators_base_fx_n_encode(fx);
    mic::bus::Frame f;
    EXPECT_TRUE(mic::bus::pack_frame(f, db::cmd_actuators::kId, c, mic_cmd_actuators_pack, by ? *by : ctl));
    return f;
  }
  void feed(PlantNode& n, const mic::bus::Frame& f, std::int64_t dt_ns = 100'000) {
    now += dt_ns;
    n.on_frame(f, now);
    n.tick(now);
  }
};

NodeConfig lockstep(double duration = 10.0) {
  NodeConfig c;
  c.lockstep = true;
  c.duration_s = duration;
  c.command_timeout_s = 0.02;
  c.seed = 1;
  return c;
}

TEST_F(Fixture, AnswersEverySyncWithBothSensorFramesOfItsCycle) {
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(lockstep(), 2), "");
  for (std::uint32_t k = 0; k < 5; ++k) feed(n, sync(k, 1e-3));
  const auto nav = bus.of(db::sensor_nav::kId), arms = bus.of(db::sensor_arms::kId);
  ASSERT_EQ(nav.size(), 5u);
  ASSERT_EQ(arms.size(), 5u);
  for (std::uint32_t k = 0; k < 5; ++k) {
    mic_sensor_nav_t v{};
    mic_sensor_nav_unpack(&v, nav[k].data.data(), nav[k].len);
    EXPECT_EQ(v.cycle, k);
    EXPECT_EQ(v.sample_time_s, k * 1000u) << "lockstep: SYNC k samples at k T (1 us wire resolution)";
  }
  EXPECT_EQ(sink.truth.size(), 5u) << "ground truth on every SYNC";
}

TEST_F(Fixture, PlantTimeWatchdogZeroesActuatorsAfterTheCommandTimeout) {
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(lockstep(), 2), "");
  feed(n, sync(0, 1e-3));
  feed(n, cmd(0, 50.0));
  for (std::uint32_t k = 1; k <= 40; ++k) feed(n, sync(k, 1e-3));  // SYNCs keep coming, no commands
  // 20 ms = 20 cycles at 1 kHz: applied until then, zero and tripped after
  EXPECT_DOUBLE_EQ(sink.truth[10].base_force_applied_N[0], 50.0);
  EXPECT_FALSE(sink.truth[10].watchdog_tripped);
  EXPECT_DOUBLE_EQ(sink.truth[25].base_force_applied_N[0], 0.0);
  EXPECT_TRUE(sink.truth[25].watchdog_tripped);
  EXPECT_TRUE(n.command_timeout());
}

TEST_F(Fixture, BadCrcAndRepeatedCounterAreRejectedAndCounted) {
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(lockstep(), 2), "");
  feed(n, sync(0, 1e-3));
  mic::bus::Frame c = cmd(0, 10.0);
  mic::bus::Frame bad = c;
  bad.data[10] ^= 0x01;
  feed(n, bad);
  feed(n, c);
  feed(n, c);  // the same frame again: repeated alive counter
  EXPECT_EQ(n.monitor().total(mic::bus::E2EResult::kBadCrc), 1u);
  EXPECT_EQ(n.monitor().total(mic::bus::E2EResult::kRepeated), 1u);
  EXPECT_EQ(n.counters().commands_applied, 1u);
  EXPECT_EQ(n.rejected(), 2u);
}

TEST_F(Fixture, StaleCyclesAreRejectedAndChangeNothing) {
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(lockstep(), 2), "");
  feed(n, sync(0, 1e-3));
  feed(n, sync(1, 1e-3));
  feed(n, sync(5, 1e-3, &rogue));  // does not continue the sequence (lockstep: next cycle only)
  feed(n, cmd(0, 10.0, &rogue));   // not the current cycle (1)
  feed(n, sync(2, 1e-3));          // the real sender goes on: accepted (E2E state untouched)
  const auto stale = [&n](std::uint32_t id) {
    return n.monitor().stats(static_cast<std::size_t>(db::message_index(id))).by_result[static_cast<std::size_t>(mic::bus::E2EResult::kStale)];
  };
  EXPECT_EQ(stale(db::sync::kId), 1u);
  EXPECT_EQ(stale(db::cmd_actuators::kId), 1u);
  EXPECT_EQ(n.counters().syncs, 3u);
  EXPECT_EQ(n.monitor().total_gap(), 0u) << "the rogue's frames moved no counter state";
  EXPECT_EQ(n.last_cycle(), 2u);
}

TEST_F(Fixture, HeartbeatEveryHundredMillisecondsOfPlantTimeAtAnyRate) {
  for (double rate : {200.0, 1000.0}) {
    Recorder b;
    PlantNode n(m, d, b, &sink);
    ASSERT_EQ(n.configure(lockstep(), 2), "");
    const auto cycles = static_cast<std::uint32_t>(rate * 0.5);  // 0.5 s
    for (std::uint32_t k = 0; k < cycles; ++k) {
      now += 100'000;
      n.on_frame(sync(k, 1.0 / rate), now);
    }
    EXPECT_EQ(b.of(db::hb_plant::kId).size(), 5u) << rate << " Hz: one heartbeat per 100 ms of plant time";
  }
}

TEST_F(Fixture, LateNotLostTheWallWatchdogIsUndoneByTheNextSync) {
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(lockstep(), 2), "");
  feed(n, sync(0, 1e-3));
  feed(n, cmd(0, 30.0));
  now += 50'000'000;  // the controller is 50 ms late (> 20 ms command timeout, < 100 ms SyncMissing)
  n.tick(now);
  EXPECT_TRUE(n.command_timeout()) << "lockstep wall watchdog tripped while waiting";
  feed(n, sync(1, 1e-3));
  EXPECT_EQ(n.counters().wall_watchdog_resumed, 1u);
  EXPECT_DOUBLE_EQ(sink.truth.back().base_force_applied_N[0], 30.0) << "the held command applies again";
}

// ---------------------------------------------------------------- real time, event-driven
NodeConfig realtime(double duration = 10.0) {
  NodeConfig c = lockstep(duration);
  c.lockstep = false;
  return c;
}

/// The reference: the same model stepped by hand, base thrust x held piecewise (ZOH), the steps
/// counted from plant time 0 (0.1 ms each).
struct Reference {
  mjModel* m;
  mjData* d;
  int fx;
  Reference(mjModel* model) : m(model), d(mj_makeData(model)), fx(mj_name2id(model, mjOBJ_ACTUATOR, "BaseFx_N")) {
    mj_resetDataKeyframe(m, d, mj_name2id(m, mjOBJ_KEY, "t0"));
    mj_forward(m, d);
  }
  ~Reference() { mj_deleteData(d); }
  /// Bit for bit: the node's qpos and qvel are the reference's.
  void expect_same_state(const mjData* node) const {
    for (int i = 0; i < m->nq; ++i) EXPECT_EQ(node->qpos[i], d->qpos[i]) << "qpos " << i;
    for (int i = 0; i < m->nv; ++i) EXPECT_EQ(node->qvel[i], d->qvel[i]) << "qvel " << i;
  }
  void hold(double force, int steps) {
    d->ctrl[fx] = force;
    m->opt.disableflags |= mjDSBL_SENSOR;
    for (int i = 0; i < steps; ++i) mj_step(m, d);
    m->opt.disableflags &= ~mjDSBL_SENSOR;
  }
};

constexpr std::int64_t kUs = 1000;

/// SampleTime_s of a SENSOR_NAV frame, in wire units (1 us).
std::uint32_t sample_time_us(const mic::bus::Frame& f) {
  mic_sensor_nav_t v{};
  mic_sensor_nav_unpack(&v, f.data.data(), f.len);
  return v.sample_time_s;
}

TEST_F(Fixture, RealTimeACommandRunsFromItsArrivalToTheNextSyncInOneBurst) {
  // ZOH from the arrival: zero for 0.3 ms, 50 N from the first command, -20 N from the second
  // (cycle 1, 0.2 ms after its SYNC); the SYNCs find the state ready, bit for bit the hand-stepped
  // reference, and the node never stepped between frames
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(realtime(), 2), "");
  const std::int64_t t0 = now;
  n.on_frame(sync(0, 1e-3), t0);
  n.on_frame(cmd(0, 50.0), t0 + 300 * kUs);
  EXPECT_DOUBLE_EQ(n.t_s(), 1e-3) << "the burst ends at SYNC 1's scheduled time";
  const std::int64_t wait = n.tick(t0 + 310 * kUs);
  EXPECT_GE(wait - (t0 + 310 * kUs), 9'000 * kUs) << "no wake-up before a duty (10 ms without SYNC)";
  n.on_frame(sync(1, 1e-3), t0 + 1000 * kUs);
  n.on_frame(cmd(1, -20.0), t0 + 1200 * kUs);
  n.on_frame(sync(2, 1e-3), t0 + 2000 * kUs);
  Reference ref(m);
  ref.hold(0.0, 3);
  ref.hold(50.0, 9);
  ref.hold(-20.0, 8);
  ref.expect_same_state(d);
  const auto& c = n.counters();
  EXPECT_EQ(c.arrival_steps, 3u + 2u) << "held: zero to 0.3 ms, 50 N from 1 ms to 1.2 ms";
  EXPECT_EQ(c.burst_steps, 7u + 8u);
  EXPECT_EQ(c.idle_steps + c.late_sync_steps + c.rollbacks, 0u);
  EXPECT_EQ(sample_time_us(bus.of(db::sensor_nav::kId).back()), 2000u) << "SYNC 2 samples at 2 T";
}

TEST_F(Fixture, RealTimeASecondCommandInOnePeriodUndoesTheBurstOfTheFirst) {
  // the first command's burst ran the physics to 1 ms; a second one of the same cycle at 0.6 ms
  // restores the state of 0.3 ms and re-steps the first command to 0.6 ms: the physics never ran
  // ahead under a command that was not in force (bit for bit the reference)
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(realtime(), 2), "");
  const std::int64_t t0 = now;
  n.on_frame(sync(0, 1e-3), t0);
  n.on_frame(cmd(0, 50.0), t0 + 300 * kUs);
  n.on_frame(cmd(0, -20.0), t0 + 600 * kUs);
  n.on_frame(sync(1, 1e-3), t0 + 1000 * kUs);
  Reference ref(m);
  ref.hold(0.0, 3);
  ref.hold(50.0, 3);
  ref.hold(-20.0, 4);
  ref.expect_same_state(d);
  EXPECT_EQ(n.counters().rollbacks, 1u);
  EXPECT_EQ(n.counters().rolled_back_steps, 4u) << "0.6 ms .. 1 ms of the first burst undone";
  EXPECT_DOUBLE_EQ(sink.truth.back().base_force_applied_N[0], -20.0);
}

TEST_F(Fixture, RealTimeASyncIsAnsweredAtItsReleaseALaterReleaseStepsTheRemainder) {
  // SYNC 1 wakes 0.3 ms late: answered at once from its release (1 ms), the held command runs
  // from there at the next command's arrival; SYNC 2 comes in the 4 ms slot (the controller
  // skipped releases): the physics steps up to that release first
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(realtime(), 2), "");
  const std::int64_t t0 = now;
  n.on_frame(sync(0, 1e-3), t0);
  n.on_frame(cmd(0, 50.0), t0 + 300 * kUs);
  n.on_frame(sync(1, 1e-3), t0 + 1300 * kUs);
  EXPECT_EQ(n.counters().late_sync_steps, 0u);
  n.on_frame(cmd(1, 20.0), t0 + 1500 * kUs);
  EXPECT_EQ(n.counters().arrival_steps, 3u + 5u);
  n.on_frame(sync(2, 1e-3), t0 + 4200 * kUs);
  EXPECT_EQ(n.counters().late_sync_steps, 20u) << "2 ms (the burst's end) to the 4 ms release";
  const auto nav = bus.of(db::sensor_nav::kId);
  ASSERT_EQ(nav.size(), 3u);
  const std::uint32_t want[] = {0u, 1000u, 4000u};
  for (std::size_t i = 0; i < 3; ++i)
    EXPECT_EQ(sample_time_us(nav[i]), want[i]) << "SYNC " << i << " sampled at its release (us)";
}

TEST_F(Fixture, RealTimeAStalledControllerWakesTheNodeOnlyForItsDuties) {
  // the controller stops after one command: the node sleeps to each deadline the node returns;
  // the watchdog zeroes the actuators at its plant time, 20 ms after the command, and the truth
  // every 10 ms of wall time follows the wall clock
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(realtime(), 2), "");
  const std::int64_t t0 = now;
  n.on_frame(sync(0, 1e-3), t0);
  n.on_frame(cmd(0, 50.0), t0 + 300 * kUs);
  std::int64_t t = n.tick(t0 + 310 * kUs);
  int wakes = 0;
  while (t < t0 + 60'000 * kUs) {
    ++wakes;
    const std::int64_t next = n.tick(t);
    ASSERT_GT(next, t) << "a deadline in the future";
    t = next;
  }
  EXPECT_LE(wakes, 8) << "60 ms stalled: the 10 ms truth, the watchdog and the 10 ms cap, not 600 steps";
  EXPECT_TRUE(n.command_timeout());
  ASSERT_GE(sink.truth.size(), 4u);
  bool saw_tripped = false;
  for (const auto& tr : sink.truth) {
    if (tr.utime >= 1'000 && tr.utime < 20'300) {  // after SYNC 0's truth (t = 0, before the command)
      EXPECT_DOUBLE_EQ(tr.base_force_applied_N[0], 50.0) << "t " << tr.utime;
    }
    if (tr.utime >= 20'400) {
      EXPECT_DOUBLE_EQ(tr.base_force_applied_N[0], 0.0) << "t " << tr.utime;
      saw_tripped = saw_tripped || tr.watchdog_tripped;
    }
  }
  EXPECT_TRUE(saw_tripped);
  const double lag_ms = static_cast<double>(t - t0) * 1e-6 - n.t_s() * 1e3;
  EXPECT_LT(lag_ms, 10.5) << "the physics follows the wall clock at the duties";
}

}  // namespace

TEST_F(Fixture, AfterSyncMissingOnlyALaterCycleStartsASessionAndTheHeartbeatSaysWhereItStands) {
  // A silent controller (SyncMissing after 100 ms) must not let a replay start a session: the
  // plant then still takes only a SYNC later than the last it accepted, which a restarted
  // controller learns from HB_PLANT's LastCycle.
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(lockstep(), 2), "");
  mic::bus::Frame old0 = sync(0, 1e-3), old1 = sync(1, 1e-3);
  feed(n, old0);
  feed(n, old1);
  for (std::uint32_t k = 2; k <= 40; ++k) feed(n, sync(k, 1e-3));
  feed(n, cmd(40, 10.0));
  now += 150'000'000;  // the controller falls silent
  n.tick(now);
  const auto hbs = bus.of(db::hb_plant::kId);
  ASSERT_FALSE(hbs.empty());
  mic_hb_plant_t h{};
  mic_hb_plant_unpack(&h, hbs.back().data.data(), hbs.back().len);
  EXPECT_EQ(h.sync_missing, 1u);
  EXPECT_EQ(h.last_cycle, 40u) << "where the cycle sequence stands";
  const auto syncs = n.counters().syncs;
  feed(n, old1);                     // replayed (its MAC would be right: same run, same key)
  feed(n, sync(7, 1e-3, &rogue));    // any earlier cycle
  feed(n, sync(40, 1e-3, &rogue));   // the last one again
  EXPECT_EQ(n.counters().syncs, syncs) << "no replay starts a session";
  feed(n, sync(42, 1e-3));           // a restarted controller: LastCycle + 2
  EXPECT_EQ(n.counters().syncs, syncs + 1);
  EXPECT_EQ(n.last_cycle(), 42u);
  const auto si = static_cast<std::size_t>(db::message_index(db::sync::kId));
  EXPECT_EQ(n.monitor().stats(si).by_result[static_cast<std::size_t>(mic::bus::E2EResult::kStale)], 3u);
}

TEST_F(Fixture, ADivergedSimulationIsAPhysicsFaultThatEndsTheRunWithoutAnotherSample) {
  // MuJoCo answers a non-finite velocity with a warning and a reset to qpos0: the state after it
  // is not the robot's, so the node must not report it as a measurement
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(lockstep(), 2), "");
  for (std::uint32_t k = 0; k < 3; ++k) {
    feed(n, sync(k, 1e-3));
    feed(n, cmd(k, 10.0));
  }
  ASSERT_EQ(bus.of(db::sensor_nav::kId).size(), 3u);
  const auto hb_before = bus.of(db::hb_plant::kId).size();
  EXPECT_LT(n.diverged_at_s(), 0.0);
  EXPECT_FALSE(n.finished());
  d->qvel[0] = std::numeric_limits<double>::quiet_NaN();
  feed(n, sync(3, 1e-3));
  EXPECT_EQ(bus.of(db::sensor_nav::kId).size(), 3u) << "no sensor frame from a reset state";
  EXPECT_EQ(bus.of(db::sensor_arms::kId).size(), 3u);
  EXPECT_EQ(sink.truth.size(), 3u) << "no ground truth from a reset state";
  EXPECT_EQ(n.counters().physics_errors, 1u);
  EXPECT_NEAR(n.diverged_at_s(), 2e-3 + n.dt(), 1e-12) << "the first step after SYNC 2's sample";
  EXPECT_TRUE(n.finished()) << "the run ends at the divergence";
  EXPECT_EQ(n.state(), NodeState::kFault);
  const auto hbs = bus.of(db::hb_plant::kId);
  ASSERT_EQ(hbs.size(), hb_before + 1) << "HB_PLANT at once, not at the next 100 ms";
  mic_hb_plant_t h{};
  mic_hb_plant_unpack(&h, hbs.back().data.data(), hbs.back().len);
  EXPECT_EQ(h.physics_error, 1u);
  EXPECT_EQ(h.state, static_cast<std::uint8_t>(NodeState::kFault));
  EXPECT_EQ(h.last_cycle, 3u);
}

TEST_F(Fixture, AMeasurementDelayOfDCyclesSendsAtSyncKTheSampleOfSyncKMinusD) {
  // two nodes on the same frames, one with plant.sensor_delay_cycles = 2: its sensor payloads are
  // the undelayed node's of two cycles before (the same noise draws), Cycle its own SYNC's, and
  // SampleTime_s the time of the sample; the first two SYNCs get the first sample
  constexpr std::uint32_t kDelay = 2;
  mjData* d2 = mj_makeData(m);
  Recorder bus2;
  Sink sink2;
  PlantNode now_node(m, d, bus, &sink), late(m, d2, bus2, &sink2);
  NodeConfig c = lockstep();
  ASSERT_EQ(now_node.configure(c, 2), "");
  c.sensor_delay_cycles = kDelay;
  ASSERT_EQ(late.configure(c, 2), "");
  for (std::uint32_t k = 0; k < 12; ++k) {
    for (const auto& f : {sync(k, 1e-3), cmd(k, 20.0 * std::sin(0.5 * k))}) {
      now += 100'000;
      now_node.on_frame(f, now);
      late.on_frame(f, now);
    }
  }
  const auto a = bus.of(db::sensor_nav::kId), b = bus2.of(db::sensor_nav::kId);
  const auto aa = bus.of(db::sensor_arms::kId), ba = bus2.of(db::sensor_arms::kId);
  ASSERT_EQ(a.size(), 12u);
  ASSERT_EQ(b.size(), 12u);
  ASSERT_EQ(ba.size(), 12u);
  // the sampler-filled signals of one frame equal (Cycle, SampleTime_s, Saturated are the node's)
#define MIC_TEST_SAME(msg, field, Name)                                                              \
  if (!mic::plant::is_frame_signal(#Name)) {                                                        \
    EXPECT_EQ(lhs.field, rhs.field) << #Name << " of SYNC " << k << " = undelayed of " << src;     \
  }
  for (std::uint32_t k = 0; k < 12; ++k) {
    const std::uint32_t src = k >= kDelay ? k - kDelay : 0;
    {
      mic_sensor_nav_t lhs{}, rhs{};
      mic_sensor_nav_unpack(&lhs, a[src].data.data(), a[src].len);
      mic_sensor_nav_unpack(&rhs, b[k].data.data(), b[k].len);
      EXPECT_EQ(rhs.cycle, k) << "Cycle is the SYNC's";
      EXPECT_EQ(rhs.sample_time_s, src * 1000u) << "SampleTime_s is the sample's";
      MIC_CAN_SIGNALS_SENSOR_NAV(MIC_TEST_SAME)
    }
    {
      mic_sensor_arms_t lhs{}, rhs{};
      mic_sensor_arms_unpack(&lhs, aa[src].data.data(), aa[src].len);
      mic_sensor_arms_unpack(&rhs, ba[k].data.data(), ba[k].len);
      EXPECT_EQ(rhs.cycle, k);
      MIC_CAN_SIGNALS_SENSOR_ARMS(MIC_TEST_SAME)
    }
  }
#undef MIC_TEST_SAME
  EXPECT_EQ(sink2.truth.size(), 12u) << "ground truth is not delayed";
  EXPECT_EQ(sink2.truth[5].utime, sink.truth[5].utime);
  EXPECT_EQ(sink2.truth[5].q[0], sink.truth[5].q[0]) << "the same physics";
  mj_deleteData(d2);
  PlantNode bad(m, d, bus, &sink);
  c.sensor_delay_cycles = PlantNode::kMaxSensorDelay + 1;
  EXPECT_NE(bad.configure(c, 2).find("plant.sensor_delay_cycles = 9"), std::string::npos);
}

TEST_F(Fixture, RealTimeAnswersEachSyncWithTheSampleLockstepTakesWhenCommandsComeWithTheirSync) {
  // Each command arriving with its SYNC puts it in force over the same plant-time steps in both
  // modes (ZOH from k T to (k+1) T). Lockstep runs the SYNC's forward pass at the SYNC; real time
  // runs it at the end of the command's burst, before the SYNC comes (off its critical path).
  // The sensor payloads must be the same bytes: the early forward is the SYNC's own.
  mjData* d2 = mj_makeData(m);
  Recorder bus2;
  Sink sink2;
  PlantNode rt(m, d, bus, &sink);
  PlantNode ls(m, d2, bus2, &sink2);
  ASSERT_EQ(rt.configure(realtime(), 2), "");
  ASSERT_EQ(ls.configure(lockstep(), 2), "");
  const std::int64_t t0 = now;
  for (std::uint32_t k = 0; k < 60; ++k) {
    const std::int64_t at = t0 + static_cast<std::int64_t>(k) * 1000 * kUs;
    const mic::bus::Frame s = sync(k, 1e-3), c = cmd(k, 40.0 * std::sin(0.3 * k));
    rt.on_frame(s, at);
    ls.on_frame(s, at);
    rt.on_frame(c, at);
    ls.on_frame(c, at);
    rt.tick(at + 10 * kUs);
    ls.tick(at + 10 * kUs);
  }
  EXPECT_EQ(rt.counters().burst_steps, 600u) << "real time: every step in a command's burst";
  EXPECT_EQ(rt.counters().idle_steps + rt.counters().late_sync_steps + rt.counters().arrival_steps, 0u);
  for (const std::uint32_t id : {db::sensor_nav::kId, db::sensor_arms::kId}) {
    const auto a = bus.of(id), b = bus2.of(id);
    ASSERT_EQ(a.size(), 60u);
    ASSERT_EQ(b.size(), 60u);
    for (std::size_t i = 0; i < a.size(); ++i) {
      ASSERT_EQ(a[i].len, b[i].len);
      EXPECT_EQ(std::memcmp(a[i].data.data(), b[i].data.data(), a[i].len), 0)
          << "frame 0x" << std::hex << id << std::dec << " of SYNC " << i;
    }
  }
  mj_deleteData(d2);
}

TEST_F(Fixture, TruthMomentumChangesByTheThrustImpulseAndJointTorquesLeaveItUnchanged) {
  // The plant's ground truth (publish_truth: momentum body by body from MuJoCo's com-based
  // velocities) against Newton-Euler for the whole system: 20 N of base thrust along the base's
  // x axis (body-fixed thrusters: the site's frame, docs/design.md) for 50 ms changes the linear
  // momentum by the impulse, 20 N x the base axis's direction integrated over the logged base
  // angle; then joint torques only (internal: the arms push on the base) for 100 ms change
  // neither the linear momentum nor the angular momentum about the origin (no external force, no
  // torque; the RCC spring is internal too). Lockstep: the command of cycle k acts over
  // [k T, (k+1) T].
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(lockstep(), 2), "");
  auto command = [&](std::uint32_t k, double fx, double tau11, double tau21) {
    mic_cmd_actuators_t c{};
    c.cycle = k;
    c.base_fx_n = mic_cmd_actuators_base_fx_n_encode(fx);
    c.tau_th11_nm = mic_cmd_actuators_tau_th11_nm_encode(tau11);
    c.tau_th21_nm = mic_cmd_actuators_tau_th21_nm_encode(tau21);
    mic::bus::Frame f;
    EXPECT_TRUE(mic::bus::pack_frame(f, db::cmd_actuators::kId, c, mic_cmd_actuators_pack, ctl));
    return f;
  };
  for (std::uint32_t k = 0; k <= 150; ++k) {
    feed(n, sync(k, 1e-3));
    if (k < 50) feed(n, command(k, 20.0, 0.0, 0.0));
    else feed(n, command(k, 0.0, 5.0, -3.0));
  }
  ASSERT_EQ(sink.truth.size(), 151u);
  const auto& t0 = sink.truth[0];
  const auto& t50 = sink.truth[50];
  EXPECT_NEAR(t0.linear_momentum_Ns[0], 0.0, 1e-12) << "the maneuver starts at rest";
  double ix = 0.0, iy = 0.0;  // the impulse: the base angle trapezoidal over each 1 ms cycle
  for (std::size_t k = 0; k < 50; ++k) {
    const double psi = 0.5 * (sink.truth[k].q[2] + sink.truth[k + 1].q[2]);
    ix += 20.0 * 1e-3 * std::cos(psi);
    iy += 20.0 * 1e-3 * std::sin(psi);
  }
  EXPECT_GT(std::fabs(iy), 1e-6) << "the base turned: the thrust had a y component";
  EXPECT_NEAR(t50.linear_momentum_Ns[0] - t0.linear_momentum_Ns[0], ix, 1e-10);
  EXPECT_NEAR(t50.linear_momentum_Ns[1] - t0.linear_momentum_Ns[1], iy, 1e-3 * std::fabs(iy));
  EXPECT_GT(std::fabs(t50.angular_momentum_Nms - t0.angular_momentum_Nms), 1e-3)
      << "thrust off the origin's line changes the angular momentum about it";
  double moved = 0.0;
  for (std::size_t k = 51; k <= 150; ++k) {
    const auto& t = sink.truth[k];
    EXPECT_NEAR(t.linear_momentum_Ns[0], t50.linear_momentum_Ns[0], 1e-9) << "cycle " << k;
    EXPECT_NEAR(t.linear_momentum_Ns[1], t50.linear_momentum_Ns[1], 1e-9) << "cycle " << k;
    EXPECT_NEAR(t.angular_momentum_Nms, t50.angular_momentum_Nms, 1e-7) << "cycle " << k;
    moved = std::max(moved, std::fabs(t.q[3] - t50.q[3]));
  }
  EXPECT_GT(moved, 1e-3) << "the joint torques moved the arm (the test is not of a robot at rest)";
}

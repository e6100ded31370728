// PlantNode behind the bus seam, in process: a recording driver collects what the node sends and
// the test feeds it frames built with the generated codec, on the compiled MJCF of fig4_mdes_1
// (written at build time by `python -m plant_sim mjcf`). Properties of docs/cycle-contract.md.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <vector>

#include "mic/plant/node.hpp"

namespace {

namespace db = mic::can::db;
using mic::plant::NodeConfig;
using mic::plant::PlantNode;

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

TEST_F(Fixture, StaleCyclesAreRejectedBeforeTheE2ECheck) {
  PlantNode n(m, d, bus, &sink);
  ASSERT_EQ(n.configure(lockstep(), 2), "");
  feed(n, sync(0, 1e-3));
  feed(n, sync(1, 1e-3));
  feed(n, sync(5, 1e-3, &rogue));  // does not continue the sequence (lockstep: next cycle only)
  feed(n, cmd(0, 10.0, &rogue));   // not the current cycle (1)
  feed(n, sync(2, 1e-3));          // the real sender goes on: accepted (E2E state untouched)
  EXPECT_EQ(n.counters().stale_syncs, 1u);
  EXPECT_EQ(n.counters().stale_commands, 1u);
  EXPECT_EQ(n.counters().syncs, 3u);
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

}  // namespace

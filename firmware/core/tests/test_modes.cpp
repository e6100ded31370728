// Modes and their reason codes (controller.hpp): init -> run -> hold -> run,
// persistent loss -> safe (zero thrust, joint damping), reset -> init, and the
// guards (bad period, non-finite input).
#include <cmath>

#include "plant.hpp"

namespace mic::test {
namespace {

struct Modes : ::testing::Test {
  void SetUp() override {
    cfg = load_or_die("base");
    ASSERT_EQ(ctl.configure(cfg), nullptr);
    TestPlant plant(cfg);
    s = plant.initial(cfg);
    s.qd.setConstant(0.1);
    PlantInput u;
    u.Q.setZero(plant.model.nq);
    m = measure<double>(s, u, plant.model.n_manip);
  }
  ControllerConfig cfg;
  Controller<double> ctl;
  PlantState s;
  Measurements<double> m;
  Output<double> o;
};

TEST(ModesUnconfigured, StepBeforeConfigureIsInertWithReason) {
  Controller<double> c;
  Measurements<double> m;
  const Output<double> o = c.step(m, 0.0, 0.001);
  EXPECT_EQ(o.mode, Mode::kInit);
  EXPECT_EQ(o.reason, Reason::kNotConfigured);
  EXPECT_EQ(o.base_force_body_N[0], 0.0);
}

TEST_F(Modes, InitWaitsForCompleteMeasurements) {
  Measurements<double> bad = m;
  bad.object_pose_status.fresh = false;
  o = ctl.step(bad, 0.0, 0.001);
  EXPECT_EQ(o.mode, Mode::kInit);
  EXPECT_EQ(o.joint_torque_Nm[0], 0.0);
  o = ctl.step(m, 0.001, 0.001);
  EXPECT_EQ(o.mode, Mode::kRun);
  EXPECT_EQ(o.reason, Reason::kSensorsValid);
}

TEST_F(Modes, HoldRepeatsLastCommandThenRecovers) {
  const Output<double> run = ctl.step(m, 0.0, 0.001);
  ASSERT_EQ(run.mode, Mode::kRun);
  Measurements<double> bad = m;
  bad.ee_force_status[1].valid = false;
  o = ctl.step(bad, 0.001, 0.001);
  EXPECT_EQ(o.mode, Mode::kHold);
  EXPECT_EQ(o.reason, Reason::kSensorMissing);
  EXPECT_EQ(o.missed_cycles, 1u);
  EXPECT_EQ(o.base_force_body_N, run.base_force_body_N);
  EXPECT_EQ(o.joint_torque_Nm, run.joint_torque_Nm);
  o = ctl.step(m, 0.002, 0.001);
  EXPECT_EQ(o.mode, Mode::kRun);
  EXPECT_EQ(o.reason, Reason::kSensorsRecovered);
}

TEST_F(Modes, PersistentLossGoesSafeAndLatchesUntilReset) {
  ctl.step(m, 0.0, 0.001);
  Measurements<double> bad = m;
  bad.joint_status.fresh = false;
  for (int k = 1; k < cfg.safe_after_missed_cycles; ++k) {
    o = ctl.step(bad, 0.001 * k, 0.001);
    ASSERT_EQ(o.mode, Mode::kHold) << k;
  }
  o = ctl.step(bad, 0.1, 0.001);
  EXPECT_EQ(o.mode, Mode::kSafe);
  EXPECT_EQ(o.reason, Reason::kSensorLossPersistent);
  EXPECT_EQ(o.base_force_body_N[0], 0.0);
  EXPECT_EQ(o.base_force_body_N[1], 0.0);
  EXPECT_EQ(o.base_torque_Nm, 0.0);
  // Latched: valid measurements do not leave safe; joint damping -c thetadot.
  o = ctl.step(m, 0.2, 0.001);
  EXPECT_EQ(o.mode, Mode::kSafe);
  EXPECT_EQ(o.reason, Reason::kNone);
  EXPECT_EQ(o.mode_reason, Reason::kSensorLossPersistent);
  for (int j = 0; j < o.n_joints; ++j)
    EXPECT_DOUBLE_EQ(o.joint_torque_Nm[static_cast<std::size_t>(j)], -cfg.safe_joint_damping_Nms_per_rad * 0.1);
  ctl.reset();
  o = ctl.step(m, 0.3, 0.001);
  EXPECT_EQ(o.mode, Mode::kRun);
}

TEST_F(Modes, AStartFollowsTheConfiguredTrajectoryAndAResetReanchorsItAtTheMeasuredState) {
  // A normal start: the desired object path is the configured one, start + travel (1 - e^-rt).
  const auto& tr = ctl.trajectory();
  const double t1 = 0.5;
  ctl.step(m, 0.0, 0.001);
  o = ctl.step(m, t1, 0.001);
  const double e1 = std::exp(-cfg.object_rate_per_s * t1);
  EXPECT_DOUBLE_EQ(o.object_desired_m[0], cfg.object_start_m[0] + cfg.object_travel_m[0] * (1 - e1));
  EXPECT_EQ(ctl.anchors(), 0u);
  // The plant is elsewhere (a restart, a drift while safe): after reset() the next set anchors
  // the approach where the object and base are, to the same goals with the same rate.
  Measurements<double> away = m;
  away.object_pose[0] += 0.3;
  away.object_pose[1] -= 0.2;
  away.base_pose[0] += 0.1;
  ctl.reset();
  const double ta = 4.0;
  o = ctl.step(away, ta, 0.001);
  ASSERT_EQ(o.mode, Mode::kRun);
  EXPECT_EQ(ctl.anchors(), 1u);
  EXPECT_DOUBLE_EQ(tr.t0, ta);
  EXPECT_DOUBLE_EQ(o.object_desired_m[0], away.object_pose[0]) << "no jump at the anchor";
  EXPECT_DOUBLE_EQ(o.object_desired_m[1], away.object_pose[1]);
  EXPECT_DOUBLE_EQ(o.object_error_m[0], 0.0);
  EXPECT_DOUBLE_EQ(tr.base_start[0], away.base_pose[0]);
  const double goal_x = cfg.object_start_m[0] + cfg.object_travel_m[0];
  const double dt = 2.0, e = std::exp(-cfg.object_rate_per_s * dt);
  o = ctl.step(away, ta + dt, 0.001);
  EXPECT_NEAR(o.object_desired_m[0], away.object_pose[0] + (goal_x - away.object_pose[0]) * (1 - e), 1e-12);
  EXPECT_NEAR(tr.base_start[0] + tr.base_travel[0], cfg.base_start_m[0] + cfg.base_travel_m[0], 1e-15)
      << "the base's goal is kept";
  // anchor_at_next_set() (the application joins a running plant) does the same without a reset
  Controller<double> joined;
  ASSERT_EQ(joined.configure(cfg), nullptr);
  joined.anchor_at_next_set();
  o = joined.step(away, 0.0, 0.001);
  EXPECT_DOUBLE_EQ(o.object_desired_m[0], away.object_pose[0]);
  EXPECT_EQ(joined.anchors(), 1u);
}

TEST_F(Modes, GuardsGoSafe) {
  ctl.step(m, 0.0, 0.001);
  o = ctl.step(m, 0.001, 0.0);
  EXPECT_EQ(o.mode, Mode::kSafe);
  EXPECT_EQ(o.reason, Reason::kBadPeriod);
  ctl.reset();
  ctl.step(m, 0.0, 0.001);
  Measurements<double> nan = m;
  nan.object_rate[0] = std::nan("");
  o = ctl.step(nan, 0.001, 0.001);
  EXPECT_EQ(o.mode, Mode::kSafe);
  EXPECT_EQ(o.reason, Reason::kNonFinite);
  ctl.reset();
  ctl.step(m, 0.0, 0.001);
  ctl.request_safe();
  o = ctl.step(m, 0.001, 0.001);
  EXPECT_EQ(o.mode, Mode::kSafe);
  EXPECT_EQ(o.mode_reason, Reason::kExternalRequest);
}

// Limits: the base force is rotated into the body frame, then each actuator is
// clamped to its range from the scenario; saturated actuators are flagged.
TEST_F(Modes, CommandsAreRotatedAndLimited) {
  m.base_pose[2] = 0.7;  // base rotated: body-frame force differs from the inertial one
  o = ctl.step(m, 0.0, 0.001);  // the paper's t = 0 demand saturates the thrusters
  const auto& Q = ctl.law().Q;
  const Vec2<double> fb = rot2(0.7).transpose() * Q.head<2>();
  for (int i = 0; i < 2; ++i) {
    const double lim = cfg.thrust_limit_N[static_cast<std::size_t>(i)];
    EXPECT_DOUBLE_EQ(o.base_force_body_N[static_cast<std::size_t>(i)], std::clamp(fb(i), -lim, lim));
    EXPECT_EQ((o.saturated >> i) & 1u, std::abs(fb(i)) > lim ? 1u : 0u);
  }
  EXPECT_LE(std::abs(o.base_torque_Nm), cfg.base_torque_limit_Nm);
  for (int j = 0; j < o.n_joints; ++j) EXPECT_LE(std::abs(o.joint_torque_Nm[static_cast<std::size_t>(j)]), 70.0);
}

}  // namespace
}  // namespace mic::test

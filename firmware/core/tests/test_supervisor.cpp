// The supervisor (controller.hpp, config [supervisor]): loss of control is a fault. In run, once
// armed (every quantity within its bound once since the last reset), an object error, task
// error or base rate beyond its bound for violation_cycles CONSECUTIVE cycles
// sends the controller to safe (kLossOfControl, zero thrust, latched); max_holds entries into
// hold within hold_window_s send it to safe (kHoldsTooFrequent). A 0 bound is off, and
// enabled = false is the paper's law alone.
#include "plant.hpp"

namespace mic::test {
namespace {

struct Supervisor : ::testing::Test {
  void SetUp() override {
    cfg = load_or_die("base");
    ASSERT_TRUE(cfg.supervisor_enabled) << "scenarios/base.toml runs with the supervisor on";
    cfg.supervisor_violation_cycles = 5;
    configure();
  }
  void configure() {
    ASSERT_EQ(ctl.configure(cfg), nullptr);
    TestPlant plant(cfg);
    PlantState s = plant.initial(cfg);
    PlantInput u;
    u.Q.setZero(plant.model.nq);
    m = measure<double>(s, u, plant.model.n_manip);
    ASSERT_EQ(ctl.step(m, 0.0, kT).mode, Mode::kRun);
    t = kT;
  }
  Output<double> step(const Measurements<double>& x) {
    const Output<double> o = ctl.step(x, t, kT);
    t += kT;
    return o;
  }
  static constexpr double kT = 0.001;
  ControllerConfig cfg;
  Controller<double> ctl;
  Measurements<double> m;
  double t = 0.0;
};

TEST_F(Supervisor, ObjectErrorBeyondItsBoundForNCyclesGoesSafeWithItsOwnReason) {
  Measurements<double> far = m;
  far.object_pose[0] += cfg.supervisor_object_error_max_m + 1.0;   // e_x = -(bound + 1) m
  for (int k = 1; k < cfg.supervisor_violation_cycles; ++k) ASSERT_EQ(step(far).mode, Mode::kRun) << k;
  const Output<double> o = step(far);
  EXPECT_EQ(o.mode, Mode::kSafe);
  EXPECT_EQ(o.reason, Reason::kLossOfControl);
  EXPECT_EQ(o.mode_reason, Reason::kLossOfControl);
  EXPECT_EQ(o.base_force_body_N[0], 0.0);
  EXPECT_EQ(o.base_force_body_N[1], 0.0);
  EXPECT_EQ(o.base_torque_Nm, 0.0);
  EXPECT_EQ(step(m).mode, Mode::kSafe) << "latched: a good cycle does not leave safe";
  ctl.reset();
  EXPECT_EQ(step(m).mode, Mode::kRun);
}

TEST_F(Supervisor, AControllerStartedFarFromItsTrajectoryIsArmedOnlyOnceWithinTheBounds) {
  // a controller started far from its trajectory without re-anchoring (a fresh configure: the
  // object 3 m from where its trajectory starts; after reset() it would re-anchor there)
  Controller<double> fresh;
  ASSERT_EQ(fresh.configure(cfg), nullptr);
  ctl = fresh;
  Measurements<double> far = m;
  far.object_pose[0] += cfg.supervisor_object_error_max_m + 1.0;
  for (int k = 0; k < 4 * cfg.supervisor_violation_cycles; ++k) ASSERT_EQ(step(far).mode, Mode::kRun) << k;
  ASSERT_EQ(step(m).mode, Mode::kRun);   // within every bound: armed from here on
  Output<double> o;
  for (int k = 0; k < cfg.supervisor_violation_cycles; ++k) o = step(far);
  EXPECT_EQ(o.mode, Mode::kSafe);
  EXPECT_EQ(o.mode_reason, Reason::kLossOfControl);
}

TEST_F(Supervisor, TheCountIsOfConsecutiveCycles) {
  Measurements<double> far = m;
  far.object_pose[1] -= cfg.supervisor_object_error_max_m + 0.5;
  for (int round = 0; round < 4; ++round) {
    for (int k = 1; k < cfg.supervisor_violation_cycles; ++k) ASSERT_EQ(step(far).mode, Mode::kRun);
    ASSERT_EQ(step(m).mode, Mode::kRun) << "one cycle within the bounds restarts the count";
  }
}

TEST_F(Supervisor, BaseSpinBeyondItsRateBoundGoesSafe) {
  Measurements<double> spin = m;
  spin.base_rate[2] = 0.5 * cfg.supervisor_base_rate_max_rad_per_s;
  for (int k = 0; k < 3 * cfg.supervisor_violation_cycles; ++k) ASSERT_EQ(step(spin).mode, Mode::kRun);
  spin.base_rate[2] = -1.5 * cfg.supervisor_base_rate_max_rad_per_s;
  Output<double> o;
  for (int k = 0; k < cfg.supervisor_violation_cycles; ++k) o = step(spin);
  EXPECT_EQ(o.mode, Mode::kSafe);
  EXPECT_EQ(o.mode_reason, Reason::kLossOfControl);
}

TEST_F(Supervisor, BaseAngleErrorUsesTheAngleBoundNotThePositionBound) {
  // psi0 off by 1.0 rad: below the 2 m position bound as a number, above a 0.5 rad angle bound
  cfg.supervisor_task_angle_error_max_rad = 0.5;
  configure();
  Measurements<double> turned = m;
  turned.base_pose[2] += 1.0;
  Output<double> o;
  for (int k = 0; k < cfg.supervisor_violation_cycles; ++k) o = step(turned);
  EXPECT_EQ(o.mode, Mode::kSafe);
  EXPECT_EQ(o.mode_reason, Reason::kLossOfControl);
}

TEST_F(Supervisor, AZeroBoundIsOffAndDisabledIsThePaperLawAlone) {
  cfg.supervisor_object_error_max_m = 0.0;
  configure();
  Measurements<double> far = m;
  far.object_pose[0] += 50.0;
  for (int k = 0; k < 4 * cfg.supervisor_violation_cycles; ++k) ASSERT_EQ(step(far).mode, Mode::kRun) << k;
  cfg.supervisor_object_error_max_m = 2.0;
  cfg.supervisor_enabled = false;
  configure();
  const Output<double> law_alone = step(far);
  for (int k = 0; k < 4 * cfg.supervisor_violation_cycles; ++k) ASSERT_EQ(step(far).mode, Mode::kRun) << k;
  // and the disabled supervisor leaves the law's command as it is: same as a 0-bound run
  cfg.supervisor_enabled = true;
  cfg.supervisor_object_error_max_m = 0.0;
  configure();
  EXPECT_EQ(step(far).base_force_body_N, law_alone.base_force_body_N);
}

TEST_F(Supervisor, TooManyHoldsWithinTheWindowGoSafe) {
  Measurements<double> lost = m;
  lost.joint_status.fresh = false;
  // one hold every 2 cycles: max_holds holds within 2 * max_holds ms << hold_window_s
  Output<double> o;
  for (int h = 1; h < cfg.supervisor_max_holds; ++h) {
    ASSERT_EQ(step(lost).mode, Mode::kHold) << h;
    ASSERT_EQ(step(m).mode, Mode::kRun) << h;
  }
  o = step(lost);
  EXPECT_EQ(o.mode, Mode::kSafe);
  EXPECT_EQ(o.reason, Reason::kHoldsTooFrequent);
  EXPECT_EQ(o.base_torque_Nm, 0.0);
}

TEST_F(Supervisor, HoldsSpreadWiderThanTheWindowAreTolerated) {
  Measurements<double> lost = m;
  lost.ee_force_status[0].fresh = false;
  const int gap = static_cast<int>(cfg.supervisor_hold_window_s / kT / (cfg.supervisor_max_holds - 1)) + 2;
  for (int h = 0; h < 3 * cfg.supervisor_max_holds; ++h) {
    ASSERT_EQ(step(lost).mode, Mode::kHold) << h;
    for (int k = 0; k < gap; ++k) ASSERT_EQ(step(m).mode, Mode::kRun) << h;
  }
}

TEST(SupervisorConfig, BadParametersAreRefusedNamingTheKey) {
  ControllerConfig cfg = load_or_die("base");
  Controller<double> c;
  cfg.supervisor_violation_cycles = 0;
  EXPECT_STREQ(c.configure(cfg), "supervisor.violation_cycles must be >= 1");
  cfg.supervisor_violation_cycles = 1;
  cfg.supervisor_max_holds = kMaxSupervisorHolds + 1;
  EXPECT_STREQ(c.configure(cfg), "supervisor.max_holds must be in [0, 256]");
  cfg.supervisor_max_holds = 1;
  cfg.supervisor_base_rate_max_rad_per_s = -1.0;
  EXPECT_NE(c.configure(cfg), nullptr);
}

}  // namespace
}  // namespace mic::test

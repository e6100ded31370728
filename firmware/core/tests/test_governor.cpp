// The authority governor (mic/governor.hpp) and the contact filter's clean
// start (controller.hpp): the properties they promise.
#include <cmath>

#include "plant.hpp"

namespace mic::test {
namespace {

GovernorParams<double> paper_limits() {
  GovernorParams<double> g;
  g.enabled = true;
  g.share = 0.5;
  g.torque_limit = 20.0;   // the paper's base torque
  g.thrust_limit = 100.0;  // and thrust
  return g;
}

TEST(Governor, BoundIsShareOfTorqueOverLeverOrThrust) {
  // F_max = share * min(tau / |d x u|, thrust): a force along x at 0.43 m above the base CM
  // (the paper's contact) is bounded by 0.5 * 20 / 0.43 N; along y through the base CM the
  // lever is 0 and the thrust bounds it (0.5 * 100 N).
  const auto g = paper_limits();
  double lever = 0;
  const double fx = contact_force_bound(g, Vec2<double>(2.9, 0.4), Vec2<double>(2.0, -0.03),
                                        Vec2<double>(1.0, 0.0), 1.0, &lever);
  EXPECT_NEAR(lever, 0.43, 1e-12);
  EXPECT_NEAR(fx, 0.5 * 20.0 / 0.43, 1e-12);
  const double fy = contact_force_bound(g, Vec2<double>(2.0, 0.4), Vec2<double>(2.0, -0.03),
                                        Vec2<double>(0.0, 1.0), 1.0);
  EXPECT_NEAR(fy, 0.5 * 100.0, 1e-12);
  // the held base torque of a force at the bound never exceeds share * tau_max
  for (double ang = 0.0; ang < 6.28; ang += 0.1) {
    const Vec2<double> u(std::cos(ang), std::sin(ang));
    const Vec2<double> d(0.7, 0.43);
    const double f = contact_force_bound(g, d, Vec2<double>::Zero(), u, 1.0, &lever);
    EXPECT_LE(std::abs(d.x() * u.y() - d.y() * u.x()) * f, g.share * g.torque_limit + 1e-12) << ang;
    EXPECT_LE(f, g.share * g.thrust_limit + 1e-12);
  }
}

TEST(Governor, ReferenceHeldOnTheBoundAndUntouchedInside) {
  // Kp |e| above the bound: the governed reference lies at F_max / Kp from the measured
  // object along e, with the object's rate and zero acceleration; inside the bound the
  // outputs are not written (the paper's law, bit-identical).
  const auto g = paper_limits();
  GovernorState<double> st;
  const Vec2<double> x(2.9, 0.4), xd(0.01, -0.02), pb(2.0, -0.03);
  const Vec2<double> xdes(3.74, 0.4);  // e = 0.84 m, Kp e = 84 N > 23.3 N
  Vec2<double> xg(-1, -1), xgd(-1, -1), xgdd(-1, -1);
  ASSERT_TRUE(govern_reference(g, 100.0, xdes, x, xd, pb, st, &xg, &xgd, &xgdd));
  EXPECT_TRUE(st.active);
  EXPECT_NEAR(100.0 * (xg - x).norm(), st.bound_N, 1e-9);
  EXPECT_NEAR(st.bound_N, 0.5 * 20.0 / 0.43, 1e-9);
  EXPECT_NEAR(xg.y(), 0.4, 1e-15);
  EXPECT_EQ(xgd, xd);
  EXPECT_EQ(xgdd, Vec2<double>::Zero());
  const Vec2<double> near(2.95, 0.4);  // Kp e = 5 N
  Vec2<double> a(7, 7), b(7, 7), c(7, 7);
  EXPECT_FALSE(govern_reference(g, 100.0, near, x, xd, pb, st, &a, &b, &c));
  EXPECT_FALSE(st.active);
  EXPECT_EQ(a, Vec2<double>(7, 7));
}

TEST(Governor, AntiWindupShrinksWhileSaturatedAndRecovers) {
  // s decreases at scale_down_per_s while the base torque saturates, to scale_min at the
  // lowest, and comes back to 1 at scale_up_per_s.
  const auto g = paper_limits();
  GovernorState<double> st;
  for (int k = 0; k < 100; ++k) governor_windup(g, true, 1e-3, st);
  EXPECT_NEAR(st.scale, 1.0 - 0.1 * g.scale_down_per_s, 1e-12);
  for (int k = 0; k < 2000; ++k) governor_windup(g, true, 1e-3, st);
  EXPECT_DOUBLE_EQ(st.scale, g.scale_min);
  for (int k = 0; k < 10000; ++k) governor_windup(g, false, 1e-3, st);
  EXPECT_DOUBLE_EQ(st.scale, 1.0);
}

TEST(Governor, ControllerBaseTorqueStaysBelowItsLimitAgainstAWallForce) {
  // A controller with the governor, at the paper's initial state, with the object pushed
  // 0.8 m behind its desired point (Kp e = 80 N demanded) and that force measured as the
  // contact estimate: the governed reference brings the impedance's demanded force to the
  // bound, and the same step without the governor asks for more. Property: the governed
  // object error is F_max / Kp, F_max = share * min(tau / lever, thrust) of the measured state.
  ControllerConfig cfg = load_or_die("base");
  cfg.authority_governor = true;
  Controller<double> ctl;
  ASSERT_EQ(ctl.configure(cfg), nullptr);
  TestPlant plant(cfg);
  PlantState s = plant.initial(cfg);
  PlantInput u;
  u.Q.setZero(plant.model.nq);
  Measurements<double> m = measure<double>(s, u, plant.model.n_manip);
  m.object_pose[0] -= 0.8;
  Output<double> o;
  ctl.step(m, 0.0, 1e-3, o);
  ASSERT_EQ(o.mode, Mode::kRun);
  const auto& st = ctl.governor();
  ASSERT_TRUE(st.active);
  const double e = std::hypot(o.object_error_m[0], o.object_error_m[1]);
  EXPECT_NEAR(cfg.stiffness_N_per_m * e, st.bound_N, 1e-9);
  const double lever = std::abs(m.object_pose[1] - m.base_pose[1]);
  EXPECT_NEAR(st.lever_m, lever, 1e-3);  // e is almost along x
  EXPECT_LE(st.bound_N, 0.5 * 20.0 / lever * 1.01);
}

TEST(ContactFilterStart, FirstEstimateIsNotHeld) {
  // The filter starts clean (state 0): a first Eq. (28) estimate F1 (one period late: the
  // object's rate jumped before the forces are seen) enters with the filter's one-sample
  // weight a^2 (order 2, a = 1 - exp(-2 pi fc dt)), not as a held value; a later constant
  // input then follows the filter's step response. Regression: priming with F1 held it for
  // ~0.5 s, and it entered every block through U_fc F_c / M_des.
  ControllerConfig cfg = load_or_die("base");  // 1 Hz, order 2
  Controller<double> ctl;
  ASSERT_EQ(ctl.configure(cfg), nullptr);
  TestPlant plant(cfg);
  PlantState s = plant.initial(cfg);
  PlantInput u;
  u.Q.setZero(plant.model.nq);
  Measurements<double> m = measure<double>(s, u, plant.model.n_manip);
  Output<double> o;
  ctl.step(m, 0.0, 1e-3, o);  // init -> run, no history yet
  m.object_rate[0] += 1e-3;   // +1 m/s^2 over one period: raw F_c,x = m_obj * 1 = 3 N
  ctl.step(m, 1e-3, 1e-3, o);
  const double raw = ctl.contact_estimate_raw()(0);
  ASSERT_NEAR(raw, cfg.object_mass_kg * 1.0, 0.05);
  const double a = 1.0 - std::exp(-2.0 * M_PI * cfg.contact_filter_cutoff_Hz * 1e-3);
  EXPECT_NEAR(ctl.contact_estimate()(0), a * a * raw, 1e-9 + 1e-6 * std::abs(raw));
  EXPECT_LT(std::abs(ctl.contact_estimate()(0)), 1e-3 * std::abs(raw));
}

}  // namespace
}  // namespace mic::test

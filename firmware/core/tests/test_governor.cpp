// The authority governor (mic/governor.hpp) and the contact filter's clean
// start (controller.hpp): the properties they promise.
#include <algorithm>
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
    const double f = contact_force_bound(g, d, Vec2<double>(0.0, 0.0), u, 1.0, &lever);
    EXPECT_LE(std::abs(d.x() * u.y() - d.y() * u.x()) * f, g.share * g.torque_limit + 1e-12) << ang;
    EXPECT_LE(f, g.share * g.thrust_limit + 1e-12);
  }
}

TEST(Governor, ReferenceIsUntouchedInsideTheBound) {
  // Where Kp |x_des - x| <= F_max the governor writes nothing and x_g = x_des: the paper's law,
  // bit-identical.
  const auto g = paper_limits();
  const Vec2<double> x(2.9, 0.4), pb(2.0, -0.03), near(2.95, 0.4);  // Kp e = 5 N < 23.3 N
  GovernorState<double> st;
  Vec2<double> a(7, 7), b(7, 7), c(7, 7);
  for (int k = 0; k < 3; ++k) {
    EXPECT_FALSE(govern_reference(g, 100.0, near, x, pb, 1e-3, st, &a, &b, &c));
    EXPECT_FALSE(st.active);
    EXPECT_FALSE(st.engaged);
  }
  EXPECT_EQ(a, Vec2<double>(7, 7));
  EXPECT_EQ(b, Vec2<double>(7, 7));
  EXPECT_EQ(st.xg, near);
}

TEST(Governor, ReferenceEngagesContinuouslyAndSettlesOnTheBound) {
  // A demand above the bound engages the governor with x_g starting at x_des (no jump), then
  // x_g moves toward the object at the retreat speed while the demand is far above the bound,
  // slows as the margin closes, and settles where Kp |x_g - x| = F_max with rate 0; its rate
  // never exceeds the larger of the two speeds and its acceleration output is 0.
  const auto g = paper_limits();
  const double kp = 100.0, dt = 1e-3;
  const Vec2<double> x(2.9, 0.4), pb(2.0, -0.03), xdes(3.74, 0.4);  // Kp e = 84 N > 23.3 N
  GovernorState<double> st;
  Vec2<double> xg = Vec2<double>::Zero(), xgd = Vec2<double>::Zero(), xgdd = Vec2<double>::Zero();
  ASSERT_TRUE(govern_reference(g, kp, xdes, x, pb, dt, st, &xg, &xgd, &xgdd));
  EXPECT_TRUE(st.engaged && st.active);
  EXPECT_NEAR(st.bound_N, 0.5 * 20.0 / 0.43, 1e-9);
  EXPECT_NEAR((xdes - xg).norm(), g.retreat_m_per_s * dt, 1e-12);  // one retreat step from x_des
  EXPECT_NEAR(xgd.x(), -g.retreat_m_per_s, 1e-12);
  EXPECT_NEAR(xg.y(), 0.4, 1e-15);
  EXPECT_EQ(xgdd, Vec2<double>(0.0, 0.0));
  const double vmax = std::max(g.advance_m_per_s, g.retreat_m_per_s);
  for (int k = 0; k < 8000; ++k) {  // (0.84 - 0.233) m at 0.2 m/s, then tau = band / retreat = 0.1 s
    ASSERT_TRUE(govern_reference(g, kp, xdes, x, pb, dt, st, &xg, &xgd, &xgdd));
    ASSERT_LE(xgd.norm(), vmax * (1 + 1e-12)) << k;
  }
  EXPECT_NEAR(kp * (xg - x).norm(), st.bound_N, 1e-9);
  EXPECT_LT(xgd.norm(), 1e-10);
  st.scale = 0.5;  // the bound halves: retreat, at most at retreat_m_per_s
  const Vec2<double> held = xg;
  ASSERT_TRUE(govern_reference(g, kp, xdes, x, pb, dt, st, &xg, &xgd, &xgdd));
  EXPECT_NEAR((held - xg).norm(), g.retreat_m_per_s * dt, 1e-12);
}

TEST(Governor, ReferenceRateCarriesMeasurementNoiseOnlyThroughTheMargin) {
  // Held on the bound, the object measurement jittering by +-1e-4 m each cycle: the reference
  // rate changes by at most (advance / band) * 2e-4 m/s per cycle (its gain from the
  // measurement), not by the jitter over dt (0.2 m/s) as when x_g was put on the bound around
  // the measured object every cycle; the base torque chattered between -3 and -20 N m that way.
  const auto g = paper_limits();
  const double kp = 100.0, dt = 1e-3, jitter = 1e-4;
  const Vec2<double> x(2.9, 0.4), pb(2.0, -0.03), xdes(3.74, 0.4);
  GovernorState<double> st;
  Vec2<double> xg = Vec2<double>::Zero(), xgd = Vec2<double>::Zero(), xgdd = Vec2<double>::Zero();
  for (int k = 0; k < 8000; ++k) govern_reference(g, kp, xdes, x, pb, dt, st, &xg, &xgd, &xgdd);
  double prev = xgd.x(), worst = 0.0;
  for (int k = 0; k < 1000; ++k) {
    const Vec2<double> xm = x + Vec2<double>((k % 2 ? 1.0 : -1.0) * jitter, 0.0);
    ASSERT_TRUE(govern_reference(g, kp, xdes, xm, pb, dt, st, &xg, &xgd, &xgdd));
    worst = std::max(worst, std::abs(xgd.x() - prev));
    prev = xgd.x();
  }
  EXPECT_GT(worst, 0.0);  // the margin does see the measurement
  EXPECT_LE(worst, g.advance_m_per_s / g.band_m * 2 * jitter * 1.05);
  EXPECT_LT(worst, 0.05 * (2 * jitter / dt));
  EXPECT_NEAR(kp * (xg - x).norm(), st.bound_N, kp * 2 * jitter);  // still on the bound
}

TEST(Governor, ReferenceCatchesUpAndReleasesWhenTheDemandFallsInside) {
  // Engaged and held back, then the desired point comes back within the bound (the contact is
  // over): x_g advances toward x_des at most at advance_m_per_s, reaches it, and the governor
  // releases (false, x_g = x_des), with no step larger than one advance step at the release.
  const auto g = paper_limits();
  const double kp = 100.0, dt = 1e-3;
  const Vec2<double> x(2.9, 0.4), pb(2.0, -0.03), far(3.74, 0.4), near(2.95, 0.4);
  GovernorState<double> st;
  Vec2<double> xg = Vec2<double>::Zero(), xgd = Vec2<double>::Zero(), xgdd = Vec2<double>::Zero();
  for (int k = 0; k < 8000; ++k) govern_reference(g, kp, far, x, pb, dt, st, &xg, &xgd, &xgdd);
  ASSERT_TRUE(st.engaged);
  Vec2<double> prev = xg;
  int k = 0;
  for (; k < 5000 && govern_reference(g, kp, near, x, pb, dt, st, &xg, &xgd, &xgdd); ++k) {
    ASSERT_LE((xg - prev).norm(), g.advance_m_per_s * dt * (1 + 1e-12)) << k;
    prev = xg;
  }
  ASSERT_LT(k, 5000) << "never released";
  EXPECT_FALSE(st.engaged);
  EXPECT_EQ(st.xg, near);
  EXPECT_LE((near - prev).norm(), g.advance_m_per_s * dt * (1 + 1e-12));
  // |x_g(engaged end) - near| = 0.233 - 0.05 m at <= 0.5 m/s: at least 0.37 s
  EXPECT_GE(k, static_cast<int>(0.18 / (g.advance_m_per_s * dt)));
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

TEST(Governor, InertiaGrowsWhileTheThrustSaturatesAndReturnsToThePapers) {
  // The law's M_des factor: + inertia_up_per_s while the thrust saturates, up to inertia_max;
  // - inertia_down_per_s while it does not, down to exactly 1 (the paper's impedance).
  const auto g = paper_limits();
  GovernorState<double> st;
  for (int k = 0; k < 100; ++k) governor_inertia(g, false, 1e-3, st);
  EXPECT_EQ(st.inertia, 1.0);  // never below the paper's M_des
  for (int k = 0; k < 100; ++k) governor_inertia(g, true, 1e-3, st);
  EXPECT_NEAR(st.inertia, 1.0 + 0.1 * g.inertia_up_per_s, 1e-12);
  for (int k = 0; k < 10000; ++k) governor_inertia(g, true, 1e-3, st);
  EXPECT_DOUBLE_EQ(st.inertia, g.inertia_max);
  for (int k = 0; k < 100; ++k) governor_inertia(g, false, 1e-3, st);
  EXPECT_NEAR(st.inertia, g.inertia_max - 0.1 * g.inertia_down_per_s, 1e-12);
  for (int k = 0; k < 100000; ++k) governor_inertia(g, false, 1e-3, st);
  EXPECT_EQ(st.inertia, 1.0);
}

TEST(Governor, ContactEstimateIsLimitedToWhatTheBaseCanHoldAlongIt) {
  // |F| <= estimate_limit * F_max(direction of F) at scale 1, direction kept; a force inside
  // the limit passes bit-identical.
  const auto g = paper_limits();
  const Vec2<double> x(2.9, 0.4), pb(2.0, -0.03);
  const double fmax_x = 0.5 * 20.0 / 0.43;
  const Vec2<double> inside(-0.9 * g.estimate_limit * fmax_x, 0.0);
  EXPECT_EQ(limit_contact_estimate(g, inside, x, pb), inside);
  const Vec2<double> impact(-183.0, 0.0);  // an impact peak at M_des 0.2
  const Vec2<double> lim = limit_contact_estimate(g, impact, x, pb);
  EXPECT_NEAR(lim.x(), -g.estimate_limit * fmax_x, 1e-9);
  EXPECT_EQ(lim.y(), 0.0);
  for (double ang = 0.0; ang < 6.28; ang += 0.1) {
    const Vec2<double> f = 500.0 * Vec2<double>(std::cos(ang), std::sin(ang));
    const Vec2<double> l = limit_contact_estimate(g, f, x, pb);
    const double bound = contact_force_bound(g, x, pb, Vec2<double>(f / f.norm()), 1.0);
    EXPECT_NEAR(l.norm(), g.estimate_limit * bound, 1e-9 * bound) << ang;
    EXPECT_NEAR(l.x() * f.y() - l.y() * f.x(), 0.0, 1e-9) << ang;  // same direction
    EXPECT_GT(l.dot(f), 0.0) << ang;
  }
  const Vec2<double> zero = Vec2<double>::Zero();
  EXPECT_EQ(limit_contact_estimate(g, zero, x, pb), zero);
}

TEST(Governor, ControllerDemandSettlesOnTheBoundAgainstAWallForce) {
  // A controller with the governor at the paper's initial state, the object held 0.8 m behind
  // its desired point (Kp e = 80 N demanded), repeated for 17 s: the governed reference comes back to
  // the bound, Kp |e| = F_max = share * min(tau / lever, thrust) of the measured state, and
  // stays there; the lever is the measured arm of the force about the base CM.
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
  for (int k = 0; k < 17000; ++k) ctl.step(m, 0.0, 1e-3, o);  // retreat <= 0.05 m/s: 0.8 m in < 16 s
  ASSERT_EQ(o.mode, Mode::kRun);
  const auto& st = ctl.governor();
  ASSERT_TRUE(st.active);
  const double e = std::hypot(o.object_error_m[0], o.object_error_m[1]);
  // within 1 % of the bound: the measurement stands still here while the base's desired point
  // moves with the object's, so the base torque saturates and the anti-windup moves the bound;
  // x_g follows it with the time constant band / speed
  EXPECT_NEAR(cfg.stiffness_N_per_m * e, st.bound_N, 0.01 * st.bound_N);
  const double lever = std::abs(m.object_pose[1] - m.base_pose[1]);
  EXPECT_NEAR(st.lever_m, lever, 5e-3);  // e is almost along x
  EXPECT_LE(st.bound_N, 0.5 * 20.0 / st.lever_m * (1 + 1e-12));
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

// Closed loop with the model as its own plant (tests/plant.hpp):
//  - Eq. (27): every task coordinate and the object follow
//    M_des e'' + Kd e' + Kp e = 0; identified natural frequency and damping
//    within 1 % of sqrt(Kp/M_des) and Kd / (2 sqrt(Kp M_des));
//  - Eq. (39): a constant generalized disturbance gives the steady error
//    e_ss = -(M_des/Kp) Htilde^-1 Qtilde_dist;
//  - float against double over a 10 s closed loop;
//  - the contact-force estimator (Eq. 28-30) in steady contact.
#include "plant.hpp"

#include <cstdio>
#include <functional>

namespace mic::test {
namespace {

class ImpedanceEq27 : public ::testing::TestWithParam<double> {};

TEST_P(ImpedanceEq27, EverySubsystemFollowsTheDesignedImpedance) {
  const double mdes = GetParam();
  ControllerConfig cfg = load_or_die("base");
  cfg.desired_mass_kg = mdes;
  Controller<double> ctl;
  ASSERT_EQ(ctl.configure(cfg), nullptr);
  TestPlant plant(cfg);
  PlantState s = perturbed_initial(plant, cfg, 0.05);  // an initial error on every axis, moving
  ContinuousLaw law(plant, ctl);
  const double h = 1e-4;
  const double T = 4.0;
  const int n = plant.model.nq + 2;
  std::vector<std::vector<double>> e(static_cast<std::size_t>(n));
  const int steps = static_cast<int>(T / h);
  for (int k = 0; k <= steps; ++k) {
    const Eigen::VectorXd ek = errors(plant, law.tr, s, s.t);
    for (int i = 0; i < n; ++i) e[static_cast<std::size_t>(i)].push_back(ek(i));
    plant.rk4(s, h, [&](const PlantState& x) { return law(x, x.t); });
  }
  const double wn = std::sqrt(cfg.stiffness_N_per_m / mdes);
  const double zeta = cfg.damping_Ns_per_m / (2 * std::sqrt(cfg.stiffness_N_per_m * mdes));
  for (int i = 0; i < n; ++i) {
    const Fit f = identify(e[static_cast<std::size_t>(i)], h);
    std::printf("M_des %.2f axis %d: wn %.5f (design %.5f), zeta %.5f (design %.5f)\n", mdes, i, f.wn, wn,
                f.zeta, zeta);
    EXPECT_NEAR(f.wn / wn, 1.0, 0.01) << "axis " << i;
    EXPECT_NEAR(f.zeta / zeta, 1.0, 0.01) << "axis " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(Mdes, ImpedanceEq27, ::testing::Values(1.0, 0.5, 0.2, 0.15));

/// Runs Controller<S> at its scenario rate against the test plant (ZOH
/// commands, RK4 sub-steps), calling `each(t, state, output)` per cycle.
template <class S, class Each>
void run_sampled(const ControllerConfig& cfg, TestPlant& plant, PlantState& s, double T, int substeps,
                 Each&& each) {
  Controller<S> ctl;
  ASSERT_EQ(ctl.configure(cfg), nullptr);
  const double period = 1.0 / cfg.rate_Hz;
  const int n = plant.model.nq;
  PlantInput u;
  u.Q.setZero(n);
  const int cycles = static_cast<int>(T * cfg.rate_Hz + 0.5);
  for (int k = 0; k < cycles; ++k) {
    const Output<S> o = ctl.step(measure<S>(s, u, plant.model.n_manip), s.t, period);
    ASSERT_NE(o.mode, Mode::kSafe) << to_string(o.mode_reason);
    u = input_from(o, s, n);
    each(s, o, ctl);
    for (int j = 0; j < substeps; ++j) plant.rk4(s, period / substeps, [&](const PlantState&) { return u; });
  }
}

// The same identification with the real Controller<double> at 1 kHz (zero-order
// hold). Sampling shifts the fast pole of the overdamped cases (for M_des = 0.15
// it is at 128 rad/s, omega*h = 0.13), so this test states the size of that
// effect rather than the 1 % of the continuous law above.
TEST(SampledImpedance, ControllerAt1kHzStaysCloseToEq27) {
  for (const double mdes : {1.0, 0.15}) {
    ControllerConfig cfg = load_or_die("base");
    cfg.desired_mass_kg = mdes;
    cfg.contact_estimator = ContactEstimator::kCommanded;  // no contact: keeps F_c estimate at 0
    TestPlant plant(cfg);
    PlantState s = plant.initial(cfg);
    // Hold the initial pose (the paper's trajectories start at 0.6-0.8 m/s from
    // rest and saturate the thrusters, which would hide the impedance).
    cfg.object_travel_m = {0.0, 0.0};
    cfg.base_travel_m = {0.0, 0.0};
    cfg.object_start_m = {s.y(0), s.y(1)};
    cfg.base_start_m = {s.q(0), s.q(1)};
    std::mt19937_64 rng(5);
    s.q += random_vec(rng, plant.model.nq, 0.002);
    s.y.head<2>() += Vec2<double>(0.002, -0.002);
    Controller<double> ref;
    ASSERT_EQ(ref.configure(cfg), nullptr);
    const int n = plant.model.nq + 2;
    std::vector<std::vector<double>> e(static_cast<std::size_t>(n));
    const int sub = 10;
    double h = 1.0 / cfg.rate_Hz / sub;
    Controller<double> ctl;
    ASSERT_EQ(ctl.configure(cfg), nullptr);
    PlantInput u;
    u.Q.setZero(plant.model.nq);
    for (int k = 0; k < 3000; ++k) {
      const Output<double> o = ctl.step(measure<double>(s, u, plant.model.n_manip), s.t, 1.0 / cfg.rate_Hz);
      ASSERT_EQ(o.saturated, 0u) << "t = " << s.t;
      u = input_from(o, s, plant.model.nq);
      for (int j = 0; j < sub; ++j) {
        const Eigen::VectorXd ek = errors(plant, ref.trajectory(), s, s.t);
        for (int i = 0; i < n; ++i) e[static_cast<std::size_t>(i)].push_back(ek(i));
        plant.rk4(s, h, [&](const PlantState&) { return u; });
      }
    }
    const double wn = std::sqrt(cfg.stiffness_N_per_m / mdes);
    const double zeta = cfg.damping_Ns_per_m / (2 * std::sqrt(cfg.stiffness_N_per_m * mdes));
    double worst_wn = 0, worst_z = 0;
    for (int i = 0; i < n; ++i) {
      const Fit f = identify(e[static_cast<std::size_t>(i)], h);
      worst_wn = std::max(worst_wn, std::abs(f.wn / wn - 1));
      worst_z = std::max(worst_z, std::abs(f.zeta / zeta - 1));
    }
    std::printf("1 kHz ZOH, M_des %.2f: worst |wn/wn_design - 1| = %.4f, |zeta/zeta_design - 1| = %.4f\n", mdes,
                worst_wn, worst_z);
    EXPECT_LT(worst_wn, mdes >= 1.0 ? 0.02 : 0.10);
    EXPECT_LT(worst_z, mdes >= 1.0 ? 0.02 : 0.10);
  }
}

// Eq. (39): with a constant generalized disturbance Q_dist (the paper's base
// and arm-2 loads mapped by Eq. 32 at the initial state) and a constant
// set-point, the steady error is e_ss = -(M_des/Kp) Htilde^-1 Jc^-T Q_dist
// = -(M_des/Kp) Jc H^-1 Q_dist at the final state.
TEST(DisturbanceEq39, SteadyErrorMatchesAndScalesWithMdes) {
  std::vector<double> norms;
  for (const double mdes : {1.0, 0.15}) {
    ControllerConfig cfg = load_or_die("base");
    cfg.desired_mass_kg = mdes;
    TestPlant plant(cfg);
    PlantState s = plant.initial(cfg);
    // Hold the initial pose.
    Controller<double> c0;
    ASSERT_EQ(c0.configure(cfg), nullptr);
    Data<double> d(plant.model);
    forward_kinematics(plant.model, d, s.q, s.qd);
    cfg.object_travel_m = {0.0, 0.0};
    cfg.base_travel_m = {0.0, 0.0};
    cfg.object_start_m = {s.y(0), s.y(1)};
    cfg.base_start_m = {s.q(0), s.q(1)};
    Controller<double> ctl;
    ASSERT_EQ(ctl.configure(cfg), nullptr);
    // Q_dist: 50 N, 50 N and 50 N m on the base at body point (0.5, 0.5); 50 N, 50 N at arm 2's joint 2.
    Jac3N<double> J;
    const Vec2<double> pb = s.q.head<2>() + rot2(s.q(2)) * Vec2<double>(0.5, 0.5);
    body_point_jacobian(plant.model, d, 0, pb, J);
    VecN<double> qdist = J.transpose() * Vec3<double>(50, 50, 50);
    const int b22 = plant.model.app[1].first_col + 1 - 2;
    body_point_jacobian(plant.model, d, b22, d.joint_pos[static_cast<std::size_t>(b22)], J);
    qdist += J.topRows<2>().transpose() * Vec2<double>(50, 50);
    plant.q_dist = qdist;
    ContinuousLaw law(plant, ctl);
    const double h = 1e-3;
    for (int k = 0; k < 20000; ++k) plant.rk4(s, h, [&](const PlantState& x) { return law(x, x.t); });
    const Eigen::VectorXd e = errors(plant, law.tr, s, s.t);
    compute_all(plant.model, d, s.q, s.qd);
    const VecN<double> pred = -(mdes / cfg.stiffness_N_per_m) * (d.Jc * d.H.ldlt().solve(qdist));
    const double scale = pred.cwiseAbs().maxCoeff();
    const double resid = (e.head(plant.model.nq) - pred).cwiseAbs().maxCoeff();
    std::printf("Eq. 39, M_des %.2f: |e_ss|max %.6e, residual vs prediction %.3e (relative %.2e); object e %.2e\n",
                mdes, scale, resid, resid / scale, e.tail<2>().cwiseAbs().maxCoeff());
    EXPECT_LT(resid, 0.01 * scale);
    EXPECT_LT(s.qd.cwiseAbs().maxCoeff(), 1e-6) << "not at steady state";
    EXPECT_LT(e.tail<2>().cwiseAbs().maxCoeff(), 1e-9) << "the object is not disturbed";
    norms.push_back(e.head(plant.model.nq).norm());
  }
  // Eq. (39): the disturbance-driven error scales with M_des (0.15 / 1).
  EXPECT_NEAR(norms[1] / norms[0], 0.15, 0.15 * 0.05);
}

// float against double: the same 10 s closed loop (paper's scenario, no
// contact), Controller<float> and Controller<double> each with a double plant.
TEST(FloatVsDouble, TenSecondClosedLoopAgreesTo1e4) {
  const ControllerConfig cfg = load_or_die("base");
  TestPlant pd(cfg), pf(cfg);
  PlantState sd = pd.initial(cfg), sf = pf.initial(cfg);
  std::vector<Eigen::VectorXd> xd, xf, ed, ef;
  Data<double> d(pd.model);
  auto rec = [&](std::vector<Eigen::VectorXd>& xs, std::vector<Eigen::VectorXd>& es) {
    return [&](const PlantState& s, const auto& o, const auto&) {
      forward_kinematics(pd.model, d, s.q, s.qd);
      output_jacobian(pd.model, d);
      xs.push_back(Eigen::VectorXd(d.xt));
      Eigen::VectorXd e(o.n_task);
      for (int i = 0; i < o.n_task; ++i) e(i) = static_cast<double>(o.task_error[static_cast<std::size_t>(i)]);
      es.push_back(e);
    };
  };
  run_sampled<double>(cfg, pd, sd, 10.0, 2, rec(xd, ed));
  run_sampled<float>(cfg, pf, sf, 10.0, 2, rec(xf, ef));
  ASSERT_EQ(xd.size(), xf.size());
  double dx = 0, range = 0, de = 0, erange = 0;
  for (std::size_t k = 0; k < xd.size(); ++k) {
    dx = std::max(dx, (xd[k] - xf[k]).cwiseAbs().maxCoeff());
    range = std::max(range, (xd[k] - xd[0]).cwiseAbs().maxCoeff());
    de = std::max(de, (ed[k] - ef[k]).cwiseAbs().maxCoeff());
    erange = std::max(erange, ed[k].cwiseAbs().maxCoeff());
  }
  std::printf("float vs double, 10 s: max |dXtilde| %.3e over a motion of %.3f (relative %.2e); "
              "max |d error| %.3e of max |error| %.3e (relative %.2e)\n",
              dx, range, dx / range, de, erange, de / erange);
  EXPECT_LT(dx / range, 1e-4);
  EXPECT_LT(de / erange, 1e-2);
}

// Eq. (28): a known constant contact wrench on the object is recovered within
// 2 % once the contact is steady, the law using the estimate (closed loop).
// Eq. (30a) at the paper's M_des = 1. Eq. (30b) and the "desired" alternative
// of Eq. (29) feed the estimate back with the factor (1 - M/M_des) one period
// late; with M = 3 kg and M_des = 1 that loop is unstable at 1 kHz (measured:
// the estimate diverges), so they are checked at M_des = M = 3, where the
// factor vanishes. The "commanded" alternative is blind in this plant (the
// end-effector forces equal the commanded ones, so Eq. 28 returns the
// previous estimate) and is not checked here.
TEST(ContactEstimator, RecoversKnownSteadyContactWithin2Percent) {
  const Vec3<double> fc(-30.0, 12.0, 0.0);
  const std::pair<ContactEstimator, double> cases[] = {{ContactEstimator::kFdVelocity, 1.0},
                                                       {ContactEstimator::kFdPosition, 3.0},
                                                       {ContactEstimator::kDesired, 3.0}};
  for (const auto& [est, mdes] : cases) {
    ControllerConfig cfg = load_or_die("base");
    cfg.contact_estimator = est;
    cfg.desired_mass_kg = mdes;
    cfg.object_travel_m = {0.1, 0.0};
    cfg.base_travel_m = {0.1, 0.0};
    TestPlant plant(cfg);
    plant.contact = [&](const PlantState& st) { return st.t > 1.0 ? fc : Vec3<double>::Zero(); };
    PlantState s = plant.initial(cfg);
    Vec3<double> last = Vec3<double>::Zero();
    Vec2<double> e = Vec2<double>::Zero(), xd = Vec2<double>::Zero(), x = Vec2<double>::Zero();
    run_sampled<double>(cfg, plant, s, 15.0, 4, [&](const PlantState&, const Output<double>& o, const auto&) {
      last = Vec3<double>(o.contact_force_est[0], o.contact_force_est[1], o.contact_force_est[2]);
      e = Vec2<double>(o.object_error_m[0], o.object_error_m[1]);
    });
    (void)xd;
    (void)x;
    const double rel = (last.head<2>() - fc.head<2>()).norm() / fc.head<2>().norm();
    std::printf("estimator %d (M_des %.0f): F_c hat (%.4f, %.4f) N vs (%.1f, %.1f) N, rel %.2e; object error (%.5f, %.5f) m\n",
                static_cast<int>(est), mdes, last(0), last(1), fc(0), fc(1), rel, e(0), e(1));
    EXPECT_LT(rel, 0.02);
    // Eq. (16) in steady state: Kp e = -F_c.
    EXPECT_NEAR(e(0), -fc(0) / cfg.stiffness_N_per_m, 0.02 * std::abs(fc(0)) / cfg.stiffness_N_per_m);
    EXPECT_NEAR(e(1), -fc(1) / cfg.stiffness_N_per_m, 0.02 * std::abs(fc(1)) / cfg.stiffness_N_per_m);
  }
}

// The contact tests' setting: a short approach (0.2 m at rate 0.5 for object and base).
void short_approach(ControllerConfig& cfg) {
  cfg.object_travel_m = {0.2, 0.0};
  cfg.base_travel_m = {0.2, 0.0};
  cfg.object_rate_per_s = 0.5;
  cfg.base_rate_per_s = 0.5;
}

// A frictionless wall of stiffness k_w (N/m) 0.15 m ahead of the object's right grasp edge in
// the state s0, touched by that edge: the force on the object at its CM (fx, fy, nz).
std::function<Vec3<double>(const PlantState&)> wall_ahead(const TestPlant& plant, const PlantState& s0,
                                                          double k_w) {
  const double xw = s0.y(0) + 0.2 + 0.15;
  const Vec2<double> grasp = plant.obj.grasp[1];
  return [xw, grasp, k_w](const PlantState& st) {
    const Vec2<double> edge = st.y.head<2>() + rot2(st.y(2)) * grasp;
    const double pen = edge.x() - xw;
    Vec3<double> f = Vec3<double>::Zero();
    if (pen > 0) {
      f(0) = -k_w * pen;
      f(2) = cross2<double>(edge - st.y.head<2>(), f.head<2>());
    }
    return f;
  };
}

// A unilateral wall touched by the object's right grasp edge, estimator
// Eq. (30a). In steady contact the estimate matches the wall force within 2 %.
// k_w = 1e4 N/m: with the paper's 1e5 N/m the 1 kHz sampled loop (ideal force
// transmission) chatters on the wall instead of settling (measured; the paper
// integrated the law in continuous time).
TEST(ContactEstimator, WallContactSteadyStateWithin2Percent) {
  ControllerConfig cfg = load_or_die("base");
  short_approach(cfg);
  TestPlant plant(cfg);
  PlantState s = plant.initial(cfg);
  plant.contact = wall_ahead(plant, s, 1e4);
  Vec3<double> est = Vec3<double>::Zero(), tru = Vec3<double>::Zero();
  run_sampled<double>(cfg, plant, s, 20.0, 10, [&](const PlantState& st, const Output<double>& o, const auto&) {
    est = Vec3<double>(o.contact_force_est[0], o.contact_force_est[1], o.contact_force_est[2]);
    tru = plant.contact(st);
  });
  std::printf("wall: F_c hat %.4f N, true %.4f N (n: %.4f vs %.4f N m)\n", est(0), tru(0), est(2), tru(2));
  ASSERT_LT(tru(0), -1.0) << "no steady contact reached";
  EXPECT_NEAR(est(0), tru(0), 0.02 * std::abs(tru(0)));
}


// The contact fix (README "Departures from the paper and why"): the paper's
// k_w = 1e5 N/m wall, touched by the object's right grasp edge, in the core's
// test plant (ideal force transmission, 1 kHz). Without a filter the
// one-period-late Eq. (28) estimate, fed back with the gain M/M_des - 1 (Eq. 17),
// makes the object bounce on the wall; with the scenario's low-pass (1 Hz,
// order 2) it settles: one steady contact, the Eq. (16) balance Kp e = -F_c,
// and the estimate equal to the wall force.
struct WallRun {
  double peak = 0, mean_last = 0, std_last = 0, ex_last = 0, est_last = 0;
  int breaks = 0;
};

WallRun run_wall(double cutoff_Hz, int order, double mdes) {
  ControllerConfig cfg = load_or_die("base");
  cfg.desired_mass_kg = mdes;
  cfg.contact_filter_cutoff_Hz = cutoff_Hz;
  cfg.contact_filter_order = order;
  short_approach(cfg);
  TestPlant plant(cfg);
  PlantState s = plant.initial(cfg);
  plant.contact = wall_ahead(plant, s, 1e5);
  WallRun r;
  std::vector<double> last;
  bool in = false;
  const double T = 12.0;
  run_sampled<double>(cfg, plant, s, T, 10, [&](const PlantState& st, const Output<double>& o, const auto&) {
    const double f = plant.contact(st)(0);
    r.peak = std::min(r.peak, f);
    if (in && !(f < 0)) ++r.breaks;
    in = f < 0;
    if (st.t > T - 2.0) last.push_back(f);
    r.ex_last = o.object_error_m[0];
    r.est_last = o.contact_force_est[0];
  });
  for (double f : last) r.mean_last += f / static_cast<double>(last.size());
  for (double f : last) r.std_last += (f - r.mean_last) * (f - r.mean_last) / static_cast<double>(last.size());
  r.std_last = std::sqrt(r.std_last);
  return r;
}

TEST(ContactFilter, StiffWallSettlesWithFilterAndBouncesWithout) {
  const WallRun raw = run_wall(0.0, 1, 1.0);
  std::printf("k_w 1e5, M_des 1, no filter: peak %.1f N, %d contact breaks, last 2 s: F %.2f +- %.2f N\n",
              raw.peak, raw.breaks, raw.mean_last, raw.std_last);
  EXPECT_GT(raw.breaks, 50) << "the unfiltered loop was expected to bounce (README, measured)";
  for (const double mdes : {1.0, 0.5, 0.2}) {
    const ControllerConfig base = load_or_die("base");
    const WallRun r = run_wall(base.contact_filter_cutoff_Hz, base.contact_filter_order, mdes);
    const double kp = base.stiffness_N_per_m;
    std::printf("k_w 1e5, M_des %.1f, %.1f Hz order %d: peak %.1f N, %d contact breaks, last 2 s: F %.3f +- %.4f N, "
                "Kp e_x %.3f N, F_c hat %.3f N\n",
                mdes, base.contact_filter_cutoff_Hz, base.contact_filter_order, r.peak, r.breaks, r.mean_last,
                r.std_last, kp * r.ex_last, r.est_last);
    ASSERT_LT(r.mean_last, -1.0) << "no steady contact reached";
    EXPECT_LE(r.breaks, 8);  // a few rebounds of the first impact (measured 5, 2, 1), then steady
    EXPECT_LT(r.std_last, 0.01 * std::abs(r.mean_last));
    EXPECT_NEAR(kp * r.ex_last, -r.mean_last, 0.02 * std::abs(r.mean_last));  // Eq. (16), steady
    EXPECT_NEAR(r.est_last, r.mean_last, 0.02 * std::abs(r.mean_last));      // Eq. (28)
  }
}

TEST(AntennaOffset, DesiredAngleIsTheInitialAnglePlusTheOffset) {
  // trajectory.antenna_angle_offset_rad: each antenna's desired absolute angle is its initial
  // absolute angle (base angle + its joint angles) plus the offset, so at the initial state its
  // task error is the offset; the manipulators' and the base's rows do not change.
  ControllerConfig cfg = load_or_die("base");
  TestPlant plant(cfg);
  const PlantState s = plant.initial(cfg);
  PlantInput u;
  u.Q.setZero(plant.model.nq);
  const Measurements<double> m = measure<double>(s, u, plant.model.n_manip);
  Output<double> o0, o1;
  Controller<double> c0, c1;
  ASSERT_EQ(c0.configure(cfg), nullptr);
  cfg.antenna_angle_offset_rad = 0.1;
  ASSERT_EQ(c1.configure(cfg), nullptr);
  c0.step(m, 0.0, 1e-3, o0);
  c1.step(m, 0.0, 1e-3, o1);
  int antennas = 0;
  for (int ia = 0; ia < c1.model().n_app; ++ia) {
    const auto& a = c1.model().app[static_cast<std::size_t>(ia)];
    const int r = a.out_row;
    if (a.role == Role::kAntenna) {
      ++antennas;
      EXPECT_NEAR(c0.law().et(r), 0.0, 1e-12);
      EXPECT_NEAR(c1.law().et(r), 0.1, 1e-12);
    } else {
      EXPECT_EQ(c1.law().et.segment<2>(r), c0.law().et.segment<2>(r));
    }
  }
  EXPECT_EQ(antennas, 1);
  EXPECT_EQ(c1.law().et.head<3>(), c0.law().et.head<3>());
}

}  // namespace
}  // namespace mic::test

// The laws beside MIC (mic/laws.hpp, docs/laws.md) on the controller's own model as the plant
// (tests/plant.hpp: the model's rigid-body tree, the object as a free rigid body, ideal force
// transmission of the forces each law requires):
//  - every law's closed-loop error equation, at random states, to 1e-6 (relative);
//  - OIC: the object follows the designed impedance; the end-effectors follow the object
//    rigidly (their error minus the object's is linear in time), not their own impedance;
//  - decentralized: each unloaded end-effector follows its own designed impedance;
//  - the scenario key, the start-up check and the cycles without heap for every law.
#include "plant.hpp"

#include <cstdio>

namespace mic::test {
namespace {

/// Largest |r_i| / (1 + scale_i) seen.
struct Worst {
  double v = 0.0;
  int count = 0;
  void add(double r, double scale) {
    v = std::max(v, std::abs(r) / (1.0 + std::abs(scale)));
    ++count;
  }
};

class LawErrorEquation : public ::testing::TestWithParam<Law> {};

TEST_P(LawErrorEquation, HoldsAtRandomStatesOnTheControllersModel) {
  const Law law = GetParam();
  ControllerConfig cfg = load_or_die("base");
  cfg.law = law;
  cfg.desired_mass_kg = 0.5;
  cfg.internal_force_N = law == Law::kOic ? 7.0 : 0.0;
  Controller<double> ctl;
  ASSERT_EQ(ctl.configure(cfg), nullptr);
  TestPlant plant(cfg);
  Vec3<double> fc = Vec3<double>::Zero();
  plant.contact = [&](const PlantState&) { return fc; };
  ContinuousLaw cl(plant, ctl);
  const Model<double>& m = plant.model;
  const int n = m.nq;
  const double md = cl.g.m_des, kp = cl.g.kp, kd = cl.g.kd;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> ut(0.0, 10.0);
  Worst obj, ee, base, antenna, task, internal;
  for (int k = 0; k < 50; ++k) {  // 50 states
    PlantState s = plant.initial(cfg);
    s.q += random_vec(rng, n, 0.2);
    s.qd = random_vec(rng, n, 0.3);
    s.y += Vec3<double>(random_vec(rng, 3, 0.05));
    s.yd = Vec3<double>(random_vec(rng, 3, 0.1));
    fc = Vec3<double>(random_vec(rng, 3, 10.0));
    const PlantInput u = cl(s, ut(rng));
    VecN<double> qdd;
    Vec3<double> ydd;
    plant.accel(s, u, qdd, ydd);
    const VecN<double> xdd = cl.d.Jc * qdd + cl.d.Jcdot_qdot;  // the task accelerations that result
    const LawOutput<double>& o = cl.out;
    const Desired<double>& des = cl.des;
    // the object: M_des e'' + Kd e' + Kp e + F_c = 0 (Eq. 16, 27) under MIC and OIC
    if (law == Law::kMic || law == Law::kOic) {
      for (int i = 0; i < 2; ++i)
        obj.add(md * (des.x_ddot(i) - ydd(i)) + kd * o.e_dot(i) + kp * o.e(i) + fc(i), kp * o.e(i) + fc(i));
    }
    VecN<double> ufc = VecN<double>::Zero(n);
    add_ufc_fc(m, fc, cl.g.ufc_base, ufc);
    for (int ia = 0; ia < m.n_app; ++ia) {
      const auto& a = m.app[static_cast<std::size_t>(ia)];
      const int rows = a.role == Role::kManipulator ? 2 : 1;
      for (int r = a.out_row; r < a.out_row + rows; ++r) {
        const double imp = md * (des.xt_ddot(r) - xdd(r)) + kd * o.et_dot(r) + kp * o.et(r);
        if (law == Law::kMic) {
          (a.role == Role::kManipulator ? ee : antenna).add(imp + ufc(r), kp * o.et(r) + ufc(r));
        } else if (a.role == Role::kAntenna) {
          // OIC, decentralized: a PD on the antenna's absolute angle (its joint torque)
          if (law != Law::kJtPd)
            antenna.add(u.Q(a.first_col) - (kp * o.et(r) + kd * o.et_dot(r)), kp * o.et(r));
        } else if (law == Law::kOic) {
          ee.add(xdd(r) - o.x_ddot_cmd(r - a.out_row), o.x_ddot_cmd(r - a.out_row));  // rigid grasp
        } else if (law == Law::kDecentralized) {
          ee.add(imp, kp * o.et(r));  // each end-effector its own impedance, unloaded
        }
      }
    }
    if (law == Law::kMic) {
      for (int r = 0; r < 3; ++r) base.add(md * (des.xt_ddot(r) - xdd(r)) + kd * o.et_dot(r) + kp * o.et(r) + ufc(r), kp * o.et(r));
    } else if (law != Law::kJtPd) {
      // the base's generalized force (thrusters, reaction torque) is a PD on its own trajectory
      for (int r = 0; r < 3; ++r) base.add(u.Q(r) - (kp * o.et(r) + kd * o.et_dot(r)), kp * o.et(r));
    }
    if (law == Law::kJtPd) {
      // Htilde X~'' + Ctilde = Kp e~ + Kd e~' (Eq. 4 with Qtilde = the PD; no end-effector load)
      const VecN<double> lhs = cl.d.Htilde * xdd + cl.d.Ctilde;
      for (int r = 0; r < n; ++r) task.add(lhs(r) - (kp * o.et(r) + kd * o.et_dot(r)), kp * o.et(r));
    }
    if (law == Law::kOic) {
      // the required forces give the object exactly the commanded wrench: G F_e,req = M x''_cmd + F_w - F_c,
      // the squeeze adds nothing to it, and it is there: F_1 - F_2 along the grasp line = 2 f_int
      Vec2<double> sum = Vec2<double>::Zero();
      for (int i = 0; i < m.n_manip; ++i) sum += o.fe_req.segment<2>(2 * i);
      const Vec2<double> want = (plant.obj.mass + plant.obj.source_mass) * o.x_ddot_cmd +
                                object_nonlinear2(plant.obj, s.y(2), s.yd(2), 0.0) - fc.head<2>();
      for (int i = 0; i < 2; ++i) internal.add(sum(i) - want(i), want(i));
      const Mat2<double> rr = rot2(s.y(2));
      const Vec2<double> line = (rr * (plant.obj.grasp[1] - plant.obj.grasp[0])).normalized();
      internal.add(line.dot(o.fe_req.segment<2>(0) - o.fe_req.segment<2>(2)) - 2 * cfg.internal_force_N, 7.0);
    }
  }
  std::printf("%s: worst relative residual object %.2e, end-effectors %.2e, base %.2e, antenna %.2e, "
              "task %.2e, object wrench %.2e\n",
              to_string(law), obj.v, ee.v, base.v, antenna.v, task.v, internal.v);
  for (const double w : {obj.v, ee.v, base.v, antenna.v, task.v, internal.v}) EXPECT_LT(w, 1e-6);
  // every equation the law claims was checked at every state
  const int states = 50;
  EXPECT_EQ(obj.count, law == Law::kMic || law == Law::kOic ? 2 * states : 0);
  EXPECT_EQ(ee.count, law == Law::kJtPd ? 0 : 2 * m.n_manip * states);
  EXPECT_EQ(base.count, law == Law::kJtPd ? 0 : 3 * states);
  EXPECT_EQ(task.count, law == Law::kJtPd ? n * states : 0);
  EXPECT_EQ(internal.count, law == Law::kOic ? 3 * states : 0);
}

INSTANTIATE_TEST_SUITE_P(Laws, LawErrorEquation, ::testing::ValuesIn(kLaws),
                         [](const ::testing::TestParamInfo<Law>& i) { return std::string(to_string(i.param)); });

/// Runs a law in continuous time from a perturbed initial state; returns the errors (X~ rows,
/// then the object's x, y) sampled every step.
std::vector<std::vector<double>> run_errors(Law law, double mdes, double T, double h, ControllerConfig* cfg_out) {
  ControllerConfig cfg = load_or_die("base");
  cfg.law = law;
  cfg.desired_mass_kg = mdes;
  Controller<double> ctl;
  EXPECT_EQ(ctl.configure(cfg), nullptr);
  TestPlant plant(cfg);
  PlantState s = perturbed_initial(plant, cfg, 0.01);
  ContinuousLaw cl(plant, ctl);
  const int n = plant.model.nq + 2;
  std::vector<std::vector<double>> e(static_cast<std::size_t>(n));
  const int steps = static_cast<int>(T / h);
  for (int k = 0; k <= steps; ++k) {
    const Eigen::VectorXd ek = errors(plant, cl.tr, s, s.t);
    for (int i = 0; i < n; ++i) e[static_cast<std::size_t>(i)].push_back(ek(i));
    plant.rk4(s, h, [&](const PlantState& x) { return cl(x, x.t); });
  }
  *cfg_out = cfg;
  return e;
}

double rel_dev(const Fit& f, const ControllerConfig& cfg) {
  const double wn = std::sqrt(cfg.stiffness_N_per_m / cfg.desired_mass_kg);
  const double zeta = cfg.damping_Ns_per_m / (2 * std::sqrt(cfg.stiffness_N_per_m * cfg.desired_mass_kg));
  const double d = std::max(std::abs(f.wn / wn - 1), std::abs(f.zeta / zeta - 1));
  return std::isfinite(d) ? d : HUGE_VAL;  // no oscillator fits (e'' = -a e' - b e with b < 0)
}

TEST(OicImpedance, TheObjectFollowsTheDesignedImpedanceTheEndEffectorsFollowTheObject) {
  ControllerConfig cfg;
  const double h = 1e-4;
  const auto e = run_errors(Law::kOic, 0.5, 3.0, h, &cfg);
  const Model<double> m = [&] { Model<double> x; build_model(cfg, x); return x; }();
  const std::size_t ox = static_cast<std::size_t>(m.nq), oy = ox + 1;
  for (const std::size_t i : {ox, oy}) {
    const Fit f = identify(e[i], h);
    std::printf("OIC object axis %zu: wn %.5f, zeta %.5f, deviation from design %.2e\n", i - ox, f.wn, f.zeta,
                rel_dev(f, cfg));
    EXPECT_LT(rel_dev(f, cfg), 0.01);
  }
  double worst_ee_fit = 0.0;
  for (int ia = 0; ia < m.n_app; ++ia) {
    const auto& a = m.app[static_cast<std::size_t>(ia)];
    if (a.role != Role::kManipulator) continue;
    for (int k = 0; k < 2; ++k) {
      const auto r = static_cast<std::size_t>(a.out_row + k);
      const std::vector<double>& ee = e[r];
      const std::vector<double>& ob = e[k == 0 ? ox : oy];
      // e_E - e_obj = c0 + c1 t: its second difference vanishes (the grasp is held rigidly)
      double worst_dd = 0.0, span = 0.0;
      for (std::size_t j = 1; j + 1 < ee.size(); ++j) {
        const double dd = (ee[j + 1] - ob[j + 1]) - 2 * (ee[j] - ob[j]) + (ee[j - 1] - ob[j - 1]);
        worst_dd = std::max(worst_dd, std::abs(dd) / (h * h));
        span = std::max(span, std::abs(ee[j] - ob[j]));
      }
      const double dev = rel_dev(identify(ee, h), cfg);
      worst_ee_fit = std::max(worst_ee_fit, dev);
      std::printf("OIC EE row %zu: |(e_E - e_obj)''| <= %.2e m/s^2 (offset up to %.3f m), impedance fit off by %.2f\n",
                  r, worst_dd, span, dev);
      EXPECT_LT(worst_dd, 1e-4);
      EXPECT_GT(span, 1e-3);  // the end-effector started off its own path, and stays off it
    }
  }
  EXPECT_GT(worst_ee_fit, 0.1);  // not the designed impedance
}

TEST(DecentralizedImpedance, EachUnloadedEndEffectorFollowsItsOwnImpedance) {
  ControllerConfig cfg;
  const double h = 1e-4;
  const auto e = run_errors(Law::kDecentralized, 0.5, 3.0, h, &cfg);
  Model<double> m;
  build_model(cfg, m);
  int rows = 0;
  for (int ia = 0; ia < m.n_app; ++ia) {
    const auto& a = m.app[static_cast<std::size_t>(ia)];
    if (a.role != Role::kManipulator) continue;
    for (int k = 0; k < 2; ++k) {
      const Fit f = identify(e[static_cast<std::size_t>(a.out_row + k)], h);
      std::printf("decentralized EE row %d: wn %.5f, zeta %.5f, deviation %.2e\n", a.out_row + k, f.wn, f.zeta,
                  rel_dev(f, cfg));
      EXPECT_LT(rel_dev(f, cfg), 0.01);
      ++rows;
    }
  }
  EXPECT_EQ(rows, 2 * m.n_manip);
}

TEST(Laws, ScenarioKeySelectsTheLawAndTheControllerReportsIt) {
  for (const Law law : kLaws) {
    ControllerConfig cfg = load_or_die("base");
    EXPECT_EQ(cfg.law, Law::kMic);
    cfg.law = law;
    Controller<float> ctl;
    ASSERT_EQ(ctl.configure(cfg), nullptr);
    EXPECT_EQ(ctl.law_kind(), law);
  }
  ControllerConfig bad = load_or_die("base");
  bad.law = static_cast<Law>(9);
  Controller<double> ctl;
  const char* err = ctl.configure(bad);
  ASSERT_NE(err, nullptr);
  EXPECT_NE(std::string(err).find("controller.law"), std::string::npos) << err;
}

}  // namespace
}  // namespace mic::test

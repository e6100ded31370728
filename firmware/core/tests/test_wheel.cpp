// Reaction wheels (Role::kWheel, mic/law.hpp allocate_to_wheels, docs/robots.md "Reaction wheels")
// on the controller's own model of cepheus_wheel (one 2-joint arm and a wheel on the base):
//  - a wheel with its CM on its axis is decoupled from the tree but for its motor torque: moving
//    the base torque Q(2) onto the wheel (Q'(2) = 0, Q'(w) = Q(w) - Q(2)) leaves every joint-space
//    acceleration of H qdd = Q - C unchanged except the wheel's, whose absolute acceleration
//    changes by -Q(2) / I_w (random states, to 1e-9 relative);
//  - a wheel takes at most its torque limit, and the base keeps exactly the rest;
//  - in safe the wheel coasts (torque 0: braking it would spin the base) while the arm's joints
//    get their damping;
//  - the loader refuses a wheel whose CM is off its axis or that has an end-effector, by key.
#include "plant.hpp"

#include <fstream>

namespace mic::test {
namespace {

int wheel_col(const Model<double>& m) {
  for (int ia = 0; ia < m.n_app; ++ia)
    if (m.app[static_cast<std::size_t>(ia)].role == Role::kWheel) return m.app[static_cast<std::size_t>(ia)].first_col;
  return -1;
}

TEST(ReactionWheel, TakingTheBaseTorqueChangesOnlyTheWheelsAcceleration) {
  const ControllerConfig cfg = load_or_die("cepheus_wheel_unsat");
  Model<double> m;
  ASSERT_EQ(build_model(cfg, m), nullptr);
  ASSERT_EQ(m.n_wheel, 1);
  const int w = wheel_col(m);
  ASSERT_GT(w, 2);
  const double iw = cfg.appendage[1].link_inertia_kgm2[0];
  Data<double> d;
  d.resize(m);
  std::mt19937_64 rng(7);
  double worst = 0.0;
  for (int trial = 0; trial < 50; ++trial) {
    const VecN<double> q = random_q(rng, m.nq);
    const VecN<double> qd = random_vec(rng, m.nq, 2.0);
    compute_all(m, d, q, qd);
    const VecN<double> tau = random_vec(rng, m.nq, 5.0);
    VecN<double> moved = tau;
    allocate_to_wheels(m, moved);
    EXPECT_EQ(moved(2), 0.0) << "within the wheel's limit the base keeps no torque";
    EXPECT_DOUBLE_EQ(moved(w), tau(w) - tau(2));
    const Eigen::PartialPivLU<MatN<double>> lu(d.H);
    const VecN<double> a0 = lu.solve(VecN<double>(tau - d.C));
    const VecN<double> a1 = lu.solve(VecN<double>(moved - d.C));
    for (int i = 0; i < m.nq; ++i) {
      if (i == w) continue;
      worst = std::max(worst, std::abs(a1(i) - a0(i)) / (1.0 + std::abs(a0(i))));
    }
    const double dphi = (a1(2) + a1(w)) - (a0(2) + a0(w));   // the wheel's absolute acceleration
    EXPECT_NEAR(dphi, -tau(2) / iw, 1e-9 * (1.0 + std::abs(tau(2) / iw)));
  }
  EXPECT_LT(worst, 1e-9) << "an acceleration other than the wheel's changed";
}

TEST(ReactionWheel, TakesAtMostItsTorqueLimitAndTheBaseKeepsTheRest) {
  const ControllerConfig cfg = load_or_die("cepheus_wheel");   // the testbed's 0.02 N m wheel
  Model<double> m;
  ASSERT_EQ(build_model(cfg, m), nullptr);
  const int w = wheel_col(m);
  const double lim = cfg.appendage[1].joint_torque_limit_Nm[0];
  ASSERT_DOUBLE_EQ(lim, 0.02);
  for (double t2 : {-0.3, -0.015, 0.0, 0.01, 0.5}) {
    VecN<double> tau = VecN<double>::Zero(m.nq);
    tau(2) = t2;
    tau(w) = 0.004;
    VecN<double> moved = tau;
    allocate_to_wheels(m, moved);
    EXPECT_LE(std::abs(moved(w)), lim);
    EXPECT_NEAR(moved(2) - tau(2), moved(w) - tau(w), 1e-15) << "the torque the wheel took left the base";
    if (std::abs(tau(w) - t2) <= lim) {
      EXPECT_EQ(moved(2), 0.0) << t2;
    }
  }
}

TEST(ReactionWheel, InSafeTheWheelCoastsAndTheArmIsDamped) {
  const ControllerConfig cfg = load_or_die("cepheus_wheel_unsat");
  ASSERT_GT(cfg.safe_joint_damping_Nms_per_rad, 0.0);
  Controller<double> ctl;
  ASSERT_EQ(ctl.configure(cfg), nullptr);
  TestPlant plant(cfg);
  PlantState s = plant.initial(cfg);
  s.qd.setConstant(0.1);
  PlantInput u;
  u.Q.setZero(plant.model.nq);
  const Measurements<double> m = measure<double>(s, u, plant.model.n_manip);
  ctl.step(m, 0.0, 0.005);
  Measurements<double> bad = m;
  bad.joint_status.fresh = false;
  Output<double> o;
  for (int k = 1; k <= cfg.safe_after_missed_cycles; ++k) o = ctl.step(bad, 0.005 * k, 0.005);
  ASSERT_EQ(o.mode, Mode::kSafe);
  o = ctl.step(m, 1.0, 0.005);   // latched in safe, rates valid: the damping acts
  ASSERT_EQ(o.mode, Mode::kSafe);
  const int w = wheel_col(plant.model) - 3;
  for (int j = 0; j < o.n_joints; ++j) {
    const double want = j == w ? 0.0 : -cfg.safe_joint_damping_Nms_per_rad * 0.1;
    EXPECT_DOUBLE_EQ(o.joint_torque_Nm[static_cast<std::size_t>(j)], want) << "joint " << j;
  }
  EXPECT_EQ(o.base_torque_Nm, 0.0);
}

std::string write_variant(const std::string& name, const std::string& body) {
  const std::string path = ::testing::TempDir() + name + ".toml";
  std::ofstream f(path);
  f << "extends = \"" << scenario_path("cepheus_wheel") << "\"\n" << body;
  return path;
}

std::string wheel_table(const std::string& r, const std::string& ee) {
  return std::string("[scenario]\nname = \"x\"\n") +
         "[[appendage]]\nname = \"arm1\"\nrole = \"manipulator\"\nmount_radius_m = 0.18\nmount_angle_deg = 20.0\n"
         "link_r_m = [0.0905, 0.080]\nlink_l_m = [0.0905, 0.080]\nlink_mass_kg = [0.083, 0.222]\n"
         "link_inertia_kgm2 = [0.000346, 0.000346]\njoint_torque_limit_Nm = [20.0, 2.0]\n"
         "initial_joint_angle_rad = [0.7405, -1.2943]\nend_effector = \"pivot\"\n"
         "[[appendage]]\nname = \"wheel\"\nrole = \"wheel\"\nmount_radius_m = 0.07\nmount_angle_deg = -25.0\n"
         "link_r_m = [" + r + "]\nlink_l_m = [0.0]\nlink_mass_kg = [1.0]\nlink_inertia_kgm2 = [0.00197]\n"
         "joint_torque_limit_Nm = [0.02]\ninitial_joint_angle_rad = [0.0]\nend_effector = \"" + ee + "\"\n";
}

TEST(ReactionWheel, TheLoaderRefusesAWheelOffItsAxisOrWithAGraspNamingTheKey) {
  const ScenarioResult off = load_scenario(write_variant("wheel_off_axis", wheel_table("0.01", "none")));
  EXPECT_FALSE(off.ok);
  EXPECT_NE(off.error.find("appendage[1].link_r_m"), std::string::npos) << off.error;
  EXPECT_NE(off.error.find("on its axis"), std::string::npos) << off.error;
  // two grasps, so that each has its offset and weight: what remains wrong is the wheel's grasp
  const ScenarioResult grasp = load_scenario(write_variant(
      "wheel_grasp", wheel_table("0.0", "rcc") + "[object]\ngrasp_offset_m = [0.0, 0.1]\n"
                                                  "[controller]\ngrasp_weights = [1.0, 1.0]\n"));
  EXPECT_FALSE(grasp.ok);
  EXPECT_NE(grasp.error.find("appendage[1].role"), std::string::npos) << grasp.error;   // a grasp is a manipulator's
  const ScenarioResult good = load_scenario(write_variant("wheel_good", wheel_table("0.0", "none")));
  EXPECT_TRUE(good.ok) << good.error;
}

}  // namespace
}  // namespace mic::test

// The start-up loader against the scenario files, and the conventions of
// base.toml reproduced by the model (object CM, base start, RCC offset).
#include "common.hpp"

#include <cstdio>
#include <fstream>

namespace mic::test {
namespace {

TEST(Scenario, BaseLoadsWithThePapersNumbers) {
  const ScenarioResult r = load_scenario(scenario_path("base"));
  ASSERT_TRUE(r.ok) << r.error;
  const ControllerConfig& c = r.config;
  EXPECT_EQ(r.name, "base");
  EXPECT_DOUBLE_EQ(c.base_mass_kg, 50.0);
  EXPECT_EQ(c.n_appendages, 3);
  EXPECT_EQ(c.appendage[0].n_joints, 2);
  EXPECT_EQ(c.appendage[2].role, Role::kAntenna);
  EXPECT_EQ(c.appendage[1].end_effector, EndEffector::kRcc);
  EXPECT_NEAR(c.appendage[1].mount_angle_rad, -0.25 * 3.14159265358979, 1e-12);
  EXPECT_DOUBLE_EQ(c.grasp_point_m[0][0], -0.2);
  EXPECT_DOUBLE_EQ(c.grasp_point_m[1][0], 0.2);
  EXPECT_DOUBLE_EQ(c.stiffness_N_per_m, 100.0);
  EXPECT_EQ(c.contact_estimator, ContactEstimator::kFdVelocity);
}

// `extends`: derived keys override, the rest comes from base.toml; an integer
// (desired_mass_kg = 1 in fig4_mdes_1) reads as a number.
TEST(Scenario, ExtendsDeepMergesAndAcceptsIntegers) {
  const ScenarioResult a = load_scenario(scenario_path("fig4_mdes_0p2"));
  ASSERT_TRUE(a.ok) << a.error;
  EXPECT_DOUBLE_EQ(a.config.desired_mass_kg, 0.2);
  EXPECT_DOUBLE_EQ(a.config.damping_Ns_per_m, 20.0);  // from base.toml's [controller]
  EXPECT_EQ(a.name, "fig4_mdes_0p2");
  const ScenarioResult b = load_scenario(scenario_path("fig4_mdes_1"));
  ASSERT_TRUE(b.ok) << b.error;
  EXPECT_DOUBLE_EQ(b.config.desired_mass_kg, 1.0);
  for (const char* n : {"fig4_mdes_0p5", "fig5_mdes_0p15", "fig5_mdes_1p0"}) {
    const ScenarioResult r = load_scenario(scenario_path(n));
    EXPECT_TRUE(r.ok) << r.error;
  }
}

std::string write_tmp(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}

std::string derived(const std::string& body) {
  return "extends = \"" + std::string(MIC_SCENARIO_DIR) + "/base.toml\"\n" + body;
}

TEST(Scenario, TheObstacleComesFromTheMergedFileWithItsExtendsResolved) {
  // [obstacle] is read for the core's test plant and the replay recorder; an absolute `extends`
  // path and a derived file that sets only some of its keys
  const ScenarioResult base = load_scenario(scenario_path("base"));
  ASSERT_TRUE(base.ok) << base.error;
  const ScenarioResult r = load_scenario(write_tmp("wall.toml", derived("[obstacle]\nx_m = 2.5\ncontact_point = \"cm\"\n")));
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_DOUBLE_EQ(r.obstacle.x_m, 2.5);
  EXPECT_TRUE(r.obstacle.at_cm);
  EXPECT_FALSE(base.obstacle.at_cm) << "base.toml: grasp2";
  EXPECT_GT(base.obstacle.stiffness_N_per_m, 0.0);
  EXPECT_DOUBLE_EQ(r.obstacle.stiffness_N_per_m, base.obstacle.stiffness_N_per_m) << "from the base";
  EXPECT_NE(r.obstacle.x_m, base.obstacle.x_m);
}

TEST(Scenario, ErrorsNameFileAndKey) {
  {  // wrong type
    const auto p = write_tmp("wrong_type.toml", derived("[controller]\ndesired_mass_kg = \"one\"\n"));
    const auto r = load_scenario(p);
    ASSERT_FALSE(r.ok);
    EXPECT_NE(r.error.find("wrong_type.toml"), std::string::npos) << r.error;
    EXPECT_NE(r.error.find("controller.desired_mass_kg"), std::string::npos) << r.error;
    EXPECT_NE(r.error.find("wrong type: must be float, got str"), std::string::npos) << r.error;
  }
  {  // non-physical
    const auto p = write_tmp("neg_mass.toml", derived("[base]\nmass_kg = -5.0\n"));
    const auto r = load_scenario(p);
    ASSERT_FALSE(r.ok);
    EXPECT_NE(r.error.find("base.mass_kg"), std::string::npos) << r.error;
    EXPECT_NE(r.error.find("> 0"), std::string::npos) << r.error;
  }
  {  // unknown estimator
    const auto p = write_tmp("est.toml", derived("[controller]\ncontact_estimator = \"magic\"\n"));
    const auto r = load_scenario(p);
    ASSERT_FALSE(r.ok);
    EXPECT_NE(r.error.find("controller.contact_estimator"), std::string::npos) << r.error;
  }
  {  // the law: each name selects its law, anything else is named
    const char* names[] = {"mic", "oic", "decentralized", "jt_pd"};
    const Law laws[] = {Law::kMic, Law::kOic, Law::kDecentralized, Law::kJtPd};
    for (int i = 0; i < 4; ++i) {
      const auto p = write_tmp("law.toml", derived(std::string("[controller]\nlaw = \"") + names[i] + "\"\n"));
      const auto r = load_scenario(p);
      ASSERT_TRUE(r.ok) << r.error;
      EXPECT_EQ(r.config.law, laws[i]) << names[i];
    }
    const auto p = write_tmp("law.toml", derived("[controller]\nlaw = \"pid\"\n"));
    const auto r = load_scenario(p);
    ASSERT_FALSE(r.ok);
    EXPECT_NE(r.error.find("controller.law"), std::string::npos) << r.error;
  }
  {  // missing key (no extends)
    const auto p = write_tmp("missing.toml", "[scenario]\nname = \"x\"\n[base]\nmass_kg = 1.0\n");
    const auto r = load_scenario(p);
    ASSERT_FALSE(r.ok);
    EXPECT_NE(r.error.find("missing.toml"), std::string::npos) << r.error;
    // the first key the file lacks, in the schema's order ([scenario] comes first)
    EXPECT_NE(r.error.find("scenario.description"), std::string::npos) << r.error;
    EXPECT_NE(r.error.find("missing key"), std::string::npos) << r.error;
  }
  {  // wrong array length
    const auto p = write_tmp("len.toml", derived("[base]\nthrust_limit_N = [100.0]\n"));
    const auto r = load_scenario(p);
    ASSERT_FALSE(r.ok);
    EXPECT_NE(r.error.find("base.thrust_limit_N"), std::string::npos) << r.error;
  }
  {  // file not found, and a broken extends target
    EXPECT_FALSE(load_scenario("/nonexistent/x.toml").ok);
    const auto p = write_tmp("badext.toml", "extends = \"no_such_base.toml\"\n");
    const auto r = load_scenario(p);
    ASSERT_FALSE(r.ok);
    EXPECT_NE(r.error.find("no_such_base.toml"), std::string::npos) << r.error;
  }
}

// base.toml's decided geometry: the object's initial CM within 5 mm of the
// paper's (-0.1791, 0.4) m, the base start near (0.0293, -0.0295) m, and the
// RCC centre 0.29 m from arm 2's tip (all stated in base.toml's comments).
TEST(Scenario, DecidedGeometryReproducesBaseTomlComments) {
  const ControllerConfig c = load_or_die("base");
  Model<double> m;
  ObjectModel<double> o;
  ASSERT_EQ(build_model(c, m), nullptr);
  ASSERT_EQ(build_object(c, m.n_manip, o), nullptr);
  const InitialState<double> s = initial_state(m, o, c.base_initial_angle_rad);
  EXPECT_LT((s.object.head<2>() - Vec2<double>(-0.1791, 0.4)).norm(), 5e-3);
  EXPECT_NEAR(s.q(0), 0.0293, 1e-3);
  EXPECT_NEAR(s.q(1), -0.0295, 1e-3);
  EXPECT_NEAR(m.app[1].ee_offset.norm(), 0.29, 0.005);
  // The RCC centre coincides with grasp point 2 at t = 0 (unloaded RCC).
  Data<double> d(m);
  forward_kinematics(m, d, s.q, VecN<double>::Zero(m.nq));
  const Vec2<double> g2 = s.object.head<2>() + rot2(s.object(2)) * o.grasp[1];
  EXPECT_LT((d.ee_pos[1] - g2).norm(), 1e-12);
  const Vec2<double> g1 = s.object.head<2>() + rot2(s.object(2)) * o.grasp[0];
  EXPECT_LT((d.ee_pos[0] - g1).norm(), 1e-12);
}

}  // namespace
}  // namespace mic::test

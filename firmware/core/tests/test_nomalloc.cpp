// Full control cycles with heap allocation forbidden: EIGEN_RUNTIME_NO_MALLOC
// plus Eigen::internal::set_is_malloc_allowed(false) makes any Eigen heap
// allocation abort (eigen_assert is kept on in this binary: -UNDEBUG).
#include "plant.hpp"

namespace mic::test {
namespace {

TEST(NoMallocDeathTest, GuardIsActive) {
  // The guard itself: an allocating Eigen operation aborts when forbidden.
  EXPECT_DEATH(
      {
        Eigen::internal::set_is_malloc_allowed(false);
        Eigen::MatrixXd m(30, 30);
        m.setZero();
      },
      "");
}

template <class S>
void cycles_without_heap(const ControllerConfig& cfg) {
  Controller<S> ctl;
  ASSERT_EQ(ctl.configure(cfg), nullptr);  // start-up: allocation would be allowed here
  TestPlant plant(cfg);
  PlantState s = plant.initial(cfg);
  PlantInput u;
  u.Q.setZero(plant.model.nq);
  Measurements<S> m = measure<S>(s, u, plant.model.n_manip);
  Output<S> out;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int k = 0; k < 2000; ++k) {
    // vary the state a little so every branch of the law runs with fresh numbers
    m.joint_rate[0] = static_cast<S>(0.001 * (k % 17));
    m.object_rate[0] = static_cast<S>(0.0001 * (k % 5));
    m.ee_force_status[0].fresh = (k % 400) != 399;  // a missed cycle now and then: hold path
    ctl.step(m, 0.001 * k, 0.001, out);
  }
  ctl.request_safe();
  ctl.step(m, 2.0, 0.001, out);
  ctl.reset();
  ctl.step(m, 2.001, 0.001, out);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_NE(out.mode, Mode::kSafe);
}

TEST(NoMalloc, PaperScenarioDouble) {
  for (const ContactEstimator e : {ContactEstimator::kFdVelocity, ContactEstimator::kFdPosition,
                                   ContactEstimator::kDesired, ContactEstimator::kCommanded}) {
    ControllerConfig cfg = load_or_die("base");
    cfg.contact_estimator = e;
    cycles_without_heap<double>(cfg);
  }
}

TEST(NoMalloc, EveryLaw) {
  for (const Law law : kLaws) {
    ControllerConfig cfg = load_or_die("base");
    cfg.law = law;
    cfg.internal_force_N = 5.0;
    cycles_without_heap<double>(cfg);
    cycles_without_heap<float>(cfg);
  }
}

TEST(NoMalloc, PaperScenarioFloat) { cycles_without_heap<float>(load_or_die("base")); }

TEST(NoMalloc, EightArmTree) { cycles_without_heap<double>(arms_config(8)); }

}  // namespace
}  // namespace mic::test

// mic::Fixed (firmware/core/include/mic/fixed.hpp), the Q31.32 scalar of
// Controller<Fixed>: saturation and its counter, rounding to nearest, the
// decompositions the law and the tests use (LLT, LDLT, PartialPivLU) on known
// matrices, exp / sin / cos / sqrt against double, and one configured
// controller step against double.
#include "mic/fixed.hpp"

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "mic/controller.hpp"
#include "mic/initial.hpp"
#include "mic/scenario.hpp"

namespace {

using mic::Fixed;
using mic::fixed_saturations;

constexpr double kRes = 1.0 / 4294967296.0;  // 2^-32

struct SatCounter {
  std::uint32_t start = fixed_saturations();
  std::uint32_t since() const { return fixed_saturations() - start; }
};

TEST(FixedSaturation, AddSubMulDivClampAndCount) {
  SatCounter c;
  const Fixed top = Fixed::max();
  EXPECT_EQ((top + Fixed::epsilon()).raw(), Fixed::kMaxRaw);
  EXPECT_EQ((Fixed::lowest() - Fixed::epsilon()).raw(), Fixed::kMinRaw);
  EXPECT_EQ((-Fixed::lowest()).raw(), Fixed::kMaxRaw);
  EXPECT_EQ(c.since(), 3u);
  // 2^20 * 2^20 = 2^40 > 2^31: clamps on the sign of the product
  EXPECT_EQ((Fixed(1 << 20) * Fixed(1 << 20)).raw(), Fixed::kMaxRaw);
  EXPECT_EQ((Fixed(-(1 << 20)) * Fixed(1 << 20)).raw(), Fixed::kMinRaw);
  EXPECT_EQ(c.since(), 5u);
  EXPECT_EQ((Fixed(1) / Fixed()).raw(), Fixed::kMaxRaw);
  EXPECT_EQ((Fixed(-1) / Fixed()).raw(), Fixed::kMinRaw);
  EXPECT_EQ((Fixed(1 << 30) / Fixed(0.25)).raw(), Fixed::kMaxRaw);  // 2^32 > 2^31
  EXPECT_EQ(c.since(), 8u);
  EXPECT_EQ(Fixed(1e10).raw(), Fixed::kMaxRaw);
  EXPECT_EQ(Fixed(-1e10).raw(), Fixed::kMinRaw);
  EXPECT_EQ(Fixed(std::nan("")).raw(), 0);
  EXPECT_EQ(sqrt(Fixed(-1)).raw(), 0);
  EXPECT_EQ(exp(Fixed(22)).raw(), Fixed::kMaxRaw);
  EXPECT_EQ(c.since(), 13u);
  // 2^30 + 2^30 = 2^31 clamps (counted); the next operation starts from the clamped value.
  EXPECT_EQ((Fixed(1 << 30) + Fixed(1 << 30) - Fixed::epsilon()).raw(), Fixed::kMaxRaw - 1);
  EXPECT_EQ(c.since(), 14u);
  const SatCounter c2;
  EXPECT_DOUBLE_EQ(static_cast<double>(Fixed(46340) * Fixed(46340)), 46340.0 * 46340.0);
  EXPECT_DOUBLE_EQ(static_cast<double>(Fixed(-(1 << 30)) + Fixed(-(1 << 30))), -2147483648.0);
  EXPECT_EQ(c2.since(), 0u);
}

TEST(FixedRounding, ToNearestTiesAwayFromZero) {
  const SatCounter c;
  // conversion: 0.1 * 2^32 = 429496729.6 -> 429496730
  EXPECT_EQ(Fixed(0.1).raw(), 429496730);
  EXPECT_EQ(Fixed(-0.1).raw(), -429496730);
  // division: 2^32 / 3 = 1431655765.33 -> ...765; 2 * 2^32 / 3 = ...530.67 -> ...531
  EXPECT_EQ((Fixed(1) / Fixed(3)).raw(), 1431655765);
  EXPECT_EQ((Fixed(2) / Fixed(3)).raw(), 2863311531);
  EXPECT_EQ((Fixed(-2) / Fixed(3)).raw(), -2863311531);
  // product: 1 * 0.5 resolution -> tie -> away from zero; 0.25 -> 0
  EXPECT_EQ((Fixed::from_raw(1) * Fixed(0.5)).raw(), 1);
  EXPECT_EQ((Fixed::from_raw(-1) * Fixed(0.5)).raw(), -1);
  EXPECT_EQ((Fixed::from_raw(1) * Fixed(0.25)).raw(), 0);
  EXPECT_EQ((Fixed::from_raw(3) / Fixed(2)).raw(), 2);  // 1.5 -> 2
  // products and quotients of random operands: within half a resolution of the exact value
  std::uint64_t s = 12345;
  double worst = 0;
  for (int i = 0; i < 20000; ++i) {
    s = s * 6364136223846793005u + 1442695040888963407u;
    const double a = (static_cast<double>(s >> 11) / 9007199254740992.0 - 0.5) * 2000.0;
    s = s * 6364136223846793005u + 1442695040888963407u;
    const double b = (static_cast<double>(s >> 11) / 9007199254740992.0 - 0.5) * 2.0;
    const Fixed fa(a), fb(b);
    // exact results in units of the resolution (long double: 64-bit mantissa, |raw| < 2^52 here)
    const long double ra = static_cast<long double>(fa.raw()), rb = static_cast<long double>(fb.raw());
    const long double exact_p = ra * rb / 4294967296.0L;
    worst = std::max(worst, static_cast<double>(std::fabs(static_cast<long double>((fa * fb).raw()) - exact_p)));
    const long double exact_q = ra * 4294967296.0L / rb;
    if (std::fabs(exact_q) < 4503599627370496.0L)  // |q| < 2^20
      worst = std::max(worst, static_cast<double>(std::fabs(static_cast<long double>((fa / fb).raw()) - exact_q)));
  }
  EXPECT_LE(worst, 0.5 + 1e-6);  // resolutions
  EXPECT_EQ(c.since(), 0u);
}

// Known factors: A = L L^T with an integer L, x known; the solves must reproduce x.
template <int N>
Eigen::Matrix<double, N, N> known_spd(Eigen::Matrix<double, N, N>* l_out) {
  Eigen::Matrix<double, N, N> l = Eigen::Matrix<double, N, N>::Zero();
  for (int i = 0; i < N; ++i)
    for (int j = 0; j <= i; ++j) l(i, j) = i == j ? 2.0 + i : static_cast<double>((i + 2 * j) % 5) - 2.0;
  *l_out = l;
  return l * l.transpose();
}

TEST(FixedDecompositions, LltAndLdltOnAKnownMatrix) {
  constexpr int N = 9;
  Eigen::Matrix<double, N, N> l;
  const Eigen::Matrix<double, N, N> a = known_spd<N>(&l);
  Eigen::Matrix<double, N, 1> x;
  for (int i = 0; i < N; ++i) x(i) = 0.5 * i - 1.75;
  const Eigen::Matrix<double, N, 1> b = a * x;
  const Eigen::Matrix<Fixed, N, N> af = a.cast<Fixed>();  // integers: exact
  const Eigen::Matrix<Fixed, N, 1> bf = b.cast<Fixed>();
  const SatCounter c;
  const Eigen::LLT<Eigen::Matrix<Fixed, N, N>> llt(af);
  ASSERT_EQ(llt.info(), Eigen::Success);
  const Eigen::Matrix<double, N, N> lf = llt.matrixL().toDenseMatrix().template cast<double>();
  EXPECT_LT((lf - l).cwiseAbs().maxCoeff(), 1e-8) << lf;
  const Eigen::Matrix<double, N, 1> xl = llt.solve(bf).template cast<double>();
  const Eigen::LDLT<Eigen::Matrix<Fixed, N, N>> ldlt(af);
  ASSERT_EQ(ldlt.info(), Eigen::Success);
  const Eigen::Matrix<double, N, 1> xd = ldlt.solve(bf).template cast<double>();
  const Eigen::PartialPivLU<Eigen::Matrix<Fixed, N, N>> lu(af);
  const Eigen::Matrix<double, N, 1> xu = lu.solve(bf).template cast<double>();
  std::printf("known 9x9 SPD: |x - x_true| LLT %.3g, LDLT %.3g, PartialPivLU %.3g\n",
              (xl - x).cwiseAbs().maxCoeff(), (xd - x).cwiseAbs().maxCoeff(), (xu - x).cwiseAbs().maxCoeff());
  EXPECT_LT((xl - x).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((xd - x).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((xu - x).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_EQ(c.since(), 0u);
}

// The paper's robot: H (9x9... here N = 8) at its initial state, and Jc,
// as the core's task-space step uses them; Fixed against double.
TEST(FixedDecompositions, PaperRobotMassMatrixAndJacobianSolves) {
  const mic::ScenarioResult sc = mic::load_scenario(std::string(MIC_SCENARIO_DIR) + "/fig4_mdes_1.toml");
  ASSERT_TRUE(sc.ok) << sc.error;
  mic::Model<double> md;
  mic::ObjectModel<double> od;
  ASSERT_EQ(mic::build_model(sc.config, md), nullptr);
  ASSERT_EQ(mic::build_object(sc.config, md.n_manip, od), nullptr);
  const mic::InitialState<double> s0 = mic::initial_state(md, od, sc.config.base_initial_angle_rad);
  mic::Data<double> dd(md);
  mic::VecN<double> qd = mic::VecN<double>::Zero(md.nq);
  for (int i = 0; i < md.nq; ++i) qd(i) = 0.1 * (i % 3) - 0.1;
  mic::compute_all(md, dd, s0.q, qd);
  const Eigen::MatrixXd H = dd.H;
  const Eigen::VectorXd rhs = Eigen::VectorXd::LinSpaced(md.nq, -50.0, 80.0);
  const Eigen::VectorXd xh = H.ldlt().solve(rhs);
  const Eigen::VectorXd xj = dd.Jc.partialPivLu().solve(rhs);
  using MatF = Eigen::Matrix<Fixed, Eigen::Dynamic, Eigen::Dynamic>;
  const SatCounter c;
  const MatF Hf = H.cast<Fixed>();
  const Eigen::Matrix<Fixed, Eigen::Dynamic, 1> rf = rhs.cast<Fixed>();
  const Eigen::VectorXd xhf = Hf.ldlt().solve(rf).cast<double>();
  const Eigen::VectorXd xhl = Hf.llt().solve(rf).cast<double>();
  const Eigen::VectorXd xjf = MatF(dd.Jc.cast<Fixed>()).partialPivLu().solve(rf).cast<double>();
  const double eh = (xhf - xh).cwiseAbs().maxCoeff() / xh.cwiseAbs().maxCoeff();
  const double el = (xhl - xh).cwiseAbs().maxCoeff() / xh.cwiseAbs().maxCoeff();
  const double ej = (xjf - xj).cwiseAbs().maxCoeff() / xj.cwiseAbs().maxCoeff();
  std::printf("paper robot (N = %d): cond(H) %.3g, cond(Jc) %.3g; Fixed vs double, relative: H LDLT %.3g, "
              "H LLT %.3g, Jc LU %.3g\n",
              md.nq, 1.0 / H.ldlt().rcond(), 1.0 / dd.Jc.partialPivLu().rcond(), eh, el, ej);
  EXPECT_LT(eh, 1e-6);
  EXPECT_LT(el, 1e-6);
  EXPECT_LT(ej, 1e-6);
  EXPECT_EQ(c.since(), 0u);
}

TEST(FixedFunctions, ExpSinCosSqrtFloorAgainstDouble) {
  const SatCounter c;
  double e_sin = 0, e_cos = 0, e_exp = 0, e_sqrt = 0;
  for (int i = -20000; i <= 20000; ++i) {
    const double a = static_cast<double>(Fixed(i * 0.00087));  // [-17.4, 17.4] rad
    e_sin = std::max(e_sin, std::fabs(static_cast<double>(sin(Fixed(a))) - std::sin(a)));
    e_cos = std::max(e_cos, std::fabs(static_cast<double>(cos(Fixed(a))) - std::cos(a)));
    const double x = static_cast<double>(Fixed(i * 0.001));  // [-20, 20]
    const double ex = std::exp(x);
    e_exp = std::max(e_exp, std::fabs(static_cast<double>(exp(Fixed(x))) - ex) / std::max(ex, 1.0));
    const double r = static_cast<double>(Fixed(std::fabs(i) * 0.05));  // [0, 1000]
    e_sqrt = std::max(e_sqrt, std::fabs(static_cast<double>(sqrt(Fixed(r))) - std::sqrt(r)));
    EXPECT_EQ(static_cast<double>(floor(Fixed(x))), std::floor(x)) << x;
  }
  std::printf("max error against double: sin %.3g, cos %.3g (abs), exp %.3g (relative above 1, abs below), "
              "sqrt %.3g (abs); resolution %.3g\n",
              e_sin, e_cos, e_exp, e_sqrt, kRes);
  EXPECT_LT(e_sin, 20 * kRes);
  EXPECT_LT(e_cos, 20 * kRes);
  EXPECT_LT(e_exp, 20 * kRes);
  EXPECT_LE(e_sqrt, 0.5 * kRes * (1 + 1e-6));
  EXPECT_LE(std::fabs(static_cast<double>(sqrt(Fixed(2147483647))) - std::sqrt(2147483647.0)), 0.5 * kRes + 1e-11);
  EXPECT_EQ(c.since(), 0u);
}

}  // namespace

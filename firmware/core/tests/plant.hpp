// Test plant: the controller's own rigid-body model as the robot ("the model
// as its own plant"), plus the object as a free planar rigid body (Eq. 6,
// planar, with the momentum source). The robot and the object are coupled by
// ideal force transmission: end-effector i exerts the force fe_i on the object
// at grasp point i and feels -fe_i at its end-effector point. This is the
// assumption of the paper's error analysis (Eq. 24-27: Qtilde_f is cancelled
// by Qtilde_react); the physical coupling (pivot, RCC) is the plant's job
// (mic_sffr) and is not modelled here.
#pragma once

#include "common.hpp"

#include <cmath>
#include <functional>
#include <vector>

namespace mic::test {

struct PlantState {
  VecN<double> q, qd;
  Vec3<double> y = Vec3<double>::Zero(), yd = Vec3<double>::Zero();  // object xG, yG, theta
  double t = 0.0;  // plant time (advanced by rk4; stage times inside)
};

struct PlantInput {
  VecN<double> Q;  // generalized actuator forces (inertial base force, base torque, joints)
  // force EE i exerts ON the object. Zeroed explicitly: `{}` value-initialises an Eigen vector
  // through its default constructor, which leaves the coefficients uninitialised (a float run
  // of FloatVsDouble read stack garbage here as a non-finite EE force once the stack moved).
  std::array<Vec2<double>, kMaxManipulators> fe = zero_fe();

  static std::array<Vec2<double>, kMaxManipulators> zero_fe() {
    std::array<Vec2<double>, kMaxManipulators> z;
    for (auto& v : z) v.setZero();
    return z;
  }
};

struct TestPlant {
  Model<double> model;
  ObjectModel<double> obj;
  VecN<double> q_dist;  // constant generalized disturbance (joint space), Eq. (32)
  std::function<Vec3<double>(const PlantState&)> contact = [](const PlantState&) {
    return Vec3<double>::Zero();
  };
  mutable Data<double> d;

  TestPlant(const ControllerConfig& cfg) {
    EXPECT_EQ(build_model(cfg, model), nullptr);
    EXPECT_EQ(build_object(cfg, model.n_manip, obj), nullptr);
    d.resize(model);
    q_dist.setZero(model.nq);
  }

  void accel(const PlantState& s, const PlantInput& u, VecN<double>& qdd, Vec3<double>& ydd) const {
    forward_kinematics(model, d, s.q, s.qd);
    mass_matrix(model, d);
    nonlinear_terms(model, d);
    VecN<double> rhs = u.Q + q_dist - d.C;
    Vec3<double> fo = contact(s) - object_nonlinear3(obj, s.y(2), s.yd(2));
    const Mat2<double> r = rot2(s.y(2));
    for (int i = 0; i < model.n_manip; ++i) {
      const int ia = model.manip_app[static_cast<std::size_t>(i)];
      const auto ua = static_cast<std::size_t>(ia);
      Jac3N<double> J;
      body_point_jacobian(model, d, last_body(model, ia), d.ee_pos[ua], J);
      const Vec2<double>& f = u.fe[static_cast<std::size_t>(i)];
      rhs -= J.topRows<2>().transpose() * f;
      fo.head<2>() += f;
      fo(2) += cross2<double>(r * obj.grasp[static_cast<std::size_t>(i)], f);
    }
    qdd = d.H.ldlt().solve(rhs);
    ydd = object_mass_matrix3(obj, s.y(2)).ldlt().solve(fo);
  }

  /// One RK4 step of length h with the input given by `input(state)` at each
  /// stage (a continuous-time law) or held (pass a lambda returning a constant).
  template <class InputFn>
  void rk4(PlantState& s, double h, InputFn&& input) const {
    auto f = [&](const PlantState& x, PlantState& dx) {
      const PlantInput u = input(x);
      dx.q = x.qd;
      dx.y = x.yd;
      accel(x, u, dx.qd, dx.yd);
    };
    auto add = [](const PlantState& a, const PlantState& b, double k) {
      PlantState r;
      r.q = a.q + k * b.q;
      r.qd = a.qd + k * b.qd;
      r.y = a.y + k * b.y;
      r.yd = a.yd + k * b.yd;
      r.t = a.t + k;
      return r;
    };
    PlantState k1, k2, k3, k4;
    f(s, k1);
    f(add(s, k1, h / 2), k2);
    f(add(s, k2, h / 2), k3);
    f(add(s, k3, h), k4);
    s.q += h / 6 * (k1.q + 2 * k2.q + 2 * k3.q + k4.q);
    s.qd += h / 6 * (k1.qd + 2 * k2.qd + 2 * k3.qd + k4.qd);
    s.y += h / 6 * (k1.y + 2 * k2.y + 2 * k3.y + k4.y);
    s.yd += h / 6 * (k1.yd + 2 * k2.yd + 2 * k3.yd + k4.yd);
    s.t += h;
  }

  PlantState initial(const ControllerConfig& cfg) const {
    const InitialState<double> i = initial_state(model, obj, cfg.base_initial_angle_rad);
    PlantState s;
    s.q = i.q;
    s.qd.setZero(model.nq);
    s.y = i.object;
    return s;
  }
};

/// The initial state of a configuration with an error on every axis: joints and base perturbed
/// by up to 0.03, the object by (0.02, -0.015) m, all moving (joint and base rates up to qd_scale).
inline PlantState perturbed_initial(const TestPlant& plant, const ControllerConfig& cfg, double qd_scale) {
  PlantState s = plant.initial(cfg);
  std::mt19937_64 rng(5);
  s.q += random_vec(rng, plant.model.nq, 0.03);
  s.qd = random_vec(rng, plant.model.nq, qd_scale);
  s.y.head<2>() += Vec2<double>(0.02, -0.015);
  s.yd.head<2>() = Vec2<double>(-0.03, 0.02);
  return s;
}

/// Measurements of a plant state for Controller<S>; EE forces = the applied ones.
template <class S>
Measurements<S> measure(const PlantState& s, const PlantInput& u, int n_manip) {
  Measurements<S> m;
  const SensorStatus ok{true, true};
  for (int i = 0; i < 3; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    m.base_pose[ui] = static_cast<S>(s.q(i));
    m.base_rate[ui] = static_cast<S>(s.qd(i));
    m.object_pose[ui] = static_cast<S>(s.y(i));
    m.object_rate[ui] = static_cast<S>(s.yd(i));
  }
  for (Eigen::Index j = 3; j < s.q.size(); ++j) {
    m.joint_angle[static_cast<std::size_t>(j - 3)] = static_cast<S>(s.q(j));
    m.joint_rate[static_cast<std::size_t>(j - 3)] = static_cast<S>(s.qd(j));
  }
  for (int i = 0; i < n_manip; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    m.ee_force[ui] = {static_cast<S>(u.fe[ui].x()), static_cast<S>(u.fe[ui].y()), S(0)};
  }
  m.base_pose_status = m.base_rate_status = m.joint_status = ok;
  m.object_pose_status = m.object_rate_status = ok;
  for (auto& st : m.ee_force_status) st = ok;
  return m;
}

/// Plant input from a controller output (actuator commands after limiting,
/// base force rotated back from the body frame; EE forces as required).
template <class S>
PlantInput input_from(const Output<S>& o, const PlantState& s, int n) {
  PlantInput u;
  u.Q.setZero(n);
  const Vec2<double> fb(static_cast<double>(o.base_force_body_N[0]), static_cast<double>(o.base_force_body_N[1]));
  u.Q.head<2>() = rot2(s.q(2)) * fb;
  u.Q(2) = static_cast<double>(o.base_torque_Nm);
  for (int j = 0; j < n - 3; ++j) u.Q(3 + j) = static_cast<double>(o.joint_torque_Nm[static_cast<std::size_t>(j)]);
  for (int i = 0; i < o.n_ee / 2; ++i)
    u.fe[static_cast<std::size_t>(i)] = Vec2<double>(static_cast<double>(o.ee_force_required_N[static_cast<std::size_t>(2 * i)]),
                                                     static_cast<double>(o.ee_force_required_N[static_cast<std::size_t>(2 * i + 1)]));
  return u;
}

/// A law of the controller (its kind, gains and trajectory) evaluated at a plant state: continuous-
/// time control, evaluated at every RK4 stage, with the exact contact force (as Eq. 24-27 assume).
/// The plant's end-effectors transmit the forces the law requires (ideal force transmission).
struct ContinuousLaw {
  const TestPlant& plant;
  Law law;
  Gains<double> g;
  Trajectory<double> tr;
  double f_int;
  mutable Data<double> d;
  mutable Desired<double> des;
  mutable LawInput<double> in;
  mutable LawOutput<double> out;
  mutable LawWorkspace<double> ws;

  ContinuousLaw(const TestPlant& p, const Controller<double>& c)
      : plant(p), law(c.law_kind()), g(c.gains()), tr(c.trajectory()), f_int(c.internal_force()) {
    d.resize(p.model);
    in.fe_meas.setZero(2 * p.model.n_manip);
    ws.resize(p.model);
  }
  PlantInput operator()(const PlantState& s, double ts) const {
    compute_all(plant.model, d, s.q, s.qd);
    desired_trajectory(plant.model, plant.obj, tr, ts, des);
    in.obj_pose = s.y;
    in.obj_rate = s.yd;
    in.fc_hat = plant.contact(s);
    evaluate_any(law, plant.model, plant.obj, g, f_int, d, des, in, ws, out);
    PlantInput u;
    u.Q = out.Q;
    for (int i = 0; i < plant.model.n_manip; ++i)
      u.fe[static_cast<std::size_t>(i)] = out.fe_req.segment<2>(2 * i);
    return u;
  }
};

/// Errors (Xtilde and object) from positions only: forward kinematics and the desired trajectory.
inline Eigen::VectorXd errors(const TestPlant& p, const Trajectory<double>& tr, const PlantState& s, double t) {
  Data<double> d(p.model);
  forward_kinematics(p.model, d, s.q, s.qd);
  output_jacobian(p.model, d);
  Desired<double> des;
  desired_trajectory(p.model, p.obj, tr, t, des);
  Eigen::VectorXd e(p.model.nq + 2);
  e.head(p.model.nq) = des.xt - d.xt;
  e.tail<2>() = des.x - s.y.head<2>();
  return e;
}

struct Fit {
  double wn, zeta;
};

/// Least squares of e'' = -a e' - b e from samples e_k (step h), derivatives
/// by central differences: wn = sqrt(b), zeta = a / (2 wn).
inline Fit identify(const std::vector<double>& e, double h) {
  Eigen::Matrix2d ata = Eigen::Matrix2d::Zero();
  Eigen::Vector2d atb = Eigen::Vector2d::Zero();
  for (std::size_t k = 1; k + 1 < e.size(); ++k) {
    const double ed = (e[k + 1] - e[k - 1]) / (2 * h);
    const double edd = (e[k + 1] - 2 * e[k] + e[k - 1]) / (h * h);
    const Eigen::Vector2d row(-ed, -e[k]);
    ata += row * row.transpose();
    atb += row * edd;
  }
  const Eigen::Vector2d ab = ata.ldlt().solve(atb);
  return {std::sqrt(ab(1)), ab(0) / (2 * std::sqrt(ab(1)))};
}

}  // namespace mic::test

// Rigid-body model of the planar free-flyer without the object (paper Sec. 2.1).
//
// Tree: one free-floating base (body 0, coordinates x0, y0, psi0) carrying
// n_app planar chains of revolute joints. Joint vector
//   q = (x0, y0, psi0, theta^(1), ..., theta^(n_app))          Eq. (1)-(2)
// with joint 1 of each chain measured from the base x axis and later joints
// relative to the previous link. Body b >= 1 is the link driven by q column
// b + 2, so "body index = column - 2".
//
// Split as in pinocchio: a constant Model (built once from ControllerConfig)
// and a per-cycle Data workspace sized once. The algorithms write into Data:
//   forward_kinematics(model, data, q, qdot)   positions, velocities, and the
//                                              velocity-product ("bias")
//                                              accelerations Jdot*qdot
//   mass_matrix(model, data)                   H(q)
//   nonlinear_terms(model, data)               C(q, qdot) (no gravity)
//   output_jacobian(model, data)               Xtilde, Jc, Jcdot*qdot, Eq. (35)
//   task_space(model, data)                    Htilde, Ctilde, Eq. (4)
//   body_point_jacobian(...)                   Eq. (33)
// H and C are assembled from the body Jacobians (Lagrange's form of the
// Newton-Euler equations): H = sum_b m_b Jv_b^T Jv_b + I_b Jw_b^T Jw_b and
// C = sum_b Jv_b^T m_b a_b,bias (in the plane omega x I omega = 0), using only
// the columns of each body's ancestors. The bias acceleration a_b,bias is the
// body CM's acceleration at qddot = 0, propagated outward from the base.
#pragma once

#include "mic/config.hpp"
#include "mic/types.hpp"

namespace mic {

/// One chain of the tree, in the scalar of the model.
template <class S>
struct AppendageModel {
  Role role = Role::kManipulator;
  EndEffector end_effector = EndEffector::kNone;
  int n_joints = 0;
  int first_col = 0;     // q index of its joint 1
  int out_row = 0;       // first row of its block in Xtilde
  int n_out = 0;         // 2 (end-effector x, y) or 1 (absolute angle)
  int manipulator = -1;  // index among the manipulators, -1 for an antenna or a wheel
  Vec2<S> mount_b = Vec2<S>::Zero();     // mount point in the base frame
  Vec2<S> ee_offset = Vec2<S>::Zero();   // end-effector point from the tip, last-link frame
  std::array<S, kMaxJointsPerAppendage> r{};
  std::array<S, kMaxJointsPerAppendage> l{};
  std::array<S, kMaxJointsPerAppendage> mass{};
  std::array<S, kMaxJointsPerAppendage> inertia{};
  std::array<S, kMaxJointsPerAppendage> torque_limit{};
  std::array<S, kMaxJointsPerAppendage> q0{};
};

/// Constant description of the tree; built once by build_model().
template <class S>
struct Model {
  int nq = 0;          // N, also the size of Xtilde (square Jc)
  int n_app = 0;
  int n_manip = 0;
  int n_wheel = 0;     // reaction wheels (Role::kWheel)
  int n_bodies = 0;    // 1 + number of joints
  S base_mass = S(0);
  S base_inertia = S(0);
  std::array<AppendageModel<S>, kMaxAppendages> app{};
  std::array<int, kMaxManipulators> manip_app{};  // appendage of manipulator i
  std::array<int, kMaxBodies> body_app{};         // appendage of body b (b >= 1)
  std::array<int, kMaxBodies> body_link{};        // link index within it
};

/// Per-cycle workspace; construct once with the model (sizes fixed then).
template <class S>
struct Data {
  VecN<S> q, qdot;
  // Body kinematics (index = body; 0 = base).
  std::array<Vec2<S>, kMaxBodies> com{};        // CM position, inertial
  std::array<Vec2<S>, kMaxBodies> com_vel{};
  std::array<Vec2<S>, kMaxBodies> com_acc_bias{};
  std::array<Vec2<S>, kMaxBodies> joint_pos{};  // proximal joint of body b >= 1
  std::array<S, kMaxBodies> angle{};            // absolute angle
  std::array<S, kMaxBodies> omega{};
  // End-effector points (index = appendage; the tip or the RCC centre).
  std::array<Vec2<S>, kMaxAppendages> ee_pos{};
  std::array<Vec2<S>, kMaxAppendages> ee_vel{};
  std::array<Vec2<S>, kMaxAppendages> ee_acc_bias{};
  std::array<Vec2<S>, kMaxAppendages> tip_pos{};

  MatN<S> H;
  VecN<S> C;
  VecN<S> xt;          // Xtilde
  VecN<S> xt_dot;      // Jc qdot
  MatN<S> Jc;
  VecN<S> Jcdot_qdot;
  Eigen::PartialPivLU<MatN<S>> Jc_lu;
  MatN<S> Jc_inv;
  MatN<S> Htilde;
  VecN<S> Ctilde;
  MatN<S> tmp;
  VecN<S> tmpv;

  Data() = default;
  explicit Data(const Model<S>& model) { resize(model); }
  void resize(const Model<S>& model) {
    const Eigen::Index n = model.nq;
    q.setZero(n);
    qdot.setZero(n);
    H.setZero(n, n);
    C.setZero(n);
    xt.setZero(n);
    xt_dot.setZero(n);
    Jc.setZero(n, n);
    Jcdot_qdot.setZero(n);
    Jc_lu = Eigen::PartialPivLU<MatN<S>>(n);
    Jc_inv.setZero(n, n);
    Htilde.setZero(n, n);
    Ctilde.setZero(n);
    tmp.setZero(n, n);
    tmpv.setZero(n);
  }
};

// ---------------------------------------------------------------------------
// Building the model (start-up)
// ---------------------------------------------------------------------------

/// Tip position and last-link angle of appendage a at base pose (p0, psi) and
/// joint angles theta (the appendage's own joints). Used at start-up.
template <class S>
inline void chain_tip(const AppendageModel<S>& a, const Vec2<S>& p0, S psi, const S* theta,
                      Vec2<S>* tip, S* last_angle) {
  Vec2<S> p = p0 + rot2(psi) * a.mount_b;
  S phi = psi;
  for (int k = 0; k < a.n_joints; ++k) {
    const auto uk = static_cast<std::size_t>(k);
    phi += theta[k];
    p += (a.r[uk] + a.l[uk]) * unit2(phi);
  }
  *tip = p;
  *last_angle = phi;
}

/// Builds the constant model from the start-up configuration. Returns nullptr
/// on success, else a static message naming the offending parameter.
/// The end-effector point of an "rcc" manipulator is the RCC centre: a point
/// fixed on its last link, offset from the tip so that it coincides with its
/// grasp point at t = 0 (RCC unloaded). The object's initial pose is fixed by
/// the first "pivot" manipulator (its tip is its grasp point) and
/// object_initial_angle_rad.
template <class S>
inline const char* build_model(const ControllerConfig& cfg, Model<S>& m) {
  m = Model<S>{};
  if (!(cfg.base_mass_kg > 0.0)) return "base.mass_kg must be > 0";
  if (!(cfg.base_inertia_kgm2 > 0.0)) return "base.inertia_kgm2 must be > 0";
  if (cfg.n_appendages < 1 || cfg.n_appendages > kMaxAppendages)
    return "number of appendages outside 1..kMaxAppendages";
  m.base_mass = static_cast<S>(cfg.base_mass_kg);
  m.base_inertia = static_cast<S>(cfg.base_inertia_kgm2);
  m.n_app = cfg.n_appendages;
  int col = 3;
  int row = 3;
  int body = 1;
  for (int ia = 0; ia < cfg.n_appendages; ++ia) {
    const auto& ac = cfg.appendage[static_cast<std::size_t>(ia)];
    auto& a = m.app[static_cast<std::size_t>(ia)];
    a.role = ac.role;
    a.end_effector = ac.end_effector;
    a.n_joints = ac.n_joints;
    if (ac.n_joints < 1 || ac.n_joints > kMaxJointsPerAppendage)
      return "appendage joint count outside 1..kMaxJointsPerAppendage";
    if (col + ac.n_joints > kMaxDof) return "total degrees of freedom exceed kMaxDof";
    if (ac.role == Role::kManipulator) {
      if (ac.n_joints != 2)
        return "a planar manipulator needs exactly 2 joints (its outputs are x_E, y_E)";
      if (ac.end_effector == EndEffector::kNone)
        return "a manipulator needs end_effector \"pivot\" or \"rcc\"";
      if (m.n_manip >= kMaxManipulators) return "more manipulators than kMaxManipulators";
      a.n_out = 2;
      a.manipulator = m.n_manip;
      m.manip_app[static_cast<std::size_t>(m.n_manip)] = ia;
      ++m.n_manip;
    } else if (ac.role == Role::kWheel) {
      if (ac.n_joints != 1) return "a reaction wheel needs exactly 1 joint";
      if (!(ac.link_r_m[0] == 0.0)) return "a reaction wheel needs link_r_m = 0 (its CM on its axis)";
      if (ac.end_effector != EndEffector::kNone) return "a reaction wheel has end_effector \"none\"";
      a.n_out = 1;  // its absolute angle: a row of Jc, with no impedance (task_errors)
      a.manipulator = -1;
      ++m.n_wheel;
    } else {
      if (ac.n_joints != 1) return "an antenna needs exactly 1 joint (its output is its absolute angle)";
      a.n_out = 1;
      a.manipulator = -1;
    }
    a.first_col = col;
    a.out_row = row;
    if (!(ac.mount_radius_m >= 0.0)) return "appendage mount_radius_m must be >= 0";
    a.mount_b = static_cast<S>(ac.mount_radius_m) * unit2(static_cast<S>(ac.mount_angle_rad));
    for (int k = 0; k < ac.n_joints; ++k) {
      const auto uk = static_cast<std::size_t>(k);
      if (!(ac.link_mass_kg[uk] > 0.0)) return "appendage link_mass_kg must be > 0";
      if (!(ac.link_inertia_kgm2[uk] > 0.0)) return "appendage link_inertia_kgm2 must be > 0";
      if (!(ac.link_r_m[uk] >= 0.0) || !(ac.link_l_m[uk] >= 0.0))
        return "appendage link_r_m / link_l_m must be >= 0";
      if (!(ac.joint_torque_limit_Nm[uk] > 0.0)) return "appendage joint_torque_limit_Nm must be > 0";
      a.r[uk] = static_cast<S>(ac.link_r_m[uk]);
      a.l[uk] = static_cast<S>(ac.link_l_m[uk]);
      a.mass[uk] = static_cast<S>(ac.link_mass_kg[uk]);
      a.inertia[uk] = static_cast<S>(ac.link_inertia_kgm2[uk]);
      a.torque_limit[uk] = static_cast<S>(ac.joint_torque_limit_Nm[uk]);
      a.q0[uk] = static_cast<S>(ac.initial_joint_angle_rad[uk]);
      m.body_app[static_cast<std::size_t>(body)] = ia;
      m.body_link[static_cast<std::size_t>(body)] = k;
      ++body;
    }
    col += ac.n_joints;
    row += a.n_out;
  }
  m.nq = col;
  m.n_bodies = body;
  if (row != col) return "outputs do not match the degrees of freedom (Jc must be square)";
  if (m.n_manip < 1) return "at least one manipulator is needed to hold the object";

  // RCC centres (start-up): object pose from the first pivot manipulator.
  const S psi0 = static_cast<S>(cfg.base_initial_angle_rad);
  const S th_obj = static_cast<S>(cfg.object_initial_angle_rad);
  const Vec2<S> p0 = Vec2<S>::Zero();  // the offset is invariant to the base position
  int pivot = -1;
  for (int i = 0; i < m.n_manip && pivot < 0; ++i) {
    if (m.app[static_cast<std::size_t>(m.manip_app[static_cast<std::size_t>(i)])].end_effector ==
        EndEffector::kPivot)
      pivot = i;
  }
  bool has_rcc = false;
  for (int i = 0; i < m.n_manip; ++i)
    has_rcc = has_rcc || m.app[static_cast<std::size_t>(m.manip_app[static_cast<std::size_t>(i)])]
                                 .end_effector == EndEffector::kRcc;
  if (has_rcc) {
    if (pivot < 0) return "an \"rcc\" end-effector needs a \"pivot\" manipulator to fix the object's initial pose";
    const auto& ap = m.app[static_cast<std::size_t>(m.manip_app[static_cast<std::size_t>(pivot)])];
    Vec2<S> tip;
    S phi;
    chain_tip(ap, p0, psi0, ap.q0.data(), &tip, &phi);
    const auto& gp = cfg.grasp_point_m[static_cast<std::size_t>(pivot)];
    const Vec2<S> obj = tip - rot2(th_obj) * Vec2<S>(static_cast<S>(gp[0]), static_cast<S>(gp[1]));
    for (int i = 0; i < m.n_manip; ++i) {
      auto& a = m.app[static_cast<std::size_t>(m.manip_app[static_cast<std::size_t>(i)])];
      if (a.end_effector != EndEffector::kRcc) continue;
      const auto& g = cfg.grasp_point_m[static_cast<std::size_t>(i)];
      const Vec2<S> grasp = obj + rot2(th_obj) * Vec2<S>(static_cast<S>(g[0]), static_cast<S>(g[1]));
      chain_tip(a, p0, psi0, a.q0.data(), &tip, &phi);
      a.ee_offset = rot2(phi).transpose() * (grasp - tip);
    }
  }
  return nullptr;
}

// ---------------------------------------------------------------------------
// Kinematics
// ---------------------------------------------------------------------------

/// Forward kinematics with velocities and bias accelerations (qddot = 0).
/// q, qdot: dim model.nq. Planar rigid-body relations, for a point at d from a
/// reference point of the same body: v = v_ref + omega perp(d),
/// a_bias = a_ref,bias - omega^2 d (the angular accelerations vanish at qddot = 0).
template <class S, class DerivedQ, class DerivedV>
inline void forward_kinematics(const Model<S>& model, Data<S>& data,
                               const Eigen::MatrixBase<DerivedQ>& q,
                               const Eigen::MatrixBase<DerivedV>& qdot) {
  eigen_assert(q.size() == model.nq && qdot.size() == model.nq);
  data.q = q;
  data.qdot = qdot;
  const Vec2<S> p0(q(0), q(1));
  const Vec2<S> v0(qdot(0), qdot(1));
  const S psi = q(2);
  const S w0 = qdot(2);
  data.com[0] = p0;
  data.com_vel[0] = v0;
  data.com_acc_bias[0].setZero();
  data.joint_pos[0] = p0;
  data.angle[0] = psi;
  data.omega[0] = w0;
  const Mat2<S> r0 = rot2(psi);
  for (int ia = 0; ia < model.n_app; ++ia) {
    const auto& a = model.app[static_cast<std::size_t>(ia)];
    const Vec2<S> dm = r0 * a.mount_b;
    Vec2<S> p = p0 + dm;
    Vec2<S> v = v0 + w0 * perp(dm);
    Vec2<S> acc = -w0 * w0 * dm;
    S phi = psi;
    S w = w0;
    for (int k = 0; k < a.n_joints; ++k) {
      const auto uk = static_cast<std::size_t>(k);
      const int col = a.first_col + k;
      const auto b = static_cast<std::size_t>(col - 2);
      phi += q(col);
      w += qdot(col);
      const Vec2<S> u = unit2(phi);
      const Vec2<S> dc = a.r[uk] * u;
      data.joint_pos[b] = p;
      data.angle[b] = phi;
      data.omega[b] = w;
      data.com[b] = p + dc;
      data.com_vel[b] = v + w * perp(dc);
      data.com_acc_bias[b] = acc - w * w * dc;
      const Vec2<S> dn = (a.r[uk] + a.l[uk]) * u;
      p += dn;
      v += w * perp(dn);
      acc -= w * w * dn;
    }
    const auto ua = static_cast<std::size_t>(ia);
    const Vec2<S> de = rot2(phi) * a.ee_offset;
    data.tip_pos[ua] = p;
    data.ee_pos[ua] = p + de;
    data.ee_vel[ua] = v + w * perp(de);
    data.ee_acc_bias[ua] = acc - w * w * de;
  }
}

/// Body index of the last link of appendage a.
template <class S>
inline int last_body(const Model<S>& model, int ia) {
  const auto& a = model.app[static_cast<std::size_t>(ia)];
  return a.first_col + a.n_joints - 1 - 2;
}

/// Linear-velocity column of q column `col` for a point p on a body that
/// depends on it (requires forward_kinematics first).
template <class S>
inline Vec2<S> point_column(const Data<S>& data, int col, const Vec2<S>& p) {
  if (col == 0) return Vec2<S>(S(1), S(0));
  if (col == 1) return Vec2<S>(S(0), S(1));
  // col 2 (base rotation) rotates about the base CM = joint_pos[0]
  return perp<S>(p - data.joint_pos[static_cast<std::size_t>(col - 2)]);
}

/// Columns of q that move body b: the base's three and the body's ancestor joints.
template <class S>
inline int body_columns(const Model<S>& model, int b, int* cols) {
  cols[0] = 0;
  cols[1] = 1;
  cols[2] = 2;
  if (b == 0) return 3;
  const auto& a = model.app[static_cast<std::size_t>(model.body_app[static_cast<std::size_t>(b)])];
  const int link = model.body_link[static_cast<std::size_t>(b)];
  for (int k = 0; k <= link; ++k) cols[3 + k] = a.first_col + k;
  return 4 + link;
}

/// Eq. (33): J (3 x N) with (vx, vy, omega)^T = J qdot for the point p_world
/// fixed on body b. Requires forward_kinematics.
template <class S>
inline void body_point_jacobian(const Model<S>& model, const Data<S>& data, int b,
                                const Vec2<S>& p_world, Jac3N<S>& J) {
  J.setZero(3, model.nq);
  int cols[3 + kMaxJointsPerAppendage];
  const int nc = body_columns(model, b, cols);
  for (int i = 0; i < nc; ++i) {
    const int c = cols[i];
    J.template block<2, 1>(0, c) = point_column(data, c, p_world);
    J(2, c) = c >= 2 ? S(1) : S(0);
  }
}

/// H(q) (requires forward_kinematics). H = sum_b m_b Jv^T Jv + I_b Jw^T Jw.
template <class S>
inline void mass_matrix(const Model<S>& model, Data<S>& data) {
  data.H.setZero(model.nq, model.nq);
  int cols[3 + kMaxJointsPerAppendage];
  Vec2<S> jv[3 + kMaxJointsPerAppendage];
  for (int b = 0; b < model.n_bodies; ++b) {
    const int nc = body_columns(model, b, cols);
    S mass;
    S inertia;
    if (b == 0) {
      mass = model.base_mass;
      inertia = model.base_inertia;
    } else {
      const auto& a = model.app[static_cast<std::size_t>(model.body_app[static_cast<std::size_t>(b)])];
      const auto k = static_cast<std::size_t>(model.body_link[static_cast<std::size_t>(b)]);
      mass = a.mass[k];
      inertia = a.inertia[k];
    }
    const Vec2<S>& p = data.com[static_cast<std::size_t>(b)];
    for (int i = 0; i < nc; ++i) jv[i] = point_column(data, cols[i], p);
    for (int i = 0; i < nc; ++i) {
      const S wi = cols[i] >= 2 ? S(1) : S(0);
      for (int j = 0; j <= i; ++j) {
        const S wj = cols[j] >= 2 ? S(1) : S(0);
        const S h = mass * jv[i].dot(jv[j]) + inertia * wi * wj;
        data.H(cols[i], cols[j]) += h;
        if (i != j) data.H(cols[j], cols[i]) += h;
      }
    }
  }
}

/// C(q, qdot), the velocity-product terms (no gravity in orbit). Requires
/// forward_kinematics. C = sum_b Jv_b^T m_b a_b,bias: Newton-Euler at qddot = 0.
template <class S>
inline void nonlinear_terms(const Model<S>& model, Data<S>& data) {
  data.C.setZero(model.nq);
  int cols[3 + kMaxJointsPerAppendage];
  for (int b = 1; b < model.n_bodies; ++b) {  // the base CM has no bias acceleration
    const int nc = body_columns(model, b, cols);
    const auto& a = model.app[static_cast<std::size_t>(model.body_app[static_cast<std::size_t>(b)])];
    const auto k = static_cast<std::size_t>(model.body_link[static_cast<std::size_t>(b)]);
    const auto ub = static_cast<std::size_t>(b);
    const Vec2<S> f = a.mass[k] * data.com_acc_bias[ub];
    for (int i = 0; i < nc; ++i) data.C(cols[i]) += point_column(data, cols[i], data.com[ub]).dot(f);
  }
}

/// Kinetic energy as the sum over bodies, from the propagated body velocities
/// (independent of H; used to check qdot^T H qdot / 2).
template <class S>
inline S kinetic_energy_bodies(const Model<S>& model, const Data<S>& data) {
  S t = S(0.5) * (model.base_mass * data.com_vel[0].squaredNorm() +
                  model.base_inertia * data.omega[0] * data.omega[0]);
  for (int b = 1; b < model.n_bodies; ++b) {
    const auto& a = model.app[static_cast<std::size_t>(model.body_app[static_cast<std::size_t>(b)])];
    const auto k = static_cast<std::size_t>(model.body_link[static_cast<std::size_t>(b)]);
    const auto ub = static_cast<std::size_t>(b);
    t += S(0.5) * (a.mass[k] * data.com_vel[ub].squaredNorm() +
                   a.inertia[k] * data.omega[ub] * data.omega[ub]);
  }
  return t;
}

/// Xtilde, Jc and Jcdot*qdot of Eq. (35) (requires forward_kinematics).
/// Xtilde = (x0, y0, psi0, then per appendage: x_E, y_E for a manipulator,
/// the last link's absolute angle for an antenna).
template <class S>
inline void output_jacobian(const Model<S>& model, Data<S>& data) {
  const int n = model.nq;
  data.Jc.setZero(n, n);
  data.Jcdot_qdot.setZero(n);
  data.xt(0) = data.q(0);
  data.xt(1) = data.q(1);
  data.xt(2) = data.q(2);
  data.Jc(0, 0) = S(1);
  data.Jc(1, 1) = S(1);
  data.Jc(2, 2) = S(1);
  for (int ia = 0; ia < model.n_app; ++ia) {
    const auto& a = model.app[static_cast<std::size_t>(ia)];
    const auto ua = static_cast<std::size_t>(ia);
    const int r = a.out_row;
    if (a.role == Role::kManipulator) {
      const Vec2<S>& p = data.ee_pos[ua];
      data.xt.template segment<2>(r) = p;
      data.Jc.template block<2, 1>(r, 0) = point_column(data, 0, p);
      data.Jc.template block<2, 1>(r, 1) = point_column(data, 1, p);
      data.Jc.template block<2, 1>(r, 2) = point_column(data, 2, p);
      for (int k = 0; k < a.n_joints; ++k)
        data.Jc.template block<2, 1>(r, a.first_col + k) = point_column(data, a.first_col + k, p);
      data.Jcdot_qdot.template segment<2>(r) = data.ee_acc_bias[ua];
    } else {
      data.xt(r) = data.angle[static_cast<std::size_t>(last_body(model, ia))];
      data.Jc(r, 2) = S(1);
      for (int k = 0; k < a.n_joints; ++k) data.Jc(r, a.first_col + k) = S(1);
      data.Jcdot_qdot(r) = S(0);
    }
  }
  data.xt_dot.noalias() = data.Jc * data.qdot;
}

/// Eq. (4): Htilde = Jc^-T H Jc^-1, Ctilde = Jc^-T (C - H Jc^-1 Jcdot qdot).
/// Requires mass_matrix, nonlinear_terms and output_jacobian.
template <class S>
inline void task_space(const Model<S>& model, Data<S>& data) {
  const Eigen::Index n = model.nq;
  data.Jc_lu.compute(data.Jc);
  data.Jc_inv = data.Jc_lu.solve(MatN<S>::Identity(n, n));
  data.tmp.noalias() = data.H * data.Jc_inv;                   // H Jc^-1
  data.Htilde.noalias() = data.Jc_inv.transpose() * data.tmp;  // Jc^-T H Jc^-1
  data.tmpv = data.C;
  data.tmpv.noalias() -= data.tmp * data.Jcdot_qdot;
  data.Ctilde.noalias() = data.Jc_inv.transpose() * data.tmpv;
}

/// Everything the law needs, in order.
template <class S, class DerivedQ, class DerivedV>
inline void compute_all(const Model<S>& model, Data<S>& data, const Eigen::MatrixBase<DerivedQ>& q,
                        const Eigen::MatrixBase<DerivedV>& qdot) {
  forward_kinematics(model, data, q, qdot);
  mass_matrix(model, data);
  nonlinear_terms(model, data);
  output_jacobian(model, data);
  task_space(model, data);
}

}  // namespace mic

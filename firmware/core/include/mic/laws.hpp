// The control laws beside MIC, behind the one seam Controller::step calls (evaluate_any), with
// the same M_des, Kp, Kd and desired trajectories wherever a law has them. The equations, their
// signs and their sources are in docs/laws.md.
//
//   MIC            mic/law.hpp (Eq. 16-23): every participant (base, end-effectors, object,
//                  antennas) shows M_des e'' + Kd e' + Kp e = -F_c (Eq. 27).
//   OIC            Object Impedance Control (Schneider & Cannon 1992; the MIC paper, Sec. 1;
//                  Moosavian & Papadopoulos 1998, Eq. 10):
//                    object:  xddot_cmd = xddot_des + M_des^-1 (Kd e' + Kp e + F_c)
//                             F_e,req   = G# (M xddot_cmd + F_omega - F_c) + (I - G# G) f_int
//                    end-effectors follow the object kinematically (rigid grasp): their task
//                    acceleration is xddot_cmd, realised by computed torque on the whole tree,
//                    with F_e,req fed forward;
//                    base:    Q_b = Kp e_b + Kd e_b' (PD through thrusters and torque);
//                    antennas: tau = Kp e + Kd e' on the absolute angle.
//   decentralized  each end-effector i: xddot_Ei = xddot_Ei,des + M_des^-1 (Kd e_i' + Kp e_i),
//                  computed torque with no force term (no object model, no contact-force
//                  feedback); base and antennas PD as under OIC.
//   jt_pd          Q = Jc^T (Kp e~ + Kd e~'), e~ the Xtilde errors (Eq. 21): no model.
//
// OIC and the decentralized law fix some task rows by their acceleration (the end-effectors)
// and the others by their force (the base's generalized force Q_b in joint space, each
// antenna's task force). solve_mixed finds the rest from the task-space dynamics
// Htilde Xtilde'' + Ctilde = Qtilde - F_r (Eq. 4; F_r the forces the end-effectors exert on the
// object, fed forward) and Q = Jc^T Qtilde (Eq. 5): one N x N LU per cycle, no heap.
#pragma once

#include "mic/law.hpp"

namespace mic {

/// Workspace of solve_mixed (sized at start-up).
template <class S>
struct LawWorkspace {
  MatN<S> A;
  VecN<S> rhs, z, acc, qt_known, fr;
  Eigen::PartialPivLU<MatN<S>> lu;
  std::array<bool, kMaxDof> acc_given{};  // row fixed by its acceleration: the end-effectors'

  /// Sizes the workspace for the model; the rows fixed by their acceleration are the
  /// manipulators' (OIC and the decentralized law), the others (base, antennas) by their force.
  void resize(const Model<S>& model) {
    const Eigen::Index n = model.nq;
    A.setZero(n, n);
    rhs.setZero(n);
    z.setZero(n);
    acc.setZero(n);
    qt_known.setZero(n);
    fr.setZero(n);
    lu = Eigen::PartialPivLU<MatN<S>>(n);
    acc_given.fill(false);
    for (int ia = 0; ia < model.n_app; ++ia) {
      const auto& a = model.app[static_cast<std::size_t>(ia)];
      if (a.role == Role::kManipulator)
        for (int k = 0; k < 2; ++k) acc_given[static_cast<std::size_t>(a.out_row + k)] = true;
    }
  }
};

/// Mixed task-space computed torque. In: ws.acc_given; ws.acc at the acceleration rows;
/// ws.qt_known at the antenna rows (their task force); qb = the base's generalized force
/// (inertial fx, fy, n: joint space); ws.fr = the forces the end-effectors exert on the object
/// (fed forward, at their rows). Unknowns z: the acceleration of every force row and the task
/// force of every acceleration row, from
///   Htilde a + Ctilde + F_r = Qtilde,  Qtilde_b = Q_b - sum_{r >= 3} Jc(r, 0:3)^T Qtilde_r.
/// Out: out.xt_ddot_cmd = the task acceleration the model predicts, out.qt_app = Qtilde,
/// out.Q = Jc^T Qtilde (whose base rows equal qb).
template <class S>
inline void solve_mixed(const Model<S>& model, const Data<S>& data, const Vec3<S>& qb, LawWorkspace<S>& ws,
                        LawOutput<S>& out) {
  const Eigen::Index n = model.nq;
  // the known part of Qtilde: the antenna rows, and the base rows without the acceleration rows'
  ws.qt_known.template head<3>() = qb;
  for (Eigen::Index r = 3; r < n; ++r) {
    if (ws.acc_given[static_cast<std::size_t>(r)]) {
      ws.qt_known(r) = S(0);
    } else {
      ws.qt_known.template head<3>() -= data.Jc.row(r).template head<3>().transpose() * ws.qt_known(r);
    }
  }
  for (Eigen::Index r = 0; r < n; ++r)
    if (!ws.acc_given[static_cast<std::size_t>(r)]) ws.acc(r) = S(0);
  ws.rhs = ws.qt_known - data.Ctilde - ws.fr;
  ws.rhs.noalias() -= data.Htilde * ws.acc;
  for (Eigen::Index j = 0; j < n; ++j) {
    if (ws.acc_given[static_cast<std::size_t>(j)]) {
      ws.A.col(j).setZero();
      ws.A(j, j) = S(-1);
      ws.A.col(j).template head<3>() = data.Jc.row(j).template head<3>().transpose();
    } else {
      ws.A.col(j) = data.Htilde.col(j);
    }
  }
  ws.lu.compute(ws.A);
  ws.z = ws.lu.solve(ws.rhs);
  out.xt_ddot_cmd = ws.acc;
  out.qt_app = ws.qt_known;
  for (Eigen::Index j = 0; j < n; ++j) {
    if (ws.acc_given[static_cast<std::size_t>(j)]) {
      out.qt_app(j) = ws.z(j);
      out.qt_app.template head<3>() -= data.Jc.row(j).template head<3>().transpose() * ws.z(j);
    } else {
      out.xt_ddot_cmd(j) = ws.z(j);
    }
  }
  out.Q.noalias() = data.Jc.transpose() * out.qt_app;
}

/// PD on the base (inertial fx, fy and torque: the thrusters and the reaction torque) and on
/// every antenna's absolute angle (its task force), from the Xtilde errors in out.
template <class S>
inline Vec3<S> base_and_antenna_pd(const Model<S>& model, const Gains<S>& g, LawWorkspace<S>& ws,
                                   const LawOutput<S>& out) {
  for (int ia = 0; ia < model.n_app; ++ia) {
    const auto& a = model.app[static_cast<std::size_t>(ia)];
    if (a.role != Role::kAntenna) continue;
    ws.qt_known(a.out_row) = g.kp * out.et(a.out_row) + g.kd * out.et_dot(a.out_row);
  }
  return Vec3<S>(g.kp * out.et.template head<3>() + g.kd * out.et_dot.template head<3>());
}

/// Object Impedance Control (see the header comment). f_int: the squeeze magnitude.
template <class S>
inline void evaluate_oic(const Model<S>& model, const ObjectModel<S>& obj, const Gains<S>& g, S f_int,
                         const Data<S>& data, const Desired<S>& des, const LawInput<S>& in, LawWorkspace<S>& ws,
                         LawOutput<S>& out) {
  const Eigen::Index n = model.nq;
  object_impedance(obj, g, des, in, out);
  if (f_int != S(0) && obj.n_grasp > 1) {
    // each grasp pushes toward the grasp points' centroid; (I - G# G) keeps only the internal part
    const Mat2<S> r = rot2(in.obj_pose(2));
    Vec2<S> centroid = Vec2<S>::Zero();
    for (int i = 0; i < obj.n_grasp; ++i) centroid += r * obj.grasp[static_cast<std::size_t>(i)];
    centroid /= static_cast<S>(obj.n_grasp);
    VecE<S> f(2 * obj.n_grasp);
    for (int i = 0; i < obj.n_grasp; ++i) {
      const Vec2<S> d = centroid - r * obj.grasp[static_cast<std::size_t>(i)];
      const S len = d.norm();
      f.template segment<2>(2 * i) = len > S(0) ? Vec2<S>(d * (f_int / len)) : Vec2<S>::Zero();
    }
    const Vec2<S> net = obj.G * f;
    out.fe_req += f;
    out.fe_req.noalias() -= obj.Gp * net;
  }
  task_errors(model, data, des, out);
  out.qt_f.setZero(n);
  out.qt_react.setZero(n);
  ws.fr.setZero(n);
  for (int ia = 0; ia < model.n_app; ++ia) {
    const auto& a = model.app[static_cast<std::size_t>(ia)];
    if (a.role != Role::kManipulator) continue;
    ws.acc.template segment<2>(a.out_row) = out.x_ddot_cmd;  // rigid grasp: the EE moves with the object
    ws.fr.template segment<2>(a.out_row) = out.fe_req.template segment<2>(2 * a.manipulator);
    out.qt_f.template segment<2>(a.out_row) = out.fe_req.template segment<2>(2 * a.manipulator);
    out.qt_react.template segment<2>(a.out_row) = -out.fe_model.template segment<2>(2 * a.manipulator);
  }
  const Vec3<S> qb = base_and_antenna_pd(model, g, ws, out);
  solve_mixed(model, data, qb, ws, out);
  out.qt_m = out.qt_app - out.qt_f;
}

/// The outputs of a law without an object model: the object's errors (reported), no required
/// end-effector force, Eq. (20)'s reading of the measured ones, the Xtilde errors.
template <class S>
inline void model_free_errors(const Model<S>& model, const ObjectModel<S>& obj, const Data<S>& data,
                              const Desired<S>& des, const LawInput<S>& in, LawOutput<S>& out) {
  const Eigen::Index n = model.nq;
  out.e = des.x - in.obj_pose.template head<2>();
  out.e_dot = des.x_dot - in.obj_rate.template head<2>();
  out.x_ddot_cmd = des.x_ddot;
  out.fe_req.setZero(2 * obj.n_grasp);
  out.fe_model.noalias() = obj.Gp * (obj.G * in.fe_meas);
  task_errors(model, data, des, out);
  out.qt_f.setZero(n);
  out.qt_react.setZero(n);
}

/// Decentralized impedance (see the header comment): no object model, no force feedback.
template <class S>
inline void evaluate_decentralized(const Model<S>& model, const ObjectModel<S>& obj, const Gains<S>& g,
                                   const Data<S>& data, const Desired<S>& des, const LawInput<S>& in,
                                   LawWorkspace<S>& ws, LawOutput<S>& out) {
  const S minv = S(1) / g.m_des;
  model_free_errors(model, obj, data, des, in, out);
  ws.fr.setZero(model.nq);
  for (int ia = 0; ia < model.n_app; ++ia) {
    const auto& a = model.app[static_cast<std::size_t>(ia)];
    if (a.role != Role::kManipulator) continue;
    ws.acc.template segment<2>(a.out_row) =
        des.xt_ddot.template segment<2>(a.out_row) +
        minv * (g.kd * out.et_dot.template segment<2>(a.out_row) + g.kp * out.et.template segment<2>(a.out_row));
    out.qt_react.template segment<2>(a.out_row) = -out.fe_model.template segment<2>(2 * a.manipulator);
  }
  const Vec3<S> qb = base_and_antenna_pd(model, g, ws, out);
  solve_mixed(model, data, qb, ws, out);
  out.qt_m = out.qt_app;
}

/// Jacobian-transpose PD (see the header comment): no model, no force feedback.
template <class S>
inline void evaluate_jt_pd(const Model<S>& model, const ObjectModel<S>& obj, const Gains<S>& g,
                           const Data<S>& data, const Desired<S>& des, const LawInput<S>& in, LawOutput<S>& out) {
  model_free_errors(model, obj, data, des, in, out);
  out.xt_ddot_cmd.setZero(model.nq);
  out.qt_app = g.kp * out.et + g.kd * out.et_dot;
  out.qt_m = out.qt_app;
  out.Q.noalias() = data.Jc.transpose() * out.qt_app;
}

/// The seam Controller::step calls: one law, chosen at start-up.
template <class S>
inline void evaluate_any(Law law, const Model<S>& model, const ObjectModel<S>& obj, const Gains<S>& g, S f_int,
                         const Data<S>& data, const Desired<S>& des, const LawInput<S>& in, LawWorkspace<S>& ws,
                         LawOutput<S>& out) {
  switch (law) {
    case Law::kMic: evaluate_law(model, obj, g, data, des, in, out); return;
    case Law::kOic: evaluate_oic(model, obj, g, f_int, data, des, in, ws, out); return;
    case Law::kDecentralized: evaluate_decentralized(model, obj, g, data, des, in, ws, out); return;
    case Law::kJtPd: evaluate_jt_pd(model, obj, g, data, des, in, out); return;
  }
}

}  // namespace mic

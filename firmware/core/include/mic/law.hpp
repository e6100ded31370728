// The Multiple Impedance Control law (paper Sec. 2.3), one pure evaluation.
//
//   object:  xddot_cmd = xddot_des + M_des^-1 (Kd edot + Kp e + F_c)     (29), (16)
//            F_e,req   = G# { M xddot_cmd + F_omega - (F_c + F_o) }       (17)
//   system:  Qtilde_f     = (0_base, F_e,req^(i) at the rows of EE i, 0_antenna)   (19)
//            Qtilde_react = (0, -F_e^(i), 0), F_e by Eq. (20)                       (19), (20)
//            Qtilde_m     = Htilde Mt_des^-1 [Mt_des Xt_ddot_des + Kt_d et_dot + Kt_p et
//                                           + U_fc F_c] + Ctilde                    (23)
//            Q = Jc^T (Qtilde_m + Qtilde_f)                                          (5)
// Errors are desired minus actual (e = X_des - X), as in Eq. (21).
//
// Reading of U_fc F_c (Eq. 22a) for the planar tree: F_c = (fx, fy, n) is the
// contact wrench on the object. Each block of Xtilde receives the components
// that match its coordinates: the base block (x0, y0, psi0) gets (fx, fy, n),
// each end-effector block (x_E, y_E) gets (fx, fy), an antenna (absolute
// angle) gets none. In the object's impedance (X = (xG, yG)) F_c is (fx, fy).
#pragma once

#include "mic/model.hpp"
#include "mic/object.hpp"

namespace mic {

/// Impedance parameters, the same on every axis (Eq. 22).
template <class S>
struct Gains {
  S m_des = S(1);
  S kp = S(0);
  S kd = S(0);
  S ufc_base = S(1);  // weight of the base block of U_fc (Eq. 22a): 1 = the paper
};

/// Desired trajectories (Sec. 4): x(t) = start + travel (1 - exp(-rate t)).
template <class S>
struct Trajectory {
  Vec2<S> object_start = Vec2<S>::Zero();
  Vec2<S> object_travel = Vec2<S>::Zero();
  S object_rate = S(0);
  S object_angle = S(0);  // the object's nominal (initial) angle: orientation is not controlled
  Vec2<S> base_start = Vec2<S>::Zero();
  Vec2<S> base_travel = Vec2<S>::Zero();
  S base_rate = S(0);
  S base_angle = S(0);
  std::array<S, kMaxAppendages> antenna_angle{};  // initial absolute angle of each antenna
  S t0 = S(0);  // controller time the approaches start from (the anchor: 0, or a re-anchoring)
};

template <class S>
struct Desired {
  VecN<S> xt, xt_dot, xt_ddot;  // Xtilde_des and rates
  Vec2<S> x, x_dot, x_ddot;     // X_des of the object
};

/// Exponential approach start + travel (1 - exp(-rate t)) and its two rates.
template <class S>
inline void exp_approach(const Vec2<S>& start, const Vec2<S>& travel, S rate, S t, Vec2<S>* x,
                         Vec2<S>* xd, Vec2<S>* xdd) {
  using std::exp;
  const S e = exp(-rate * t);
  *x = start + travel * (S(1) - e);
  *xd = travel * (rate * e);
  *xdd = travel * (-rate * rate * e);
}

/// Sec. 2.3: Xtilde_des from the object's desired trajectory and the grasp
/// (EE i at X_des + R(theta_nominal) r_e^(i)), the base trajectory, and each
/// antenna's constant absolute angle.
template <class S>
inline void desired_trajectory(const Model<S>& model, const ObjectModel<S>& obj, const Trajectory<S>& tr,
                               S t, Desired<S>& d) {
  const Eigen::Index n = model.nq;
  d.xt.setZero(n);
  d.xt_dot.setZero(n);
  d.xt_ddot.setZero(n);
  exp_approach(tr.object_start, tr.object_travel, tr.object_rate, t - tr.t0, &d.x, &d.x_dot, &d.x_ddot);
  Vec2<S> b, bd, bdd;
  exp_approach(tr.base_start, tr.base_travel, tr.base_rate, t - tr.t0, &b, &bd, &bdd);
  d.xt.template head<2>() = b;
  d.xt_dot.template head<2>() = bd;
  d.xt_ddot.template head<2>() = bdd;
  d.xt(2) = tr.base_angle;
  const Mat2<S> r = rot2(tr.object_angle);
  for (int ia = 0; ia < model.n_app; ++ia) {
    const auto& a = model.app[static_cast<std::size_t>(ia)];
    if (a.role == Role::kManipulator) {
      d.xt.template segment<2>(a.out_row) = d.x + r * obj.grasp[static_cast<std::size_t>(a.manipulator)];
      d.xt_dot.template segment<2>(a.out_row) = d.x_dot;
      d.xt_ddot.template segment<2>(a.out_row) = d.x_ddot;
    } else {
      d.xt(a.out_row) = tr.antenna_angle[static_cast<std::size_t>(ia)];
    }
  }
}

/// Inputs of one evaluation besides the model workspace (which must hold
/// compute_all at the measured q, qdot).
template <class S>
struct LawInput {
  Vec3<S> obj_pose = Vec3<S>::Zero();  // xG, yG, theta (inertial)
  Vec3<S> obj_rate = Vec3<S>::Zero();
  S obj_alpha = S(0);                  // estimated object angular acceleration
  Vec3<S> fc_hat = Vec3<S>::Zero();    // contact wrench estimate (fx, fy, n)
  VecE<S> fe_meas;                     // measured F_e (fx, fy per EE), on the object
};

template <class S>
struct LawOutput {
  VecN<S> et, et_dot;  // Xtilde errors
  VecN<S> qt_m, qt_f, qt_react, qt_app, Q;
  VecN<S> xt_ddot_cmd;  // commanded task acceleration (bracket of Eq. 23 / M_des)
  Vec2<S> e = Vec2<S>::Zero(), e_dot = Vec2<S>::Zero(), x_ddot_cmd = Vec2<S>::Zero();
  VecE<S> fe_req;    // Eq. (17)
  VecE<S> fe_model;  // Eq. (20)
};

/// Rows of the U_fc F_c term (see the header comment).
template <class S>
inline void add_ufc_fc(const Model<S>& model, const Vec3<S>& fc, S base_weight, VecN<S>& v) {
  v.template head<3>() += base_weight * fc;
  for (int ia = 0; ia < model.n_app; ++ia) {
    const auto& a = model.app[static_cast<std::size_t>(ia)];
    if (a.role == Role::kManipulator) v.template segment<2>(a.out_row) += fc.template head<2>();
  }
}

/// Object impedance, Eq. (16)-(17): e, e_dot, the commanded object acceleration and F_e,req
/// (G# of the net force), and Eq. (20) with the measured forces.
template <class S>
inline void object_impedance(const ObjectModel<S>& obj, const Gains<S>& g, const Desired<S>& des,
                             const LawInput<S>& in, LawOutput<S>& out) {
  const S minv = S(1) / g.m_des;
  const Vec2<S> fc2 = in.fc_hat.template head<2>();
  out.e = des.x - in.obj_pose.template head<2>();
  out.e_dot = des.x_dot - in.obj_rate.template head<2>();
  out.x_ddot_cmd = des.x_ddot + minv * (g.kd * out.e_dot + g.kp * out.e + fc2);
  const S mo = obj.mass + obj.source_mass;  // M of X = (xG, yG)
  const Vec2<S> fw = object_nonlinear2(obj, in.obj_pose(2), in.obj_rate(2), in.obj_alpha);
  const Vec2<S> net = mo * out.x_ddot_cmd + fw - fc2;  // F_o = 0
  out.fe_req.noalias() = obj.Gp * net;
  // Eq. (20): F_e = G# [M xddot + F_omega - (F_c + F_o)] with xddot from the
  // measured forces, i.e. M xddot = G F_e,meas + F_c - F_omega.
  const Vec2<S> net_meas = obj.G * in.fe_meas;
  out.fe_model.noalias() = obj.Gp * net_meas;
}

/// Eq. (21): Xtilde errors, desired minus actual; the angle rows (psi0, antennas) wrapped
/// into (-pi, pi].
template <class S>
inline void task_errors(const Model<S>& model, const Data<S>& data, const Desired<S>& des, LawOutput<S>& out) {
  out.et = des.xt - data.xt;
  out.et(2) = wrap_angle(out.et(2));
  out.et_dot = des.xt_dot - data.xt_dot;
  for (int ia = 0; ia < model.n_app; ++ia) {
    const auto& a = model.app[static_cast<std::size_t>(ia)];
    if (a.role == Role::kAntenna) out.et(a.out_row) = wrap_angle(out.et(a.out_row));
    if (a.role == Role::kWheel) {  // a momentum source has no impedance: no error, no task
      out.et(a.out_row) = S(0);
      out.et_dot(a.out_row) = S(0);
    }
  }
}

/// Reaction wheels take the base's attitude torque (Role::kWheel, docs/robots.md "Reaction
/// wheels"). A wheel whose CM is on its axis is dynamically decoupled from the rest of the tree
/// but for its motor torque u, which acts +u on the wheel and -u on the base. So the motion the
/// law asked for with base torque Q(2) and wheel torque u is obtained with base torque 0 and
/// wheel torque u - Q(2): each wheel in turn takes what its torque limit allows, and the base's
/// thrusters keep the rest. In: q = the law's joint-space Q; out: q with the torque moved.
template <class S>
inline void allocate_to_wheels(const Model<S>& model, VecN<S>& q) {
  for (int ia = 0; ia < model.n_app; ++ia) {
    const auto& a = model.app[static_cast<std::size_t>(ia)];
    if (a.role != Role::kWheel) continue;
    const S want = q(a.first_col) - q(2);            // the wheel takes all of the base torque
    const S u_new = clamp_abs(want, a.torque_limit[0]);
    q(2) = u_new - want;                             // what its limit leaves to the base: 0 if none
    q(a.first_col) = u_new;
  }
}

/// The MIC law: pure function of (model workspace at the measured state,
/// desired trajectories, object state, contact estimate, measured forces).
/// The angle rows of the errors (psi0, antenna) are wrapped into (-pi, pi].
template <class S>
inline void evaluate_law(const Model<S>& model, const ObjectModel<S>& obj, const Gains<S>& g,
                         const Data<S>& data, const Desired<S>& des, const LawInput<S>& in,
                         LawOutput<S>& out) {
  const Eigen::Index n = model.nq;
  const S minv = S(1) / g.m_des;

  // Object impedance, Eq. (16)-(17).
  object_impedance(obj, g, des, in, out);

  // System impedance, Eq. (21)-(23).
  task_errors(model, data, des, out);
  out.qt_f.setZero(n);
  out.qt_react.setZero(n);
  for (int ia = 0; ia < model.n_app; ++ia) {
    const auto& a = model.app[static_cast<std::size_t>(ia)];
    if (a.role == Role::kManipulator) {
      out.qt_f.template segment<2>(a.out_row) = out.fe_req.template segment<2>(2 * a.manipulator);
      out.qt_react.template segment<2>(a.out_row) = -out.fe_model.template segment<2>(2 * a.manipulator);
    }
  }
  out.xt_ddot_cmd = g.kd * out.et_dot + g.kp * out.et;
  add_ufc_fc(model, in.fc_hat, g.ufc_base, out.xt_ddot_cmd);
  out.xt_ddot_cmd *= minv;
  out.xt_ddot_cmd += des.xt_ddot;
  out.qt_m = data.Ctilde;
  out.qt_m.noalias() += data.Htilde * out.xt_ddot_cmd;
  out.qt_app = out.qt_m + out.qt_f;
  out.Q.noalias() = data.Jc.transpose() * out.qt_app;
}

}  // namespace mic

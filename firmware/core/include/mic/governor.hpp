// Authority governor (beyond the paper; README "Authority governor").
//
// The MIC law asks, at rest in contact, for the contact force F_c = -Kp e
// (Eq. 27). That force reaches the base through the arms: the base must hold
// its moment about the base CM, |d x F| with d from the base CM to the object
// (the paper's case: |F| ~ 92 N at ~0.43 m, ~40 N m, against a 20 N m limit),
// and its push, |F|, with its thrusters. The governor bounds the demanded
// force before the law sees it:
//
//   F_max = share * s * min(tau_max / max(lever, lever_min), min(thrust_max))
//   lever = |d x u|, u = e / |e| (the direction of the demanded force)
//
// and, when Kp |e| > F_max, holds the object's desired point back (and the
// end-effectors' desired points with it, the grasp is rigid): a governed
// reference x_g that advances toward x_des only as far as Kp |x_g - x| <= F_max
// allows (a reference governor), so the impedance keeps its stiffness and
// damping about a held point.
// s in [s_min, 1] is the anti-windup factor: it decreases while the base
// torque command saturates (the budget was too optimistic, e.g. transients
// or the attitude's own needs) and recovers when it does not. Where the bound
// does not bind, nothing is changed (bit-identical to the paper's law).
// No heap, no exceptions.
#pragma once

#include <cmath>

#include "mic/types.hpp"

namespace mic {

template <class S>
struct GovernorParams {
  bool enabled = false;
  S share = S(0.5);         // of the base's torque / thrust authority
  S torque_limit = S(0);    // N m
  S thrust_limit = S(0);    // N (smaller body axis)
  S lever_min = S(0.05);    // m: below this the torque bound is not the binding one
  S scale_min = S(0.2);     // anti-windup floor
  S scale_down_per_s = S(2.0);  // while the base torque saturates
  S scale_up_per_s = S(0.5);    // while it does not
  S retreat_m_per_s = S(0.05);  // largest speed of the reference back toward the object
};

template <class S>
struct GovernorState {
  S scale = S(1);   // anti-windup factor s
  S bound_N = S(0);  // F_max of the last cycle
  S lever_m = S(0);
  bool active = false;  // the bound held the reference back in the last cycle
  bool primed = false;
  Vec2<S> xg = Vec2<S>::Zero();  // the governed object reference
};

/// The force bound F_max (N) for a demanded force along unit vector u at the
/// object position p_obj, base CM p_base, anti-windup factor `scale`.
template <class S>
inline S contact_force_bound(const GovernorParams<S>& g, const Vec2<S>& p_obj, const Vec2<S>& p_base,
                             const Vec2<S>& u, S scale, S* lever_out = nullptr) {
  using std::abs;
  const Vec2<S> d = p_obj - p_base;
  const S lever = abs(d.x() * u.y() - d.y() * u.x());
  if (lever_out) *lever_out = lever;
  const S f_tau = g.torque_limit / (lever > g.lever_min ? lever : g.lever_min);
  const S f = f_tau < g.thrust_limit ? f_tau : g.thrust_limit;
  return g.share * scale * f;
}

/// Anti-windup update from the last cycle's base-torque saturation, period dt.
template <class S>
inline void governor_windup(const GovernorParams<S>& g, bool torque_saturated, S dt, GovernorState<S>& st) {
  if (torque_saturated) {
    st.scale -= g.scale_down_per_s * dt;
    if (st.scale < g.scale_min) st.scale = g.scale_min;
  } else {
    st.scale += g.scale_up_per_s * dt;
    if (st.scale > S(1)) st.scale = S(1);
  }
}

/// The governed object reference x_g, a state: each cycle it moves toward the
/// desired point x_des by the largest fraction k in [0, 1] that keeps
/// kp |x_g - x| <= F_max (x: the measured object), so it stops advancing while
/// the bound binds and the impedance keeps its full stiffness and damping about
/// a held point (moving the reference with the object would remove both). When
/// the demand is already above the bound (the bound fell: anti-windup, lever),
/// x_g retreats toward the object at most retreat_m_per_s. Returns true and
/// (x_g, its rate, acceleration 0) when x_g differs from x_des; false, leaving
/// the outputs untouched and x_g = x_des, when the bound does not bind.
template <class S>
inline bool govern_reference(const GovernorParams<S>& g, S kp, const Vec2<S>& x_des, const Vec2<S>& x,
                             const Vec2<S>& p_base, S dt, GovernorState<S>& st, Vec2<S>* xg,
                             Vec2<S>* xg_dot, Vec2<S>* xg_ddot) {
  using std::sqrt;
  if (!st.primed) {
    st.xg = x_des;
    st.primed = true;
  }
  const Vec2<S> e = x_des - x;
  const S en = sqrt(e.squaredNorm());
  st.active = false;
  if (!(kp > S(0)) || !(en > S(0))) {
    st.xg = x_des;
    return false;
  }
  st.bound_N = contact_force_bound(g, x, p_base, Vec2<S>(e / en), st.scale, &st.lever_m);
  if (kp * en <= st.bound_N) {
    st.xg = x_des;
    return false;
  }
  const S r = st.bound_N / kp;
  const Vec2<S> a = st.xg - x;
  const S an = sqrt(a.squaredNorm());
  Vec2<S> next = st.xg;
  if (an > r) {
    // above the bound already: retreat toward the object, rate-limited
    const S step = (an - r) < g.retreat_m_per_s * dt ? (an - r) : g.retreat_m_per_s * dt;
    next = st.xg - a * (step / an);
  } else {
    // advance toward x_des up to the bound: |a + k d| = r, the positive root
    const Vec2<S> d = x_des - st.xg;
    const S dd = d.squaredNorm();
    if (dd > S(0)) {
      const S ad = a.dot(d);
      const S disc = ad * ad - dd * (a.squaredNorm() - r * r);
      S k = (-ad + sqrt(disc > S(0) ? disc : S(0))) / dd;
      k = k < S(0) ? S(0) : (k > S(1) ? S(1) : k);
      next = st.xg + k * d;
    }
  }
  *xg_dot = dt > S(0) ? Vec2<S>((next - st.xg) / dt) : Vec2<S>::Zero();
  st.xg = next;
  *xg = next;
  *xg_ddot = Vec2<S>::Zero();
  st.active = true;
  return true;
}

}  // namespace mic

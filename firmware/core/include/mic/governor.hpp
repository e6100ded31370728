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
// reference x_g, a state that advances toward x_des only while
// Kp |x_g - x| < F_max and retreats toward the object while above it, at a
// speed proportional to the margin (a reference governor), so the impedance
// keeps its stiffness and damping about a point that moves smoothly.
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
  S advance_m_per_s = S(0.5);   // largest speed of the reference toward x_des (above the
                                //   trajectory's 0.8 m/s peak only at t < 2.3 s, where it never binds)
  S retreat_m_per_s = S(0.2);   // largest speed of the reference back toward the object (20 N/s at Kp 100)
  S band_m = S(0.02);           // margin, as a distance kp |x_g - x|, over which the speed goes 0 -> max
  S estimate_limit = S(2.0);    // the contact-force estimate the law sees, at most this many bounds
  S inertia_max = S(5.0);       // largest factor on M_des while the thrust saturates
  S inertia_up_per_s = S(10.0);  // its rate while the thrust saturates
  S inertia_down_per_s = S(0.5);  // and back toward 1 while it does not
};

template <class S>
struct GovernorState {
  S scale = S(1);   // anti-windup factor s
  S inertia = S(1);  // factor on M_des in the law (>= 1)
  S bound_N = S(0);  // F_max of the last cycle
  S lever_m = S(0);
  bool active = false;  // the bound held the reference back in the last cycle
  bool engaged = false;  // x_g is a state of its own (since the demand first exceeded the bound)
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

/// The contact-force estimate the law sees: its force part limited in magnitude to
/// g.estimate_limit times the force the base can hold along it (contact_force_bound at
/// scale 1). An impact peaks far above that bound for a few milliseconds (183-300 N against
/// 23 N at M_des 0.2); the low-pass would turn its impulse into a force that lasts about
/// 1 / (2 pi f_c) after the object has bounced off, which the law, through U_fc / M_des,
/// answers as a push from a wall that is no longer touched.
template <class S>
inline Vec2<S> limit_contact_estimate(const GovernorParams<S>& g, const Vec2<S>& f, const Vec2<S>& p_obj,
                                      const Vec2<S>& p_base) {
  using std::sqrt;
  const S fn = sqrt(f.squaredNorm());
  if (!(fn > S(0))) return f;
  const S lim = g.estimate_limit * contact_force_bound(g, p_obj, p_base, Vec2<S>(f / fn), S(1));
  return fn > lim ? Vec2<S>(f * (lim / fn)) : f;
}

/// v moved toward target by at most step (>= 0), never past it: the ramp of both anti-windup
/// factors below.
template <class S>
inline S ramp_toward(S v, S target, S step) {
  if (v > target) return v - step < target ? target : v - step;
  return v + step > target ? target : v + step;
}

/// Anti-windup update from the last cycle's base-torque saturation, period dt: s falls toward
/// scale_min at scale_down_per_s while saturated, and rises back to 1 at scale_up_per_s.
template <class S>
inline void governor_windup(const GovernorParams<S>& g, bool torque_saturated, S dt, GovernorState<S>& st) {
  st.scale = torque_saturated ? ramp_toward(st.scale, g.scale_min, g.scale_down_per_s * dt)
                              : ramp_toward(st.scale, S(1), g.scale_up_per_s * dt);
}

/// Inertia anti-windup: the law's desired inertia is M_des * st.inertia. Every force the
/// law feeds back reaches the base's thrusters amplified by about H_b / M_des (75 kg / 0.2 kg
/// at M_des 0.2: 1 N of estimate error asks for 375 N against a 100 N limit); while the thrust
/// saturates, the factor grows toward inertia_max, so the base is asked for accelerations it
/// can give, and it returns to 1 (the paper's impedance) while it does not.
template <class S>
inline void governor_inertia(const GovernorParams<S>& g, bool thrust_saturated, S dt, GovernorState<S>& st) {
  st.inertia = thrust_saturated ? ramp_toward(st.inertia, g.inertia_max, g.inertia_up_per_s * dt)
                                : ramp_toward(st.inertia, S(1), g.inertia_down_per_s * dt);
}

/// The governed object reference x_g, a state that engages when the demand
/// first exceeds the bound (x_g = x_des at that instant, so the reference is
/// continuous) and then moves at a rate set by the margin to the bound,
///
///   m = clamp((F_max - kp |x_g - x|) / (kp band_m), -1, 1)
///   sigma = m + max(0, -c), c = u . (x_des - x_g) / |x_des - x_g|
///   x_g' = min(sigma, 1) advance_m_per_s (toward x_des)  when sigma >= 0,
///          min(-sigma, 1) retreat_m_per_s (toward x)     when sigma < 0,
///
/// (u: the demand's direction, x_g - x; c < 0 when x_des came back between x_g
/// and the object, where advancing lowers the demand and needs no margin),
/// so x_g settles where kp |x_g - x| = F_max (time constant band / speed) and
/// its rate is continuous in the measurements: the measured object enters the
/// rate only through m, with gain speed / band. (An earlier version put x_g
/// on the bound every cycle, x_g = x + (F_max / kp) u, whose finite-difference
/// rate carried the object's sensor noise divided by dt into Kd: the base
/// torque command chattered between -3 and -20 N m in a period of 4-5 cycles
/// and was clipped in 19-25 % of the cycles after contact.) It releases,
/// x_g = x_des and false again, once x_g is back on x_des with the demand
/// inside the bound. Returns true and (x_g, its rate, acceleration 0) while
/// engaged; false, leaving the outputs untouched and x_g = x_des, otherwise.
template <class S>
inline bool govern_reference(const GovernorParams<S>& g, S kp, const Vec2<S>& x_des, const Vec2<S>& x,
                             const Vec2<S>& p_base, S dt, GovernorState<S>& st, Vec2<S>* xg,
                             Vec2<S>* xg_dot, Vec2<S>* xg_ddot) {
  using std::sqrt;
  st.active = false;
  if (!(kp > S(0))) {
    st.xg = x_des;
    st.engaged = false;
    return false;
  }
  const Vec2<S> e = x_des - x;
  const S en = sqrt(e.squaredNorm());
  // the paper's demand kp (x_des - x) is within the bound along its own direction (en > 0)
  const auto demand_inside = [&](S* bound, S* lever) {
    const S b = contact_force_bound(g, x, p_base, Vec2<S>(e / en), st.scale, lever);
    if (bound) *bound = b;
    return kp * en <= b;
  };
  if (!st.engaged) {
    if (!(en > S(0)) || demand_inside(&st.bound_N, &st.lever_m)) {
      st.xg = x_des;
      return false;
    }
    st.engaged = true;
    st.xg = x_des;
  }
  // engaged: the demanded force is kp (x_g - x), along a = x_g - x
  const Vec2<S> a = st.xg - x;
  const S an = sqrt(a.squaredNorm());
  const Vec2<S> u = an > S(0) ? Vec2<S>(a / an) : (en > S(0) ? Vec2<S>(e / en) : Vec2<S>(S(1), S(0)));
  st.bound_N = contact_force_bound(g, x, p_base, u, st.scale, &st.lever_m);
  S m = (st.bound_N - kp * an) / (kp * g.band_m);
  m = m > S(1) ? S(1) : (m < S(-1) ? S(-1) : m);
  const Vec2<S> d = x_des - st.xg;
  const S dn = sqrt(d.squaredNorm());
  // c < 0: advancing toward x_des lowers the demand (x_des came back between x_g and x), so
  // the margin does not hold the advance back; sigma is continuous in c and m.
  const S c = dn > S(0) ? S(u.dot(d) / dn) : S(0);
  const S sigma = m + (c < S(0) ? S(-c) : S(0));
  Vec2<S> v = Vec2<S>::Zero();
  if (sigma >= S(0)) {
    const S step = g.advance_m_per_s * (sigma < S(1) ? sigma : S(1)) * dt;
    if (dn <= step) {  // back on x_des
      if (!(en > S(0)) || demand_inside(nullptr, nullptr)) {
        st.engaged = false;
        st.xg = x_des;
        return false;
      }
      v = dt > S(0) ? Vec2<S>(d / dt) : Vec2<S>::Zero();
    } else {
      v = dt > S(0) ? Vec2<S>(d * (step / (dt * dn))) : Vec2<S>::Zero();
    }
  } else if (an > S(0)) {
    S speed = (sigma > S(-1) ? S(-sigma) : S(1)) * g.retreat_m_per_s;
    if (dt > S(0) && speed * dt > an) speed = an / dt;  // never past the object
    v = -u * speed;
  }
  st.xg += v * dt;
  *xg = st.xg;
  *xg_dot = v;
  *xg_ddot = Vec2<S>::Zero();
  st.active = true;
  return true;
}

}  // namespace mic

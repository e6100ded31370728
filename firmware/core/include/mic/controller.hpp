// mic::Controller<S>: the MIC law as one periodic step, with the contact-force
// estimator (Eq. 28-30), the actuator mapping and limits, and the modes.
//
//   mic::Controller<double> ctl;
//   if (const char* err = ctl.configure(cfg)) { /* start-up error */ }
//   ... every period:
//   ctl.step(measurements, t_s, period_s, output);   // no heap, no clock, no I/O
//
// Modes (each transition reports a Reason):
//   init  after configure/reset: zero commands until a complete, valid, fresh
//         measurement set arrives -> run (kSensorsValid). After reset() or
//         anchor_at_next_set() that entry re-anchors the desired trajectory at the
//         measured state (a restarted controller, a recovery: no yank back to the
//         trajectory's start): object and base approach the same goals from where
//         they are, x_d(t) = x_m + (goal - x_m)(1 - exp(-rate (t - t_a))).
//   run   the MIC law
//   hold  a cycle without a complete valid measurement set repeats the last
//         command; from controller.hold_after_missed_cycles consecutive such
//         cycles the mode is hold (kSensorMissing); the next complete set
//         returns to run (kSensorsRecovered, estimator history restarted)
//   safe  from controller.safe_after_missed_cycles consecutive missed cycles
//         (kSensorLossPersistent), a non-finite output (kNonFinite), a bad
//         period (kBadPeriod) or request_safe() (kExternalRequest): zero thrust
//         and base torque, joint damping tau = -c thetadot (limited). Latched
//         until reset() (-> init, kReset).
//   supervisor (config [supervisor], off unless enabled): in run, once every quantity has been
//         within its bound (armed), an object error, task error or base rate beyond its bound
//         for supervisor.violation_cycles consecutive cycles -> safe (kLossOfControl); supervisor.max_holds entries into hold within
//         supervisor.hold_window_s -> safe (kHoldsTooFrequent). Loss of control is a fault.
#pragma once

#include "mic/config.hpp"
#include "mic/filter.hpp"
#include "mic/governor.hpp"
#include "mic/law.hpp"
#include "mic/laws.hpp"
#include "mic/model.hpp"
#include "mic/object.hpp"

namespace mic {

enum class Mode : std::uint8_t { kInit = 0, kRun = 1, kHold = 2, kSafe = 3 };

enum class Reason : std::uint8_t {
  kNone = 0,             // no transition this cycle
  kNotConfigured = 1,    // step() before a successful configure()
  kConfigured = 2,       // configure() succeeded (-> init)
  kSensorsValid = 3,     // init -> run: first complete measurement set
  kSensorMissing = 4,    // run -> hold
  kSensorsRecovered = 5, // hold -> run
  kSensorLossPersistent = 6,  // -> safe
  kNonFinite = 7,        // -> safe: a non-finite command or measurement
  kBadPeriod = 8,        // -> safe: period_s not finite or not > 0
  kExternalRequest = 9,  // -> safe: request_safe()
  kReset = 10,           // safe/any -> init: reset()
  kLossOfControl = 11,   // -> safe: supervisor, a bound exceeded for violation_cycles cycles
  kHoldsTooFrequent = 12,  // -> safe: supervisor, max_holds holds within hold_window_s
};

inline const char* to_string(Mode m) {
  switch (m) {
    case Mode::kInit: return "init";
    case Mode::kRun: return "run";
    case Mode::kHold: return "hold";
    case Mode::kSafe: return "safe";
  }
  return "?";
}

inline const char* to_string(Reason r) {
  switch (r) {
    case Reason::kNone: return "none";
    case Reason::kNotConfigured: return "not_configured";
    case Reason::kConfigured: return "configured";
    case Reason::kSensorsValid: return "sensors_valid";
    case Reason::kSensorMissing: return "sensor_missing";
    case Reason::kSensorsRecovered: return "sensors_recovered";
    case Reason::kSensorLossPersistent: return "sensor_loss_persistent";
    case Reason::kNonFinite: return "non_finite";
    case Reason::kBadPeriod: return "bad_period";
    case Reason::kExternalRequest: return "external_request";
    case Reason::kReset: return "reset";
    case Reason::kLossOfControl: return "loss_of_control";
    case Reason::kHoldsTooFrequent: return "holds_too_frequent";
  }
  return "?";
}

/// Validity (decoded, E2E checks passed) and freshness (sampled for this cycle).
struct SensorStatus {
  bool valid = false;
  bool fresh = false;
  bool ok() const { return valid && fresh; }
};

/// One cycle's measurements, inertial frame unless stated.
template <class S>
struct Measurements {
  std::array<S, 3> base_pose{};  // x0 (m), y0 (m), psi0 (rad)
  std::array<S, 3> base_rate{};  // m/s, m/s, rad/s
  std::array<S, kMaxJoints> joint_angle{};  // rad, in the order of q (3..N-1)
  std::array<S, kMaxJoints> joint_rate{};   // rad/s
  std::array<S, 3> object_pose{};  // xG (m), yG (m), theta (rad)
  std::array<S, 3> object_rate{};
  /// Force each end-effector exerts ON the object: fx (N), fy (N), nz (N m),
  /// per manipulator in appendage order.
  std::array<std::array<S, 3>, kMaxManipulators> ee_force{};
  SensorStatus base_pose_status, base_rate_status, joint_status, object_pose_status, object_rate_status;
  std::array<SensorStatus, kMaxManipulators> ee_force_status{};
};

/// One cycle's result. Commands are after limiting.
template <class S>
struct Output {
  Mode mode = Mode::kInit;
  Reason reason = Reason::kNone;  // reason of the transition made in this cycle, else kNone
  Reason mode_reason = Reason::kNone;  // reason of the transition into the current mode
  std::uint32_t missed_cycles = 0;
  // Actuators (after limiting).
  std::array<S, 2> base_force_body_N{};  // body-fixed Fx, Fy
  S base_torque_Nm = S(0);
  int n_joints = 0;
  std::array<S, kMaxJoints> joint_torque_Nm{};
  std::uint32_t saturated = 0;  // bit 0 Fx, 1 Fy, 2 base torque, 3 + j joint j
  // Task space (Xtilde = x0, y0, psi0, x_E1, y_E1, ..., antenna angles).
  int n_task = 0;
  std::array<S, kMaxDof> task_error{};       // Xtilde_des - Xtilde
  std::array<S, kMaxDof> task_error_rate{};
  // Object.
  std::array<S, 2> object_position_m{};
  std::array<S, 2> object_desired_m{};
  std::array<S, 2> object_error_m{};
  std::array<S, 3> contact_force_est{};  // fx (N), fy (N), n (N m) on the object
  int n_ee = 0;
  std::array<S, kMaxEeForce> ee_force_required_N{};  // Eq. (17), fx, fy per EE
  std::array<S, kMaxEeForce> ee_force_measured_N{};
};

template <class S>
class Controller {
 public:
  /// Start-up: builds the constant model, object model, gains and
  /// trajectories, and sizes the workspace. Returns nullptr on success, else a
  /// message naming the parameter. The only function that may allocate (it does not).
  const char* configure(const ControllerConfig& cfg) {
    configured_ = false;
    if (const char* err = build_model(cfg, model_)) return err;
    if (const char* err = build_object(cfg, model_.n_manip, obj_)) return err;
    if (!(cfg.desired_mass_kg > 0.0)) return "controller.desired_mass_kg must be > 0";
    if (!(cfg.stiffness_N_per_m >= 0.0)) return "controller.stiffness_N_per_m must be >= 0";
    if (!(cfg.damping_Ns_per_m >= 0.0)) return "controller.damping_Ns_per_m must be >= 0";
    if (!(cfg.safe_joint_damping_Nms_per_rad >= 0.0))
      return "controller.safe_joint_damping_Nms_per_rad must be >= 0";
    if (cfg.hold_after_missed_cycles < 1 || cfg.safe_after_missed_cycles < cfg.hold_after_missed_cycles)
      return "controller: need 1 <= hold_after_missed_cycles <= safe_after_missed_cycles";
    if (!(cfg.thrust_limit_N[0] > 0.0) || !(cfg.thrust_limit_N[1] > 0.0))
      return "base.thrust_limit_N must be > 0";
    if (!(cfg.base_torque_limit_Nm > 0.0)) return "base.torque_limit_Nm must be > 0";
    bool known_law = false;
    for (const Law l : kLaws) known_law = known_law || l == cfg.law;
    if (!known_law) return "controller.law must be mic, oic, decentralized or jt_pd";
    if (!std::isfinite(cfg.internal_force_N)) return "controller.internal_force_N must be finite";
    law_kind_ = cfg.law;
    f_int_ = static_cast<S>(cfg.internal_force_N);
    gains_.m_des = static_cast<S>(cfg.desired_mass_kg);
    gains_.kp = static_cast<S>(cfg.stiffness_N_per_m);
    gains_.kd = static_cast<S>(cfg.damping_Ns_per_m);
    estimator_ = cfg.contact_estimator;
    if (!(cfg.contact_filter_cutoff_Hz >= 0.0) || !std::isfinite(cfg.contact_filter_cutoff_Hz))
      return "controller.contact_filter_cutoff_Hz must be finite and >= 0";
    if (cfg.contact_filter_order != 1 && cfg.contact_filter_order != 2)
      return "controller.contact_filter_order must be 1 or 2";
    if (!(cfg.contact_force_base_gain >= 0.0 && cfg.contact_force_base_gain <= 1.0))
      return "controller.contact_force_base_gain must be in [0, 1]";
    gains_.ufc_base = static_cast<S>(cfg.contact_force_base_gain);
    fc_filter_.configure(cfg.contact_filter_cutoff_Hz, cfg.contact_filter_order);
    if (!(cfg.governor_torque_share > 0.0 && cfg.governor_torque_share <= 1.0))
      return "controller.governor_torque_share must be in (0, 1]";
    gov_ = GovernorParams<S>{};
    gov_.enabled = cfg.authority_governor;
    gov_.share = static_cast<S>(cfg.governor_torque_share);
    gov_.torque_limit = static_cast<S>(cfg.base_torque_limit_Nm);
    gov_.thrust_limit = static_cast<S>(cfg.thrust_limit_N[0] < cfg.thrust_limit_N[1] ? cfg.thrust_limit_N[0]
                                                                                      : cfg.thrust_limit_N[1]);
    hold_after_ = static_cast<std::uint32_t>(cfg.hold_after_missed_cycles);
    safe_after_ = static_cast<std::uint32_t>(cfg.safe_after_missed_cycles);
    safe_damping_ = static_cast<S>(cfg.safe_joint_damping_Nms_per_rad);
    thrust_limit_ = Vec2<S>(static_cast<S>(cfg.thrust_limit_N[0]), static_cast<S>(cfg.thrust_limit_N[1]));
    torque_limit_ = static_cast<S>(cfg.base_torque_limit_Nm);
    if (const char* err = configure_supervisor(cfg)) return err;

    tr_ = Trajectory<S>{};
    tr_.object_start = Vec2<S>(static_cast<S>(cfg.object_start_m[0]), static_cast<S>(cfg.object_start_m[1]));
    tr_.object_travel = Vec2<S>(static_cast<S>(cfg.object_travel_m[0]), static_cast<S>(cfg.object_travel_m[1]));
    tr_.object_rate = static_cast<S>(cfg.object_rate_per_s);
    tr_.object_angle = static_cast<S>(cfg.object_initial_angle_rad);
    tr_.base_start = Vec2<S>(static_cast<S>(cfg.base_start_m[0]), static_cast<S>(cfg.base_start_m[1]));
    tr_.base_travel = Vec2<S>(static_cast<S>(cfg.base_travel_m[0]), static_cast<S>(cfg.base_travel_m[1]));
    tr_.base_rate = static_cast<S>(cfg.base_rate_per_s);
    tr_.base_angle = static_cast<S>(cfg.base_angle_rad);
    for (int ia = 0; ia < model_.n_app; ++ia) {
      const auto& a = model_.app[static_cast<std::size_t>(ia)];
      S phi = static_cast<S>(cfg.base_initial_angle_rad);
      for (int k = 0; k < a.n_joints; ++k) phi += a.q0[static_cast<std::size_t>(k)];
      if (a.role == Role::kAntenna) phi += static_cast<S>(cfg.antenna_angle_offset_rad);
      tr_.antenna_angle[static_cast<std::size_t>(ia)] = phi;
    }
    goal_tr_ = tr_;
    anchor_pending_ = false;
    anchors_ = 0;

    data_.resize(model_);
    const Eigen::Index n = model_.nq;
    q_.setZero(n);
    qdot_.setZero(n);
    des_.xt.setZero(n);
    des_.xt_dot.setZero(n);
    des_.xt_ddot.setZero(n);
    in_.fe_meas.setZero(2 * model_.n_manip);
    law_.et.setZero(n);
    law_.et_dot.setZero(n);
    law_.qt_m.setZero(n);
    law_.qt_f.setZero(n);
    law_.qt_react.setZero(n);
    law_.qt_app.setZero(n);
    law_.Q.setZero(n);
    q_cmd_.setZero(n);
    law_.xt_ddot_cmd.setZero(n);
    law_.fe_req.setZero(2 * model_.n_manip);
    law_.fe_model.setZero(2 * model_.n_manip);
    ws_.resize(model_);
    configured_ = true;
    reset_state(Reason::kConfigured);
    return nullptr;
  }

  /// Back to init (clears the safe latch and the estimator history); the next entry into run
  /// re-anchors the desired trajectory at the measured state.
  void reset() {
    reset_state(Reason::kReset);
    anchor_pending_ = true;
  }

  /// The next entry into run re-anchors the desired trajectory at the measured state (the
  /// application joins a plant that is already moving: a controller restart).
  void anchor_at_next_set() { anchor_pending_ = true; }

  /// The application asks for the safe state (e.g. bus failure).
  void request_safe() {
    if (mode_ != Mode::kSafe) enter(Mode::kSafe, Reason::kExternalRequest);
  }

  /// One control cycle: measurements m sampled at controller time t_s; period_s
  /// is the time since the previous sample (used by the finite differences).
  void step(const Measurements<S>& m, double t_s, double period_s, Output<S>& out) {
    out.reason = Reason::kNone;
    if (!configured_) {
      zero_command(out);
      out.mode = Mode::kInit;
      out.reason = Reason::kNotConfigured;
      out.mode_reason = Reason::kNotConfigured;
      return;
    }
    if (pending_reason_ != Reason::kNone) {
      out.reason = pending_reason_;
      pending_reason_ = Reason::kNone;
    }
    fill_static(out);
    if (!(period_s > 0.0) || !std::isfinite(period_s)) {
      if (mode_ != Mode::kSafe) out.reason = enter(Mode::kSafe, Reason::kBadPeriod);
    }
    const bool complete = measurements_ok(m);
    if (complete) {
      load_state(m);
      if (!finite_inputs(m)) {
        if (mode_ != Mode::kSafe) out.reason = enter(Mode::kSafe, Reason::kNonFinite);
      }
    }

    if (mode_ == Mode::kSafe) {
      safe_command(complete, out);
      finish(out);
      return;
    }

    if (!complete) {
      ++missed_;
      if (mode_ != Mode::kInit) {
        if (missed_ >= safe_after_) {
          out.reason = enter(Mode::kSafe, Reason::kSensorLossPersistent);
          safe_command(false, out);
          finish(out);
          return;
        }
        if (missed_ >= hold_after_ && mode_ == Mode::kRun) {
          out.reason = enter(Mode::kHold, Reason::kSensorMissing);
          if (holds_too_frequent(t_s)) {
            out.reason = enter(Mode::kSafe, Reason::kHoldsTooFrequent);
            safe_command(false, out);
            history_ = 0;
            finish(out);
            return;
          }
        }
        hold_command(out);
      } else {
        zero_command(out);
      }
      history_ = 0;
      finish(out);
      return;
    }

    missed_ = 0;
    if (mode_ == Mode::kInit) {
      out.reason = enter(Mode::kRun, Reason::kSensorsValid);
      if (anchor_pending_) anchor(static_cast<S>(t_s));
    }
    if (mode_ == Mode::kHold) out.reason = enter(Mode::kRun, Reason::kSensorsRecovered);

    // --- run: model, estimator, law, actuators ---
    if (law_kind_ == Law::kJtPd) {  // no model: the kinematics only (Xtilde, Jc, Jc qdot)
      forward_kinematics(model_, data_, q_, qdot_);
      output_jacobian(model_, data_);
    } else {
      compute_all(model_, data_, q_, qdot_);
    }
    desired_trajectory(model_, obj_, tr_, static_cast<S>(t_s), des_);
    estimate(static_cast<S>(period_s));
    if (gov_.enabled) govern(static_cast<S>(period_s));
    Gains<S> g = gains_;
    if (gov_.enabled && gov_state_.inertia != S(1)) g.m_des *= gov_state_.inertia;
    evaluate_any(law_kind_, model_, obj_, g, f_int_, data_, des_, in_, ws_, law_);
    map_actuators(out);
    last_x_ddot_cmd_ = law_.x_ddot_cmd;
    if (!finite_command(out)) {
      out.reason = enter(Mode::kSafe, Reason::kNonFinite);
      safe_command(true, out);
    } else {
      held_ = out;
    }
    fill_law(out);
    // loss of control: beyond a bound after having been within all of them since entering run
    // (a controller started, or restarted, far from its trajectory is not losing control: it has
    // not had it yet; it is armed the first cycle it is within every bound)
    if (mode_ == Mode::kRun && sup_.enabled) {
      if (!beyond_bounds(out)) {
        sup_armed_ = true;
        violations_ = 0;
      } else if (sup_armed_ && ++violations_ >= sup_.violation_cycles) {
        out.reason = enter(Mode::kSafe, Reason::kLossOfControl);
        safe_command(true, out);
      }
    }
    finish(out);
  }

  Output<S> step(const Measurements<S>& m, double t_s, double period_s) {
    Output<S> out;
    step(m, t_s, period_s, out);
    return out;
  }

  Mode mode() const { return mode_; }
  const Model<S>& model() const { return model_; }
  const ObjectModel<S>& object_model() const { return obj_; }
  const Data<S>& data() const { return data_; }
  const LawOutput<S>& law() const { return law_; }
  const Desired<S>& desired() const { return des_; }
  const Gains<S>& gains() const { return gains_; }
  /// The law this controller evaluates ([controller] law) and OIC's squeeze force.
  Law law_kind() const { return law_kind_; }
  S internal_force() const { return f_int_; }
  const Trajectory<S>& trajectory() const { return tr_; }
  /// Re-anchorings of the desired trajectory since configure (restarts, recoveries).
  std::uint32_t anchors() const { return anchors_; }
  /// The authority governor's state of the last run cycle.
  const GovernorState<S>& governor() const { return gov_state_; }
  /// The contact estimate of the last run cycle (fx, fy, n), as used by the law
  /// (after the low-pass filter when controller.contact_filter_cutoff_Hz > 0).
  const Vec3<S>& contact_estimate() const { return in_.fc_hat; }
  /// The unfiltered Eq. (28) estimate of the last run cycle.
  const Vec3<S>& contact_estimate_raw() const { return fc_raw_; }

 private:
  struct SupervisorParams {
    bool enabled = false;
    S object_error_max = S(0), task_position_max = S(0), task_angle_max = S(0), base_rate_max = S(0);
    std::uint32_t violation_cycles = 1;
    double hold_window_s = 0.0;
    int max_holds = 0;
  };

  const char* configure_supervisor(const ControllerConfig& cfg) {
    const double b[] = {cfg.supervisor_object_error_max_m, cfg.supervisor_task_position_error_max_m,
                        cfg.supervisor_task_angle_error_max_rad, cfg.supervisor_base_rate_max_rad_per_s,
                        cfg.supervisor_hold_window_s};
    for (double v : b)
      if (!(v >= 0.0) || !std::isfinite(v)) return "supervisor: every bound and hold_window_s must be finite and >= 0";
    if (cfg.supervisor_violation_cycles < 1) return "supervisor.violation_cycles must be >= 1";
    if (cfg.supervisor_max_holds < 0 || cfg.supervisor_max_holds > kMaxSupervisorHolds)
      return "supervisor.max_holds must be in [0, 256]";
    sup_ = SupervisorParams{};
    sup_.enabled = cfg.supervisor_enabled;
    sup_.object_error_max = static_cast<S>(cfg.supervisor_object_error_max_m);
    sup_.task_position_max = static_cast<S>(cfg.supervisor_task_position_error_max_m);
    sup_.task_angle_max = static_cast<S>(cfg.supervisor_task_angle_error_max_rad);
    sup_.base_rate_max = static_cast<S>(cfg.supervisor_base_rate_max_rad_per_s);
    sup_.violation_cycles = static_cast<std::uint32_t>(cfg.supervisor_violation_cycles);
    sup_.hold_window_s = cfg.supervisor_hold_window_s;
    sup_.max_holds = cfg.supervisor_max_holds;
    return nullptr;
  }

  // |v| > bound, bound 0 = off; no products, so a fixed-point S cannot overflow here
  static bool over(S v, S bound) { return bound > S(0) && (v > bound || -v > bound); }

  /// The run cycle's errors beyond a supervisor bound: object error per axis; X~ (x0, y0,
  /// psi0, x_E, y_E per manipulator, antenna angles): positions and angles apart; psi0 dot.
  bool beyond_bounds(const Output<S>& out) const {
    bool bad = over(out.object_error_m[0], sup_.object_error_max) || over(out.object_error_m[1], sup_.object_error_max);
    const int first_antenna = 3 + 2 * model_.n_manip;
    for (int i = 0; i < model_.nq; ++i) {
      const bool angle = i == 2 || i >= first_antenna;
      bad = bad || over(law_.et(i), angle ? sup_.task_angle_max : sup_.task_position_max);
    }
    return bad || over(qdot_(2), sup_.base_rate_max);
  }

  /// Records an entry into hold at t_s; true when max_holds entries fall within hold_window_s.
  bool holds_too_frequent(double t_s) {
    if (!sup_.enabled || sup_.max_holds <= 0 || !(sup_.hold_window_s > 0.0)) return false;
    hold_times_[static_cast<std::size_t>(hold_next_)] = t_s;
    hold_next_ = (hold_next_ + 1) % sup_.max_holds;
    if (hold_count_ < sup_.max_holds) ++hold_count_;
    if (hold_count_ < sup_.max_holds) return false;
    const double oldest = hold_times_[static_cast<std::size_t>(hold_next_)];   // max_holds entries ago
    return t_s - oldest <= sup_.hold_window_s;
  }

  /// The approaches from the measured object and base positions at controller time t, to the
  /// configured goals (start + travel), with the configured rates.
  void anchor(S t) {
    const Vec2<S> obj_goal = goal_tr_.object_start + goal_tr_.object_travel;
    const Vec2<S> base_goal = goal_tr_.base_start + goal_tr_.base_travel;
    tr_.t0 = t;
    tr_.object_start = in_.obj_pose.template head<2>();
    tr_.object_travel = obj_goal - tr_.object_start;
    tr_.base_start = q_.template head<2>();
    tr_.base_travel = base_goal - tr_.base_start;
    anchor_pending_ = false;
    ++anchors_;
  }

  Reason enter(Mode m, Reason r) {
    mode_ = m;
    mode_reason_ = r;
    return r;
  }

  void reset_state(Reason r) {
    mode_ = Mode::kInit;
    mode_reason_ = r;
    pending_reason_ = r;
    missed_ = 0;
    history_ = 0;
    violations_ = 0;
    sup_armed_ = false;
    hold_count_ = 0;
    hold_next_ = 0;
    in_.fc_hat.setZero();
    fc_raw_.setZero();
    // Clean start: the filter's state is F_c = 0 (the estimate the law uses
    // before the first one). Priming it with the first Eq. (28) estimate held
    // that one-period-late value (0.2 N at M_des 1, 5 N at 0.2) for ~0.5 s,
    // and it entered every block through U_fc F_c / M_des.
    fc_filter_.start(Vec3<S>::Zero());
    gov_state_ = GovernorState<S>{};
    last_saturated_ = 0;
    in_.obj_alpha = S(0);
    last_x_ddot_cmd_.setZero();
    held_ = Output<S>{};
    zero_command(held_);
  }

  bool measurements_ok(const Measurements<S>& m) const {
    bool ok = m.base_pose_status.ok() && m.base_rate_status.ok() && m.joint_status.ok() &&
              m.object_pose_status.ok() && m.object_rate_status.ok();
    for (int i = 0; i < model_.n_manip; ++i) ok = ok && m.ee_force_status[static_cast<std::size_t>(i)].ok();
    return ok;
  }

  bool finite_inputs(const Measurements<S>& m) const {
    using std::isfinite;
    bool ok = q_.allFinite() && qdot_.allFinite();
    for (int i = 0; i < 3; ++i) {
      ok = ok && isfinite(m.object_pose[static_cast<std::size_t>(i)]) &&
           isfinite(m.object_rate[static_cast<std::size_t>(i)]);
    }
    for (int i = 0; i < model_.n_manip; ++i)
      for (int k = 0; k < 3; ++k)
        ok = ok && isfinite(m.ee_force[static_cast<std::size_t>(i)][static_cast<std::size_t>(k)]);
    return ok;
  }

  void load_state(const Measurements<S>& m) {
    for (int i = 0; i < 3; ++i) {
      q_(i) = m.base_pose[static_cast<std::size_t>(i)];
      qdot_(i) = m.base_rate[static_cast<std::size_t>(i)];
    }
    for (int j = 0; j < model_.nq - 3; ++j) {
      q_(3 + j) = m.joint_angle[static_cast<std::size_t>(j)];
      qdot_(3 + j) = m.joint_rate[static_cast<std::size_t>(j)];
    }
    in_.obj_pose = Vec3<S>(m.object_pose[0], m.object_pose[1], m.object_pose[2]);
    in_.obj_rate = Vec3<S>(m.object_rate[0], m.object_rate[1], m.object_rate[2]);
    for (int i = 0; i < model_.n_manip; ++i) {
      const auto ui = static_cast<std::size_t>(i);
      fe_[ui] = Vec3<S>(m.ee_force[ui][0], m.ee_force[ui][1], m.ee_force[ui][2]);
      in_.fe_meas.template segment<2>(2 * i) = fe_[ui].template head<2>();
    }
  }

  /// Eq. (28) with the object acceleration by Eq. (30a), (30b) or (29).
  /// The angular acceleration is always the finite difference of the measured
  /// rate (30a; 30b for kFdPosition). Until the history a method needs exists
  /// (first cycles after init or a gap), the previous estimate is kept.
  void estimate(S dt) {
    const Vec3<S>& y = in_.obj_pose;
    const Vec3<S>& yd = in_.obj_rate;
    Vec3<S> ydd = Vec3<S>::Zero();
    bool have = false;
    if (history_ >= 1) {
      ydd = (yd - prev_rate_) / dt;  // Eq. (30a)
      in_.obj_alpha = ydd(2);
      have = true;
    }
    switch (estimator_) {
      case ContactEstimator::kFdVelocity:
        break;
      case ContactEstimator::kFdPosition:  // Eq. (30b)
        have = history_ >= 2;
        if (have) {
          const Vec3<S> d1 = y - prev_pose_[0];
          const Vec3<S> d0 = prev_pose_[0] - prev_pose_[1];
          ydd = (d1 - d0) / (dt * dt);
          ydd(2) = (wrap_angle(d1(2)) - wrap_angle(d0(2))) / (dt * dt);
          in_.obj_alpha = ydd(2);
        }
        break;
      case ContactEstimator::kDesired:  // Eq. (29), xddot_des
        ydd.template head<2>() = des_.x_ddot;
        break;
      case ContactEstimator::kCommanded:  // Eq. (29), the last commanded acceleration
        ydd.template head<2>() = last_x_ddot_cmd_;
        break;
    }
    // Eq. (28); then the optional low-pass (DC gain 1, exact for the measured period).
    if (have) {
      fc_raw_ = estimate_contact(obj_, y(2), yd(2), ydd, fe_);
      if (gov_.enabled) {
        fc_raw_.template head<2>() = limit_contact_estimate(gov_, Vec2<S>(fc_raw_.template head<2>()),
                                                            Vec2<S>(y.template head<2>()), Vec2<S>(q_(0), q_(1)));
      }
      in_.fc_hat = fc_filter_.update(fc_raw_, dt);
    }
    prev_pose_[1] = prev_pose_[0];
    prev_pose_[0] = y;
    prev_rate_ = yd;
    if (history_ < 2) ++history_;
  }

  /// Authority governor (mic/governor.hpp): anti-windup from the last run
  /// cycle's base-torque saturation, then the bounded object reference; the
  /// end-effectors' and the base's desired points move with the object's.
  void govern(S dt) {
    governor_windup(gov_, (last_saturated_ & 4u) != 0u, dt, gov_state_);
    governor_inertia(gov_, (last_saturated_ & 3u) != 0u, dt, gov_state_);
    Vec2<S> xg, xgd, xgdd;
    const Vec2<S> x = in_.obj_pose.template head<2>();
    const Vec2<S> pb(q_(0), q_(1));
    if (!govern_reference(gov_, gains_.kp, des_.x, x, pb, dt, gov_state_, &xg, &xgd, &xgdd)) return;
    const Vec2<S> shift = xg - des_.x;
    const Vec2<S> shift_dot = xgd - des_.x_dot, shift_ddot = xgdd - des_.x_ddot;
    des_.x = xg;
    des_.x_dot = xgd;
    des_.x_ddot = xgdd;
    // the base's desired point moves with the object's: the whole formation is held back, so
    // the base block does not push the blocked object on its own (its error grew at the base
    // trajectory's speed, and its Kp e_b reached the wall through the arms: the contact force
    // exceeded the bound and the contact broke at M_des 0.5)
    des_.xt.template head<2>() += shift;
    des_.xt_dot.template head<2>() += shift_dot;
    des_.xt_ddot.template head<2>() += shift_ddot;
    for (int ia = 0; ia < model_.n_app; ++ia) {
      const auto& a = model_.app[static_cast<std::size_t>(ia)];
      if (a.role != Role::kManipulator) continue;
      des_.xt.template segment<2>(a.out_row) += shift;
      des_.xt_dot.template segment<2>(a.out_row) = xgd;
      des_.xt_ddot.template segment<2>(a.out_row) = xgdd;
    }
  }

  void map_actuators(Output<S>& out) {
    const S psi = q_(2);
    const Vec2<S> fb = rot2(psi).transpose() * law_.Q.template head<2>();
    out.saturated = 0;
    if (model_.n_wheel > 0) {  // the wheels take the base torque first (law.hpp)
      q_cmd_ = law_.Q;
      allocate_to_wheels(model_, q_cmd_);
    }
    const VecN<S>& qc = model_.n_wheel > 0 ? q_cmd_ : law_.Q;
    const S fx = clamp_abs(fb.x(), thrust_limit_.x());
    const S fy = clamp_abs(fb.y(), thrust_limit_.y());
    const S n0 = clamp_abs(qc(2), torque_limit_);
    if (fx != fb.x()) out.saturated |= 1u;
    if (fy != fb.y()) out.saturated |= 2u;
    if (n0 != qc(2)) out.saturated |= 4u;
    last_saturated_ = out.saturated;
    out.base_force_body_N = {fx, fy};
    out.base_torque_Nm = n0;
    for (int ia = 0; ia < model_.n_app; ++ia) {
      const auto& a = model_.app[static_cast<std::size_t>(ia)];
      for (int k = 0; k < a.n_joints; ++k) {
        const int j = a.first_col + k - 3;
        const S tau = qc(a.first_col + k);
        const S lim = clamp_abs(tau, a.torque_limit[static_cast<std::size_t>(k)]);
        if (lim != tau) out.saturated |= (1u << (3 + j));
        out.joint_torque_Nm[static_cast<std::size_t>(j)] = lim;
      }
    }
  }

  void safe_command(bool rates_valid, Output<S>& out) {
    using std::isfinite;  // and the scalar's own (ADL) for a non-built-in S
    out.base_force_body_N = {S(0), S(0)};
    out.base_torque_Nm = S(0);
    out.saturated = 0;
    for (int ia = 0; ia < model_.n_app; ++ia) {
      const auto& a = model_.app[static_cast<std::size_t>(ia)];
      for (int k = 0; k < a.n_joints; ++k) {
        const int col = a.first_col + k;
        // a reaction wheel coasts: braking it would hand its momentum to the base, which would spin
        const S tau = a.role != Role::kWheel && rates_valid && isfinite(qdot_(col)) ? -safe_damping_ * qdot_(col)
                                                                                   : S(0);
        out.joint_torque_Nm[static_cast<std::size_t>(col - 3)] =
            clamp_abs(tau, a.torque_limit[static_cast<std::size_t>(k)]);
      }
    }
  }

  void hold_command(Output<S>& out) const {
    out.base_force_body_N = held_.base_force_body_N;
    out.base_torque_Nm = held_.base_torque_Nm;
    out.joint_torque_Nm = held_.joint_torque_Nm;
    out.saturated = held_.saturated;
  }

  static void zero_command(Output<S>& out) {
    out.base_force_body_N = {S(0), S(0)};
    out.base_torque_Nm = S(0);
    out.joint_torque_Nm.fill(S(0));
    out.saturated = 0;
  }

  bool finite_command(const Output<S>& out) const {
    using std::isfinite;
    bool ok = isfinite(out.base_force_body_N[0]) && isfinite(out.base_force_body_N[1]) &&
              isfinite(out.base_torque_Nm);
    for (int j = 0; j < model_.nq - 3; ++j) ok = ok && isfinite(out.joint_torque_Nm[static_cast<std::size_t>(j)]);
    return ok && law_.et.allFinite() && in_.fc_hat.allFinite();
  }

  void fill_static(Output<S>& out) const {
    out.n_joints = model_.nq - 3;
    out.n_task = model_.nq;
    out.n_ee = 2 * model_.n_manip;
  }

  void fill_law(Output<S>& out) const {
    for (int i = 0; i < model_.nq; ++i) {
      out.task_error[static_cast<std::size_t>(i)] = law_.et(i);
      out.task_error_rate[static_cast<std::size_t>(i)] = law_.et_dot(i);
    }
    for (int i = 0; i < 2; ++i) {
      const auto ui = static_cast<std::size_t>(i);
      out.object_position_m[ui] = in_.obj_pose(i);
      out.object_desired_m[ui] = des_.x(i);
      out.object_error_m[ui] = law_.e(i);
    }
    for (int i = 0; i < 3; ++i) out.contact_force_est[static_cast<std::size_t>(i)] = in_.fc_hat(i);
    for (int i = 0; i < 2 * model_.n_manip; ++i) {
      out.ee_force_required_N[static_cast<std::size_t>(i)] = law_.fe_req(i);
      out.ee_force_measured_N[static_cast<std::size_t>(i)] = in_.fe_meas(i);
    }
  }

  void finish(Output<S>& out) const {
    out.mode = mode_;
    out.mode_reason = mode_reason_;
    out.missed_cycles = missed_;
  }

  bool configured_ = false;
  Model<S> model_{};
  ObjectModel<S> obj_{};
  Data<S> data_{};
  Gains<S> gains_{};
  Trajectory<S> tr_{};
  Desired<S> des_{};
  LawInput<S> in_{};
  LawOutput<S> law_{};
  LawWorkspace<S> ws_{};
  Law law_kind_ = Law::kMic;
  S f_int_ = S(0);
  ContactEstimator estimator_ = ContactEstimator::kFdVelocity;
  LowPass<S, 3> fc_filter_{};
  GovernorParams<S> gov_{};
  GovernorState<S> gov_state_{};
  std::uint32_t last_saturated_ = 0;
  Vec3<S> fc_raw_ = Vec3<S>::Zero();
  std::uint32_t hold_after_ = 1;
  std::uint32_t safe_after_ = 10;
  S safe_damping_ = S(0);
  Vec2<S> thrust_limit_ = Vec2<S>::Zero();
  S torque_limit_ = S(0);

  Mode mode_ = Mode::kInit;
  Reason mode_reason_ = Reason::kNotConfigured;
  Reason pending_reason_ = Reason::kNone;
  std::uint32_t missed_ = 0;
  int history_ = 0;
  VecN<S> q_, qdot_;
  std::array<Vec3<S>, kMaxManipulators> fe_{};
  VecN<S> q_cmd_;  // the law's Q after the reaction wheels took the base torque
  std::array<Vec3<S>, 2> prev_pose_{};
  Vec3<S> prev_rate_ = Vec3<S>::Zero();
  Vec2<S> last_x_ddot_cmd_ = Vec2<S>::Zero();
  Output<S> held_{};
  SupervisorParams sup_{};
  std::uint32_t violations_ = 0;            // consecutive run cycles beyond a bound
  bool sup_armed_ = false;                  // within every bound once since the last reset
  bool anchor_pending_ = false;             // re-anchor the trajectory at the next entry into run
  std::uint32_t anchors_ = 0;
  Trajectory<S> goal_tr_{};                 // the configured trajectory (its goals)
  std::array<double, kMaxSupervisorHolds> hold_times_{};   // ring of the last hold entries (t_s)
  int hold_count_ = 0, hold_next_ = 0;
};

}  // namespace mic

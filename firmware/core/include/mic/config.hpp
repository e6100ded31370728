// Start-up parameter set of the controller: a plain struct in SI units, in
// double. Filled from the scenario file by mic::load_scenario (start-up only)
// or by hand (benchmark, tests). Nothing here is read during a cycle; the
// controller converts it once into its constant Model / ObjectModel / gains.
#pragma once

#include "mic/types.hpp"

namespace mic {

/// kWheel: a reaction wheel (the base's internal momentum source): one joint, its CM on its
/// axis (link_r_m = 0), no task of its own; it takes the base's attitude torque (docs/robots.md).
enum class Role : std::uint8_t { kManipulator, kAntenna, kWheel };
enum class EndEffector : std::uint8_t { kNone, kPivot, kRcc };

/// Object acceleration used in the contact-force estimate, Eq. (28).
enum class ContactEstimator : std::uint8_t {
  kFdVelocity,  ///< Eq. (30a): (xdot_t - xdot_{t-dt}) / dt
  kFdPosition,  ///< Eq. (30b): (x_t - 2 x_{t-dt} + x_{t-2dt}) / dt^2
  kDesired,     ///< Eq. (29), first alternative: xddot_des
  kCommanded,   ///< Eq. (29), second alternative: last commanded acceleration
};

/// The control law Controller::step evaluates ([controller] law; mic/laws.hpp, docs/laws.md).
/// Every law has the same estimator, modes, supervisor, governor option and telemetry.
enum class Law : std::uint8_t {
  kMic = 0,            ///< Multiple Impedance Control, the paper (Eq. 16-23)
  kOic = 1,            ///< Object Impedance Control (Schneider & Cannon 1992), base PD
  kDecentralized = 2,  ///< an impedance per end-effector about its grasp point's path, base PD
  kJtPd = 3,           ///< task-space PD mapped by Jc^T, no model
};

/// Every law, in the order of its value.
inline constexpr Law kLaws[] = {Law::kMic, Law::kOic, Law::kDecentralized, Law::kJtPd};

/// The scenario's name of a law ("mic", "oic", "decentralized", "jt_pd").
inline const char* to_string(Law l) {
  switch (l) {
    case Law::kMic: return "mic";
    case Law::kOic: return "oic";
    case Law::kDecentralized: return "decentralized";
    case Law::kJtPd: return "jt_pd";
  }
  return "?";
}

/// One planar chain on the base (Table 2 notation: r = joint to CM, l = CM to
/// the next joint or the tip). Joint 1 is measured from the base x axis,
/// further joints from the previous link.
struct AppendageConfig {
  Role role = Role::kManipulator;
  EndEffector end_effector = EndEffector::kNone;
  int n_joints = 0;
  double mount_radius_m = 0.0;
  double mount_angle_rad = 0.0;  // in the base frame
  std::array<double, kMaxJointsPerAppendage> link_r_m{};
  std::array<double, kMaxJointsPerAppendage> link_l_m{};
  std::array<double, kMaxJointsPerAppendage> link_mass_kg{};
  std::array<double, kMaxJointsPerAppendage> link_inertia_kgm2{};
  std::array<double, kMaxJointsPerAppendage> joint_torque_limit_Nm{};
  std::array<double, kMaxJointsPerAppendage> initial_joint_angle_rad{};
};

struct ControllerConfig {
  // [base]
  double base_mass_kg = 0.0;
  double base_inertia_kgm2 = 0.0;
  double base_initial_angle_rad = 0.0;
  std::array<double, 2> thrust_limit_N{};  // body-fixed Fx, Fy
  double base_torque_limit_Nm = 0.0;

  // [[appendage]], in the order of the joint vector
  int n_appendages = 0;
  std::array<AppendageConfig, kMaxAppendages> appendage{};

  // [object]; grasp point i belongs to the i-th manipulator (object frame)
  double object_mass_kg = 0.0;
  double object_inertia_kgm2 = 0.0;
  double object_initial_angle_rad = 0.0;
  std::array<std::array<double, 2>, kMaxManipulators> grasp_point_m{};
  // [object.momentum_source], Eq. (7)-(14)
  double source_mass_kg = 0.0;
  std::array<double, 2> source_offset_m{};  // r_s, object frame
  double source_angular_momentum_Nms = 0.0;  // L_s about z

  // [trajectory]: x(t) = start + travel * (1 - exp(-rate t)) per axis
  std::array<double, 2> object_start_m{};
  std::array<double, 2> object_travel_m{};
  double object_rate_per_s = 0.0;
  std::array<double, 2> base_start_m{};
  std::array<double, 2> base_travel_m{};
  double base_rate_per_s = 0.0;
  double base_angle_rad = 0.0;
  double antenna_angle_offset_rad = 0.0;  // desired minus initial absolute angle of each antenna

  // [controller]
  Law law = Law::kMic;
  double rate_Hz = 1000.0;
  double desired_mass_kg = 1.0;    // M_des on every axis (Eq. 22)
  double stiffness_N_per_m = 0.0;  // Kp on every axis
  double damping_Ns_per_m = 0.0;   // Kd on every axis
  ContactEstimator contact_estimator = ContactEstimator::kFdVelocity;
  // Low-pass on the Eq. (28) estimate before it enters Eq. (17) and (23)
  // (departure from the paper, see README): corner frequency (Hz, <= 0: off)
  // and order (1, or 2 = two first-order sections in cascade).
  double contact_filter_cutoff_Hz = 0.0;
  int contact_filter_order = 1;
  // Weight of the base block of U_fc (Eq. 22a, 23): 1 = the paper, 0 = the
  // base block does not yield to F_c (departure, see README).
  double contact_force_base_gain = 1.0;
  // Authority governor (beyond the paper, see README): bound the object's
  // demanded contact force by what the base can hold, share * torque limit /
  // measured lever (and share * thrust limit). false = the paper's law.
  bool authority_governor = false;
  double governor_torque_share = 0.5;
  // OIC's internal (squeeze) force: each end-effector pushes toward the grasp points' centroid
  // with this force, projected on the null space of G (no net wrench); law = oic only.
  double internal_force_N = 0.0;
  std::array<double, kMaxManipulators> grasp_weights{};  // W of Eq. (18)
  int hold_after_missed_cycles = 1;
  int safe_after_missed_cycles = 10;
  double safe_joint_damping_Nms_per_rad = 0.0;

  // [supervisor] loss of control (beyond the paper, firmware/core/README.md "Supervisor"): in
  // run, any bound exceeded for violation_cycles consecutive cycles -> safe (kLossOfControl);
  // max_holds entries into hold within hold_window_s -> safe (kHoldsTooFrequent). A bound of
  // 0 is off; enabled = false switches the whole supervisor off (the paper's law alone).
  bool supervisor_enabled = false;
  double supervisor_object_error_max_m = 0.0;         // |e_x|, |e_y| of the object
  double supervisor_task_position_error_max_m = 0.0;  // |X~_i|, the position components
  double supervisor_task_angle_error_max_rad = 0.0;   // |X~_i|, psi0 and the antenna angles
  double supervisor_base_rate_max_rad_per_s = 0.0;    // |psi0 dot|
  int supervisor_violation_cycles = 1;
  double supervisor_hold_window_s = 0.0;
  int supervisor_max_holds = 0;                       // <= kMaxSupervisorHolds; 0 = off
};

/// Capacity of the supervisor's hold-time ring (no heap): the largest supervisor.max_holds.
inline constexpr int kMaxSupervisorHolds = 256;

}  // namespace mic

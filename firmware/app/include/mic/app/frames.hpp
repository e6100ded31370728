// Frame <-> core conversions of the controller application (mic.dbc layout,
// cantools codec). No heap, no exceptions, no clock.
//
//   SENSOR_NAV  -> Measurements: base pose + rate, object pose + rate
//   SENSOR_ARMS -> Measurements: joint angles + rates (q order th11, th12,
//                  th21, th22, th31), EE1/EE2 force on the object (fx, fy, nz)
//   Output      -> CMD_ACTUATORS: body-frame thrust, base torque, 5 joint torques,
//                  saturated into the DBC ranges (mic::bus::saturate)
//   SYNC, HB_CONTROLLER builders.
#pragma once

#include <cstdint>

#include "mic/app/modes.hpp"
#include "mic/bus/codec.hpp"
#include "mic/controller.hpp"

namespace mic::app {

namespace db = mic::can::db;

/// The bus carries exactly this robot: 5 joints (2 + 2 + 1) and 2 end-effectors.
inline constexpr int kBusJoints = 5;
inline constexpr int kBusManipulators = 2;

/// Start-up: lowers the controller's actuator limits to what CMD_ACTUATORS can
/// carry (the DBC's signal ranges), so that a value the bus encoding would clip
/// is clipped by the controller instead, inside its saturation accounting
/// (saturation bits, and the governor's view of its authority). A limit below
/// the range is kept. Joints in q order map to TauTh11..TauTh31.
inline void limit_to_bus(ControllerConfig& cfg) noexcept {
  namespace ca = db::cmd_actuators;
  const auto lim = [](double& v, db::SignalRange r) {
    const double m = r.max < -r.min ? r.max : -r.min;
    if (v > m) v = m;
  };
  lim(cfg.thrust_limit_N[0], ca::kBaseFx_N);
  lim(cfg.thrust_limit_N[1], ca::kBaseFy_N);
  lim(cfg.base_torque_limit_Nm, ca::kBaseTau_Nm);
  const db::SignalRange joints[kBusJoints] = {ca::kTauTh11_Nm, ca::kTauTh12_Nm, ca::kTauTh21_Nm, ca::kTauTh22_Nm,
                                              ca::kTauTh31_Nm};
  int j = 0;
  for (int ia = 0; ia < cfg.n_appendages; ++ia) {
    auto& a = cfg.appendage[static_cast<std::size_t>(ia)];
    for (int k = 0; k < a.n_joints && j < kBusJoints; ++k, ++j)
      lim(a.joint_torque_limit_Nm[static_cast<std::size_t>(k)], joints[j]);
  }
}

/// Start-up check that a configured controller fits the DBC layout; nullptr
/// when it does, else a message.
template <class S>
const char* check_fits_bus(const Controller<S>& ctl) {
  if (ctl.model().nq - 3 != kBusJoints) return "scenario: the bus (mic.dbc) carries 5 joints, the scenario has another count";
  if (ctl.model().n_manip != kBusManipulators)
    return "scenario: the bus (mic.dbc) carries 2 end-effector force sensors, the scenario has another count";
  return nullptr;
}

/// SENSOR_NAV (already unpacked) into the navigation part of `m`; marks its
/// groups valid and fresh (the caller only calls this for this cycle's frame).
template <class S>
void apply_nav(const mic_sensor_nav_t& f, Measurements<S>& m) noexcept {
  const auto c = [](double v) { return static_cast<S>(v); };
  m.base_pose = {c(mic_sensor_nav_base_x_m_decode(f.base_x_m)), c(mic_sensor_nav_base_y_m_decode(f.base_y_m)),
                 c(mic_sensor_nav_base_psi_rad_decode(f.base_psi_rad))};
  m.base_rate = {c(mic_sensor_nav_base_vx_m_per_s_decode(f.base_vx_m_per_s)),
                 c(mic_sensor_nav_base_vy_m_per_s_decode(f.base_vy_m_per_s)),
                 c(mic_sensor_nav_base_omega_rad_per_s_decode(f.base_omega_rad_per_s))};
  m.object_pose = {c(mic_sensor_nav_obj_x_m_decode(f.obj_x_m)), c(mic_sensor_nav_obj_y_m_decode(f.obj_y_m)),
                   c(mic_sensor_nav_obj_theta_rad_decode(f.obj_theta_rad))};
  m.object_rate = {c(mic_sensor_nav_obj_vx_m_per_s_decode(f.obj_vx_m_per_s)),
                   c(mic_sensor_nav_obj_vy_m_per_s_decode(f.obj_vy_m_per_s)),
                   c(mic_sensor_nav_obj_omega_rad_per_s_decode(f.obj_omega_rad_per_s))};
  m.base_pose_status = m.base_rate_status = m.object_pose_status = m.object_rate_status = SensorStatus{true, true};
}

/// SENSOR_ARMS into the joint and force part of `m` (valid and fresh).
template <class S>
void apply_arms(const mic_sensor_arms_t& f, Measurements<S>& m) noexcept {
  const auto c = [](double v) { return static_cast<S>(v); };
  m.joint_angle[0] = c(mic_sensor_arms_th11_rad_decode(f.th11_rad));
  m.joint_angle[1] = c(mic_sensor_arms_th12_rad_decode(f.th12_rad));
  m.joint_angle[2] = c(mic_sensor_arms_th21_rad_decode(f.th21_rad));
  m.joint_angle[3] = c(mic_sensor_arms_th22_rad_decode(f.th22_rad));
  m.joint_angle[4] = c(mic_sensor_arms_th31_rad_decode(f.th31_rad));
  m.joint_rate[0] = c(mic_sensor_arms_d_th11_rad_per_s_decode(f.d_th11_rad_per_s));
  m.joint_rate[1] = c(mic_sensor_arms_d_th12_rad_per_s_decode(f.d_th12_rad_per_s));
  m.joint_rate[2] = c(mic_sensor_arms_d_th21_rad_per_s_decode(f.d_th21_rad_per_s));
  m.joint_rate[3] = c(mic_sensor_arms_d_th22_rad_per_s_decode(f.d_th22_rad_per_s));
  m.joint_rate[4] = c(mic_sensor_arms_d_th31_rad_per_s_decode(f.d_th31_rad_per_s));
  m.ee_force[0] = {c(mic_sensor_arms_ee1_fx_n_decode(f.ee1_fx_n)), c(mic_sensor_arms_ee1_fy_n_decode(f.ee1_fy_n)),
                   c(mic_sensor_arms_ee1_nz_nm_decode(f.ee1_nz_nm))};
  m.ee_force[1] = {c(mic_sensor_arms_ee2_fx_n_decode(f.ee2_fx_n)), c(mic_sensor_arms_ee2_fy_n_decode(f.ee2_fy_n)),
                   c(mic_sensor_arms_ee2_nz_nm_decode(f.ee2_nz_nm))};
  m.joint_status = SensorStatus{true, true};
  m.ee_force_status[0] = m.ee_force_status[1] = SensorStatus{true, true};
}

/// Marks every group not valid (start of a cycle: nothing of this SYNC yet).
/// The values stay (the core does not read them without a valid status).
template <class S>
void invalidate(Measurements<S>& m) noexcept {
  m.base_pose_status = m.base_rate_status = m.object_pose_status = m.object_rate_status = SensorStatus{};
  m.joint_status = SensorStatus{};
  for (auto& s : m.ee_force_status) s = SensorStatus{};
}

/// CMD_ACTUATORS for cycle `cycle` from the core's (already limited) output,
/// clamped into the DBC ranges. Returns true when a DBC range clipped a value.
template <class S>
bool make_command(const Output<S>& out, std::uint32_t cycle, mic_cmd_actuators_t& cmd) noexcept {
  namespace ca = db::cmd_actuators;
  bool sat = false;
  const auto v = [&](S x, db::SignalRange r) { return mic::bus::saturate(static_cast<double>(x), r, sat); };
  cmd = mic_cmd_actuators_t{};
  cmd.cycle = cycle;
  cmd.base_fx_n = mic_cmd_actuators_base_fx_n_encode(v(out.base_force_body_N[0], ca::kBaseFx_N));
  cmd.base_fy_n = mic_cmd_actuators_base_fy_n_encode(v(out.base_force_body_N[1], ca::kBaseFy_N));
  cmd.base_tau_nm = mic_cmd_actuators_base_tau_nm_encode(v(out.base_torque_Nm, ca::kBaseTau_Nm));
  cmd.tau_th11_nm = mic_cmd_actuators_tau_th11_nm_encode(v(out.joint_torque_Nm[0], ca::kTauTh11_Nm));
  cmd.tau_th12_nm = mic_cmd_actuators_tau_th12_nm_encode(v(out.joint_torque_Nm[1], ca::kTauTh12_Nm));
  cmd.tau_th21_nm = mic_cmd_actuators_tau_th21_nm_encode(v(out.joint_torque_Nm[2], ca::kTauTh21_Nm));
  cmd.tau_th22_nm = mic_cmd_actuators_tau_th22_nm_encode(v(out.joint_torque_Nm[3], ca::kTauTh22_Nm));
  cmd.tau_th31_nm = mic_cmd_actuators_tau_th31_nm_encode(v(out.joint_torque_Nm[4], ca::kTauTh31_Nm));
  return sat;
}

/// SYNC of cycle `cycle` (wire width 32 bits: k mod 2^32).
inline mic_sync_t make_sync(std::uint32_t cycle, NodeState mode, bool lockstep, double period_s) noexcept {
  mic_sync_t s{};
  s.cycle = cycle;
  s.mode = static_cast<std::uint8_t>(mode);
  s.lockstep = lockstep ? 1u : 0u;
  s.period_s = mic_sync_period_s_encode(period_s);
  return s;
}

/// Fault bits of HB_CONTROLLER, bit i = DBC start bit 32 + i (also node_health_t.fault_bits).
enum FaultBit : std::uint32_t {
  kFaultSensorMissing = 1u << 0,
  kFaultSensorStale = 1u << 1,
  kFaultE2eError = 1u << 2,
  kFaultOverrun = 1u << 3,
  kFaultCommandLimited = 1u << 4,
  kFaultBusError = 1u << 5,
  kFaultConfigError = 1u << 6,
  kFaultTelemetryDropped = 1u << 7,
};

inline mic_hb_controller_t make_heartbeat(NodeState state, std::uint32_t faults, std::uint64_t e2e_rejects) noexcept {
  mic_hb_controller_t h{};
  h.state = static_cast<std::uint8_t>(state);
  h.sensor_missing = (faults & kFaultSensorMissing) ? 1u : 0u;
  h.sensor_stale = (faults & kFaultSensorStale) ? 1u : 0u;
  h.e2e_error = (faults & kFaultE2eError) ? 1u : 0u;
  h.overrun = (faults & kFaultOverrun) ? 1u : 0u;
  h.command_limited = (faults & kFaultCommandLimited) ? 1u : 0u;
  h.bus_error = (faults & kFaultBusError) ? 1u : 0u;
  h.config_error = (faults & kFaultConfigError) ? 1u : 0u;
  h.telemetry_dropped = (faults & kFaultTelemetryDropped) ? 1u : 0u;
  h.e2e_rejects = static_cast<std::uint16_t>(e2e_rejects > 65535u ? 65535u : e2e_rejects);
  return h;
}

}  // namespace mic::app

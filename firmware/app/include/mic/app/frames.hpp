// Frame <-> core conversions of the controller application: written against the
// DBC's MicField attributes (the generator's MIC_CAN_FIELDS_<MSG> X-macros and
// field_count), not against its signal names, so that a DBC that carries another
// layout changes this code by regeneration. No heap, no exceptions, no clock.
//
//   SENSOR_NAV  -> Measurements: base_pose, base_rate, object_pose, object_rate
//   SENSOR_ARMS -> Measurements: joint_angle, joint_rate (q order), ee_force
//                  (3 per end-effector: fx, fy, nz on the object)
//   Output      -> CMD_ACTUATORS: base_force_body, base_torque, joint_torque,
//                  saturated into the DBC ranges (mic::bus::saturate)
//   SYNC, HB_CONTROLLER (fault_bit i = FaultBit with value 1 << i) builders.
//
// Where each MicField group lives in the core's types is the one table below
// (MIC_APP_MEAS_<group>, MIC_APP_OUT_<group>, MIC_APP_LIMIT_<group>); a group the
// DBC names and the table does not is a compile error.
#pragma once

#include <cstdint>
#include <cstdio>

#include "mic/app/modes.hpp"
#include "mic/bus/codec.hpp"
#include "mic/controller.hpp"

namespace mic::app {

namespace db = mic::can::db;

/// What the bus carries, counted from the DBC: joints in q order, end-effector force sensors.
inline constexpr int kBusJoints = db::field_count::joint_angle;
inline constexpr int kBusManipulators = db::field_count::ee_force / 3;
static_assert(db::field_count::joint_rate == kBusJoints, "mic.dbc: SENSOR_ARMS has not one joint_rate per joint_angle");
static_assert(db::field_count::joint_torque == kBusJoints, "mic.dbc: CMD_ACTUATORS has not one joint_torque per joint");
static_assert(db::field_count::ee_force % 3 == 0, "mic.dbc: ee_force comes in threes (fx, fy, nz per end-effector)");
static_assert(db::field_count::base_pose == 3 && db::field_count::base_rate == 3 && db::field_count::object_pose == 3 &&
                  db::field_count::object_rate == 3,
              "mic.dbc: the planar base and object poses and rates have 3 components");
static_assert(db::field_count::base_force_body == 2 && db::field_count::base_torque == 1,
              "mic.dbc: the planar base takes 2 body-frame forces and 1 torque");
static_assert(kBusJoints <= kMaxJoints && kBusManipulators <= kMaxManipulators,
              "mic.dbc carries more joints or end-effectors than the core's fixed sizes (kMaxJoints, kMaxManipulators)");

// MicField group -> place in Measurements<S> (m) / Output<S> (o) / ControllerConfig (c, j = joint limits in q order).
#define MIC_APP_MEAS_base_pose(m, i) (m).base_pose[i]
#define MIC_APP_MEAS_base_rate(m, i) (m).base_rate[i]
#define MIC_APP_MEAS_object_pose(m, i) (m).object_pose[i]
#define MIC_APP_MEAS_object_rate(m, i) (m).object_rate[i]
#define MIC_APP_MEAS_joint_angle(m, i) (m).joint_angle[i]
#define MIC_APP_MEAS_joint_rate(m, i) (m).joint_rate[i]
#define MIC_APP_MEAS_ee_force(m, i) (m).ee_force[(i) / 3][(i) % 3]
#define MIC_APP_OUT_base_force_body(o, i) (o).base_force_body_N[i]
#define MIC_APP_OUT_base_torque(o, i) (o).base_torque_Nm
#define MIC_APP_OUT_joint_torque(o, i) (o).joint_torque_Nm[i]
#define MIC_APP_LIMIT_base_force_body(c, j, i) (c).thrust_limit_N[i]
#define MIC_APP_LIMIT_base_torque(c, j, i) (c).base_torque_limit_Nm
#define MIC_APP_LIMIT_joint_torque(c, j, i) (*(j)[i])
// MicField group -> the validity it sets when its frame arrives.
#define MIC_APP_STATUS_base_pose(m) (m).base_pose_status = SensorStatus{true, true};
#define MIC_APP_STATUS_base_rate(m) (m).base_rate_status = SensorStatus{true, true};
#define MIC_APP_STATUS_object_pose(m) (m).object_pose_status = SensorStatus{true, true};
#define MIC_APP_STATUS_object_rate(m) (m).object_rate_status = SensorStatus{true, true};
#define MIC_APP_STATUS_joint_angle(m) (m).joint_status = SensorStatus{true, true};
#define MIC_APP_STATUS_joint_rate(m) (m).joint_status = SensorStatus{true, true};
#define MIC_APP_STATUS_ee_force(m) \
  for (int e = 0; e < kBusManipulators; ++e) (m).ee_force_status[static_cast<std::size_t>(e)] = SensorStatus{true, true};

/// Start-up: lowers the controller's actuator limits to what CMD_ACTUATORS can
/// carry (the DBC's signal ranges), so that a value the bus encoding would clip
/// is clipped by the controller instead, inside its saturation accounting
/// (saturation bits, and the governor's view of its authority). A limit below
/// the range is kept. Joints are in q order (appendage by appendage).
inline void limit_to_bus(ControllerConfig& cfg) noexcept {
  double* joint[kBusJoints] = {};
  int n = 0;
  for (int ia = 0; ia < cfg.n_appendages; ++ia) {
    auto& a = cfg.appendage[static_cast<std::size_t>(ia)];
    for (int k = 0; k < a.n_joints && n < kBusJoints; ++k, ++n)
      joint[n] = &a.joint_torque_limit_Nm[static_cast<std::size_t>(k)];
  }
  double spare = 0.0;  // a joint the scenario lacks (check_fits_bus refuses that scenario)
  for (auto& p : joint)
    if (p == nullptr) p = &spare;
  const auto lim = [](double& v, db::SignalRange r) {
    const double m = r.max < -r.min ? r.max : -r.min;
    if (v > m) v = m;
  };
#define MIC_APP_LIMIT(ns, field, Name, group, index) lim(MIC_APP_LIMIT_##group(cfg, joint, index), db::ns::k##Name);
  MIC_CAN_FIELDS_CMD_ACTUATORS(MIC_APP_LIMIT)
#undef MIC_APP_LIMIT
}

/// Start-up check that a configured controller fits the DBC layout; nullptr
/// when it does, else a message (in a static buffer) with both counts.
template <class S>
const char* check_fits_bus(const Controller<S>& ctl) {
  static char msg[192];
  const int nj = ctl.model().nq - 3;
  const int ne = ctl.model().n_manip;
  if (nj == kBusJoints && ne == kBusManipulators) return nullptr;
  std::snprintf(msg, sizeof msg,
                "scenario: the bus (mic.dbc) carries %d joints and %d end-effector force sensors, "
                "the scenario has %d joints and %d end-effectors",
                kBusJoints, kBusManipulators, nj, ne);
  return msg;
}

/// SENSOR_NAV (already unpacked) into the navigation part of `m`; marks its
/// groups valid and fresh (the caller only calls this for this cycle's frame).
template <class S>
void apply_nav(const mic_sensor_nav_t& f, Measurements<S>& m) noexcept {
#define MIC_APP_DECODE(ns, field, Name, group, index) \
  MIC_APP_MEAS_##group(m, index) = static_cast<S>(mic_##ns##_##field##_decode(f.field));
  MIC_CAN_FIELDS_SENSOR_NAV(MIC_APP_DECODE)
#define MIC_APP_MARK(group) MIC_APP_STATUS_##group(m)
  MIC_CAN_FIELD_GROUPS_SENSOR_NAV(MIC_APP_MARK)
}

/// SENSOR_ARMS into the joint and force part of `m` (valid and fresh).
template <class S>
void apply_arms(const mic_sensor_arms_t& f, Measurements<S>& m) noexcept {
  MIC_CAN_FIELDS_SENSOR_ARMS(MIC_APP_DECODE)
  MIC_CAN_FIELD_GROUPS_SENSOR_ARMS(MIC_APP_MARK)
}
#undef MIC_APP_DECODE
#undef MIC_APP_MARK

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
  bool sat = false;
  cmd = mic_cmd_actuators_t{};
  cmd.cycle = cycle;
#define MIC_APP_ENCODE(ns, field, Name, group, index)                                                         \
  cmd.field = mic_##ns##_##field##_encode(                                                                    \
      mic::bus::saturate(static_cast<double>(MIC_APP_OUT_##group(out, index)), db::ns::k##Name, sat));
  MIC_CAN_FIELDS_CMD_ACTUATORS(MIC_APP_ENCODE)
#undef MIC_APP_ENCODE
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

/// Fault bits of HB_CONTROLLER: kFault<Signal> = 1 << its MicField fault_bit index
/// (also node_health_t.fault_bits).
enum FaultBit : std::uint32_t {
#define MIC_APP_FAULT(ns, field, Name, group, index) kFault##Name = 1u << (index),
  MIC_CAN_FIELDS_HB_CONTROLLER(MIC_APP_FAULT)
#undef MIC_APP_FAULT
};

inline mic_hb_controller_t make_heartbeat(NodeState state, std::uint32_t faults, std::uint64_t e2e_rejects) noexcept {
  mic_hb_controller_t h{};
  h.state = static_cast<std::uint8_t>(state);
#define MIC_APP_FAULT(ns, field, Name, group, index) h.field = static_cast<std::uint8_t>((faults >> (index)) & 1u);
  MIC_CAN_FIELDS_HB_CONTROLLER(MIC_APP_FAULT)
#undef MIC_APP_FAULT
  h.e2e_rejects = static_cast<std::uint16_t>(e2e_rejects > 65535u ? 65535u : e2e_rejects);
  return h;
}

}  // namespace mic::app

// The robot-sized arrays of the telemetry types: lcm_types/ gives them as LCM variable-length
// arrays with their counts (n_task, n_joints, n_ee, n_q), which liblcm's C++ types hold in
// std::vector. Start-up only: these size every array together with its count, once, for the
// robot; a cycle then writes elements, and copying a record into a queue slot sized the same way
// (SpscQueue::fill) reuses the slot's storage: no heap after start-up (tests: Cycle.
// NoHeapAllocationInsideRun, SpscQueue.PushPopDoNotAllocate).
#pragma once

#include <vector>

#include "mic_lcm/controller_status_t.hpp"
#include "mic_lcm/plant_truth_t.hpp"

namespace mic::telemetry {

inline std::vector<std::vector<double>> ee_rows(int n_ee) {
  return std::vector<std::vector<double>>(static_cast<std::size_t>(n_ee), std::vector<double>(2, 0.0));
}

/// controller_status_t for a robot of n_task task coordinates, n_joints joints, n_ee end-effectors.
inline void size_status(mic_lcm::controller_status_t& s, int n_task, int n_joints, int n_ee) {
  s.n_task = static_cast<std::int8_t>(n_task);
  s.task_error.assign(static_cast<std::size_t>(n_task), 0.0);
  s.task_error_rate.assign(static_cast<std::size_t>(n_task), 0.0);
  s.n_joints = static_cast<std::int8_t>(n_joints);
  s.joint_torque_cmd_Nm.assign(static_cast<std::size_t>(n_joints), 0.0);
  s.n_ee = static_cast<std::int8_t>(n_ee);
  s.ee_force_measured_N = ee_rows(n_ee);
  s.ee_force_required_N = ee_rows(n_ee);
}

/// plant_truth_t for a robot of n_q generalized coordinates, n_joints joints, n_ee end-effectors.
inline void size_truth(mic_lcm::plant_truth_t& t, int n_q, int n_joints, int n_ee) {
  t.n_q = static_cast<std::int8_t>(n_q);
  t.q.assign(static_cast<std::size_t>(n_q), 0.0);
  t.qdot.assign(static_cast<std::size_t>(n_q), 0.0);
  t.n_joints = static_cast<std::int8_t>(n_joints);
  t.joint_torque_applied_Nm.assign(static_cast<std::size_t>(n_joints), 0.0);
  t.n_ee = static_cast<std::int8_t>(n_ee);
  t.ee_force_true_N = ee_rows(n_ee);
}

}  // namespace mic::telemetry

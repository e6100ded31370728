// File formats of the replay harness (little-endian, the same on x86-64 and
// Cortex-M; every value a 4-byte integer or an IEEE double).
//
// Measurements ("MICM", one record per control cycle, all groups valid and fresh):
//   header  u32 magic 'MICM', u32 version 1, u32 n_cycles, u32 nq, u32 n_manip, u32 0
//   record  f64 t_s, f64 period_s, base_pose[3], base_rate[3], joint_angle[nq-3],
//           joint_rate[nq-3], object_pose[3], object_rate[3], ee_force[n_manip][3]
// Commands ("MICC", what the controller wrote in each cycle):
//   header  u32 magic 'MICC', u32 version 1, u32 n_cycles, u32 n_joints, u32 scalar (0 double,
//           1 float, 2 fixed Q31.32), u32 0
//   record  u32 mode, u32 saturated bits, u32 step ticks (target: SysTick ticks of the step, 0 on
//           the host), u32 fixed-point saturations of the step (0 unless fixed),
//           f64 base_force_body_N[2], base_torque_Nm, joint_torque_Nm[n_joints],
//           contact_force_est[3]
#pragma once

#include <cstdint>

namespace mic::replay {

inline constexpr std::uint32_t kMeasMagic = 0x4D43494Du;  // "MICM"
inline constexpr std::uint32_t kCmdMagic = 0x4343494Du;   // "MICC"
inline constexpr std::uint32_t kVersion = 1;

struct Header {
  std::uint32_t magic, version, n_cycles, a, b, c;
};

inline constexpr int meas_doubles(int nq, int n_manip) { return 2 + 6 + 2 * (nq - 3) + 6 + 3 * n_manip; }
inline constexpr int cmd_doubles(int n_joints) { return 3 + n_joints + 3; }

}  // namespace mic::replay

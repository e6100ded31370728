// The replay harness, one source for the host and the Cortex-M target: reads
// recorded measurements, steps Controller<S> once per record and writes every
// cycle's commands (formats: replay_format.hpp). The platform supplies the
// file access, the step counter and the console (Platform below).
#pragma once

#include <cstddef>
#include <cstdint>

#include "mic/controller.hpp"
#include "mic/fixed.hpp"
#include "replay_format.hpp"

namespace mic::replay {

template <class S>
struct ScalarTag;
template <>
struct ScalarTag<double> {
  static constexpr std::uint32_t id = 0;
};
template <>
struct ScalarTag<float> {
  static constexpr std::uint32_t id = 1;
};

template <>
struct ScalarTag<Fixed> {
  static constexpr std::uint32_t id = 2;
};

/// Saturations counted by the scalar so far (only the fixed-point type counts).
template <class S>
inline std::uint32_t saturations() {
  return 0;
}
template <>
inline std::uint32_t saturations<Fixed>() {
  return fixed_saturations();
}

/// Platform: bool read(void*, size), bool write(const void*, size),
/// std::uint32_t ticks() (monotonic step counter), void log(const char*).
template <class S, class Platform>
int run_replay(const ControllerConfig& cfg, Controller<S>& ctl, Platform& io) {
  if (const char* err = ctl.configure(cfg)) {
    io.log("replay: configure failed: ");
    io.log(err);
    io.log("\n");
    return 1;
  }
  Header h{};
  if (!io.read(&h, sizeof h) || h.magic != kMeasMagic || h.version != kVersion) {
    io.log("replay: measurements: not a MICM version 1 file\n");
    return 1;
  }
  const int nq = static_cast<int>(h.a);
  const int n_manip = static_cast<int>(h.b);
  if (nq != ctl.model().nq || n_manip != ctl.model().n_manip) {
    io.log("replay: measurements: nq / n_manip differ from the scenario's robot\n");
    return 1;
  }
  const int nj = nq - 3;
  const Header out_h{kCmdMagic, kVersion, h.n_cycles, static_cast<std::uint32_t>(nj), ScalarTag<S>::id, 0};
  if (!io.write(&out_h, sizeof out_h)) return 1;
  double rec[meas_doubles(kMaxDof, kMaxManipulators)];
  double cmd[cmd_doubles(kMaxJoints)];
  const std::size_t rec_bytes = sizeof(double) * static_cast<std::size_t>(meas_doubles(nq, n_manip));
  const std::size_t cmd_bytes = sizeof(double) * static_cast<std::size_t>(cmd_doubles(nj));
  Measurements<S> m;
  Output<S> out;
  const SensorStatus ok{true, true};
  m.base_pose_status = m.base_rate_status = m.joint_status = ok;
  m.object_pose_status = m.object_rate_status = ok;
  for (auto& st : m.ee_force_status) st = ok;
  for (std::uint32_t k = 0; k < h.n_cycles; ++k) {
    if (!io.read(rec, rec_bytes)) {
      io.log("replay: measurements: file ends before the last record\n");
      return 1;
    }
    const double* p = rec;
    const double t = *p++;
    const double period = *p++;
    for (std::size_t i = 0; i < 3; ++i) m.base_pose[i] = static_cast<S>(*p++);
    for (std::size_t i = 0; i < 3; ++i) m.base_rate[i] = static_cast<S>(*p++);
    for (std::size_t j = 0; j < static_cast<std::size_t>(nj); ++j) m.joint_angle[j] = static_cast<S>(*p++);
    for (std::size_t j = 0; j < static_cast<std::size_t>(nj); ++j) m.joint_rate[j] = static_cast<S>(*p++);
    for (std::size_t i = 0; i < 3; ++i) m.object_pose[i] = static_cast<S>(*p++);
    for (std::size_t i = 0; i < 3; ++i) m.object_rate[i] = static_cast<S>(*p++);
    for (std::size_t e = 0; e < static_cast<std::size_t>(n_manip); ++e)
      for (std::size_t i = 0; i < 3; ++i) m.ee_force[e][i] = static_cast<S>(*p++);
    const std::uint32_t sat0 = saturations<S>();
    const std::uint32_t t0 = io.ticks();
    ctl.step(m, t, period, out);
    const std::uint32_t t1 = io.ticks();
    const std::uint32_t info[4] = {static_cast<std::uint32_t>(out.mode), out.saturated, io.elapsed(t0, t1),
                                   saturations<S>() - sat0};
    double* c = cmd;
    *c++ = static_cast<double>(out.base_force_body_N[0]);
    *c++ = static_cast<double>(out.base_force_body_N[1]);
    *c++ = static_cast<double>(out.base_torque_Nm);
    for (std::size_t j = 0; j < static_cast<std::size_t>(nj); ++j) *c++ = static_cast<double>(out.joint_torque_Nm[j]);
    for (std::size_t i = 0; i < 3; ++i) *c++ = static_cast<double>(out.contact_force_est[i]);
    if (!io.write(info, sizeof info) || !io.write(cmd, cmd_bytes)) {
      io.log("replay: commands: write failed\n");
      return 1;
    }
  }
  return 0;
}

}  // namespace mic::replay

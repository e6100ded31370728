// Fuzz target: the frame -> Measurements mapping (mic/app/frames.hpp) inside
// the controller's cycle (mic/app/cycle.hpp), fed by a bus that answers every
// SYNC with frames taken from the fuzz input, for up to 16 cycles of a
// controller configured from scenarios/base.toml.
//
// Input: records [op][payload]. op bits 0-1 pick the frame (SENSOR_NAV,
// SENSOR_ARMS, HB_PLANT, or an ID taken from the payload's first byte);
// bit 2 writes the current cycle into the Cycle signal; bit 3 protects the
// frame with a valid E2E CRC and alive counter (so the mapping is reached);
// bit 4 ends the cycle's answer after this frame. The payload fills the DBC
// length (the rest of the input if shorter).
//
// Properties checked (abort = finding), whatever the bus carries:
//  - the cycle never reads or writes out of bounds, no UB (ASan, UBSan);
//  - every command is finite and within the scenario's actuator limits
//    (thrust per body axis, base torque, each joint's torque limit);
//  - the CMD_ACTUATORS frame on the wire carries this cycle's Cycle (its SYNC's: k, unless a plant
//    heartbeat made the controller rejoin a later cycle sequence) and
//    decodes to the same (limited) commands within one DBC quantum;
//  - the telemetry record's measured object pose, errors and commands are finite.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "mic/app/cycle.hpp"
#include "mic/scenario.hpp"

#ifndef MIC_SCENARIO_DIR
#define MIC_SCENARIO_DIR "scenarios"
#endif

namespace {
namespace db = mic::can::db;
using mic::bus::Frame;

mic::ControllerConfig g_cfg;
std::unique_ptr<mic::Controller<double>> g_proto;

class FuzzBus final : public mic::bus::Driver {
 public:
  FuzzBus(const std::uint8_t* d, std::size_t n) : d_(d), n_(n) {}

  mic::bus::Status send(const Frame& f) noexcept override {
    if (f.id == db::sync::kId) {
      mic_sync_t s{};
      mic_sync_unpack(&s, f.data.data(), f.len);
      last_sync_cycle = s.cycle;
      answer(s.cycle);
    } else if (f.id == db::cmd_actuators::kId) {
      last_cmd = f;
      ++cmds;
    }
    return mic::bus::Status::kOk;
  }
  mic::bus::Status receive(Frame& out, std::int64_t) noexcept override {
    if (head_ == tail_) return mic::bus::Status::kTimeout;
    out = q_[head_++ % kQ];
    out.rx_time_ns = 0;
    return mic::bus::Status::kOk;
  }
  const mic::bus::DriverStats& stats() const noexcept override { return stats_; }
  const char* name() const noexcept override { return "fuzz"; }
  int rx_fd() const noexcept override { return -1; }
  bool exhausted() const noexcept { return i_ >= n_; }

  Frame last_cmd;
  std::uint32_t last_sync_cycle = 0;
  unsigned cmds = 0;

 private:
  static constexpr std::size_t kQ = 32;
  void answer(std::uint32_t cycle) noexcept {
    for (int k = 0; k < 8 && i_ < n_; ++k) {
      const std::uint8_t op = d_[i_++];
      Frame f;
      const unsigned kind = op & 3u;
      std::uint32_t id = kind == 0 ? db::sensor_nav::kId : kind == 1 ? db::sensor_arms::kId : db::hb_plant::kId;
      if (kind == 3) id = i_ < n_ ? static_cast<std::uint32_t>(d_[i_] << 3) & 0x7ffu : 0u;
      const int mi = db::message_index(id);
      f.id = id;
      f.len = mi >= 0 ? db::kMessages[static_cast<std::size_t>(mi)].length : 8;
      f.flags = mic::bus::kFlagFd | mic::bus::kFlagBrs;
      const std::size_t take = f.len <= n_ - i_ ? f.len : n_ - i_;
      std::memcpy(f.data.data(), d_ + i_, take);
      i_ += take;
      if ((op & 4u) != 0 && mi >= 0 && f.len >= 8) {
        for (int b = 0; b < 4; ++b) f.data[static_cast<std::size_t>(4 + b)] = static_cast<std::uint8_t>(cycle >> (8 * b));
      }
      if ((op & 8u) != 0 && mi >= 0) (void)tx_.protect(f);
      if (tail_ - head_ < kQ) q_[tail_++ % kQ] = f;
      if ((op & 16u) != 0) break;
    }
  }
  const std::uint8_t* d_;
  std::size_t n_, i_ = 0;
  mic::bus::E2EProtector tx_;
  Frame q_[kQ];
  std::size_t head_ = 0, tail_ = 0;
  mic::bus::DriverStats stats_{};
};

std::int64_t fake_clock() noexcept {  // every deadline has passed: the drain takes what is queued
  static std::int64_t t = 0;
  return t += 1000;
}

void require(bool ok) {
  if (!ok) std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const mic::ScenarioResult sc = mic::load_scenario(std::string(MIC_SCENARIO_DIR) + "/base.toml");
  if (!sc.ok) {  // a set-up failure, not a finding: say which (a binary older than the scenario's schema)
    std::fprintf(stderr, "fuzz_frames: cannot load the scenario: %s\n", sc.error.c_str());
    std::abort();
  }
  g_cfg = sc.config;
  g_proto = std::make_unique<mic::Controller<double>>();
  if (const char* e = g_proto->configure(g_cfg)) {
    std::fprintf(stderr, "fuzz_frames: Controller::configure: %s\n", e);
    std::abort();
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (!g_proto) LLVMFuzzerInitialize(nullptr, nullptr);
  auto ctl = std::make_unique<mic::Controller<double>>(*g_proto);
  FuzzBus bus(data, size);
  mic::app::CycleConfig cc;
  cc.period_s = 1.0 / g_cfg.rate_Hz;
  cc.lockstep = false;
  mic::app::ControlCycle<double> cycle(bus, *ctl, cc, &fake_clock);
  auto rec = std::make_unique<mic::telemetry::CycleRecord>();
  mic_lcm::node_health_t health{};
  for (std::uint64_t k = 0; k < 16 && !bus.exhausted(); ++k) {
    mic::app::CycleInput in;
    in.k = k;
    in.t_s = static_cast<double>(k) * cc.period_s;
    in.dt_s = cc.period_s;
    const unsigned before = bus.cmds;
    (void)cycle.run(in, *rec, health);
    require(bus.cmds == before + 1);
    const auto& o = cycle.output();
    const auto fin = [](double v) { return std::isfinite(v); };
    require(fin(o.base_force_body_N[0]) && fin(o.base_force_body_N[1]) && fin(o.base_torque_Nm));
    require(std::fabs(o.base_force_body_N[0]) <= g_cfg.thrust_limit_N[0]);
    require(std::fabs(o.base_force_body_N[1]) <= g_cfg.thrust_limit_N[1]);
    require(std::fabs(o.base_torque_Nm) <= g_cfg.base_torque_limit_Nm);
    int j = 0;
    for (int a = 0; a < g_cfg.n_appendages; ++a) {
      const auto& ap = g_cfg.appendage[static_cast<std::size_t>(a)];
      for (int i = 0; i < ap.n_joints; ++i, ++j) {
        const double t = o.joint_torque_Nm[static_cast<std::size_t>(j)];
        require(fin(t) && std::fabs(t) <= ap.joint_torque_limit_Nm[static_cast<std::size_t>(i)]);
      }
    }
    mic_cmd_actuators_t c{};
    require(mic_cmd_actuators_unpack(&c, bus.last_cmd.data.data(), bus.last_cmd.len) == 0);
    require(c.cycle == bus.last_sync_cycle);  // the command answers this cycle's SYNC
    // the bus Cycle is k, moved on only by a rejoin (a plant heartbeat with a later LastCycle)
    require(cycle.counters().rejoins > 0 || c.cycle == static_cast<std::uint32_t>(k));
    // one DBC quantum of the command signals (their scale, from the generated codec), with rounding
    const double q = 1.01 * (mic_cmd_actuators_base_fx_n_decode(1) - mic_cmd_actuators_base_fx_n_decode(0));
    require(std::fabs(mic_cmd_actuators_base_fx_n_decode(c.base_fx_n) - o.base_force_body_N[0]) <= q);
    require(std::fabs(mic_cmd_actuators_base_fy_n_decode(c.base_fy_n) - o.base_force_body_N[1]) <= q);
    require(std::fabs(mic_cmd_actuators_base_tau_nm_decode(c.base_tau_nm) - o.base_torque_Nm) <= q);
    require(std::fabs(mic_cmd_actuators_tau_th31_nm_decode(c.tau_th31_nm) - o.joint_torque_Nm[4]) <= q);
    const auto& st = rec->status;
    for (int i = 0; i < 2; ++i) {
      require(fin(st.object_position_m[i]) && fin(st.object_error_m[i]) && fin(st.base_force_cmd_N[i]));
      require(fin(st.contact_force_est_N[i]));
    }
    require(fin(st.object_angle_rad) && fin(st.object_angle_error_rad));
  }
  return 0;
}

// mic::plant::PlantNode: the plant's side of the cycle contract (docs/cycle-contract.md) over the
// bus seam, on the plant's compiled MJCF (mic_sffr/plant/model.py) with its mic.forces plugin and the
// sensor sampler (plant/sampler). The Python reference plant (mic_sffr/plant/plant.py) runs the same
// MJCF, plugin and sampler with the same stepping rules; tests/node checks the bus payloads agree.
//
//   SYNC (accepted)    lockstep: step to (SYNCs so far - 1) * Period_s; real time: the state is
//                      ready (the command's burst ran to this SYNC's release on the grid); only
//                      a SYNC of a later release steps the remainder, to that release. Sample, send
//                      SENSOR_* (Cycle = the SYNC's, SampleTime_s = the sample's plant time: that of
//                      SYNC k - plant.sensor_delay_cycles, the measurement delay), HB_PLANT every
//                      round(100 ms / T) cycles (Cycle % N == 0), then ground truth (every SYNC)
//                      and health.
//   CMD_ACTUATORS      real time (event-driven): step the held command to the arrival time, apply
//                      the new one (ZOH: from its arrival), then step it in one burst to the
//                      scheduled time of the next SYNC: the release after the current SYNC's on
//                      the grid n T (the first SYNC's arrival at n = 0). A command
//                      arriving while the physics stands past its arrival (a second command in one
//                      period) first restores the state saved when the previous command was
//                      applied and re-steps that command to the arrival: the physics never runs
//                      ahead under a command that was not in force.
//   HB_CONTROLLER      peer state.
//   anything else      counted (the receiver's checks by kind, e2e.hpp; driver-level garbage and
//                      wrong MACs in the driver's stats); a rejected frame changes nothing.
//   deadlines          real time: the node wakes only for frames and for what is due (the
//                      plant-time watchdog, the end of the run, SyncMissing heartbeats, the 10 ms
//                      truth while no SYNC comes); at such a wake-up the physics follows the wall
//                      clock. It never wakes just to advance physics (tick() returns the deadline).
//   divergence         MuJoCo's NaN / Inf / huge qpos, qvel or qacc warning (it resets the state
//                      to qpos0): the stepping stops; the next SYNC gets no sensors but HB_PLANT
//                      (state fault, physics_error) and the run ends (diverged_at_s()).
//   watchdogs          plant time since the last command (both modes, at step boundaries); in
//                      lockstep also wall time since the last command or SYNC while no SYNC comes,
//                      undone when the next SYNC continues the cycle sequence (late, not lost).
//
// Start-up (configure) may allocate and fail with a message; on_frame()/tick() do not allocate
// and do not throw. Time is passed in (monotonic ns); the node never reads a clock.
#pragma once

#include <mujoco/mujoco.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>

#include "mic/bus/codec.hpp"
#include "mic/bus/driver.hpp"
#include "mic/can/node_state.hpp"
#include "mic_lcm/node_health_t.hpp"
#include "mic_lcm/plant_truth_t.hpp"
#include "mic_sampler.h"
#include "sized.h"  // firmware/telemetry

namespace mic::plant {

namespace db = mic::can::db;

using mic::can::NodeState;   // the DBC's value table, shared with the controller

constexpr bool streq(const char* a, const char* b) {
  int i = 0;
  while (a[i] != '\0' && a[i] == b[i]) ++i;
  return a[i] == b[i];
}

/// Signals of a sensor frame the node fills itself (the sampler fills the rest).
constexpr bool is_frame_signal(const char* n) {
  return streq(n, "Saturated") || streq(n, "Cycle") || streq(n, "SampleTime_s");
}

// The sensor frames' sampler-filled signals, in DBC order (the sampler's request order).
#define MIC_PLANT_NAME(msg, field, Name) #Name,
inline constexpr const char* kAllSensorSignals[] = {
    MIC_CAN_SIGNALS_SENSOR_NAV(MIC_PLANT_NAME) MIC_CAN_SIGNALS_SENSOR_ARMS(MIC_PLANT_NAME)};
inline constexpr const char* kCommandSignals[] = {MIC_CAN_SIGNALS_CMD_ACTUATORS(MIC_PLANT_NAME)};

/// The robot's generalized coordinates q = (x0, y0, psi0, joints in q order): as many joints as
/// the bus carries (the DBC's MicField joint_angle group, firmware/can/README.md).
inline constexpr int kBusJoints = db::field_count::joint_angle;
inline constexpr int kBusQ = 3 + kBusJoints;
inline constexpr int kBusEe = db::field_count::ee_force / 3;  // end-effector force sensors
static_assert(kBusEe <= 2, "the plant models a pivot and at most one RCC: at most 2 end-effectors");
static_assert(kBusQ <= 127, "plant_truth_t counts its q in an int8_t (lcm_types/plant_truth_t.lcm)");
#undef MIC_PLANT_NAME

// The messages addressed to the plant: what on_frame() dispatches.
static_assert(db::messages_sent_by(db::Node::kController) == 3,
              "mic.dbc: on_frame() handles SYNC, CMD_ACTUATORS and HB_CONTROLLER only");

struct NodeConfig {
  bool lockstep = true;
  double duration_s = 20.0;
  double command_timeout_s = 0.02;
  double control_rate_Hz = 1000.0;   ///< used only when a SYNC carries Period_s = 0
  int sensor_delay_cycles = 0;       ///< SYNC k gets the sample of SYNC k - d (<= kMaxSensorDelay)
  std::uint64_t seed = 1;
  bool telemetry = true;
};

/// Counters and timing of the run (the summary line).
struct NodeCounters {
  std::uint64_t syncs = 0, frames_rx = 0, frames_tx = 0, tx_errors = 0;
  std::uint64_t commands_applied = 0, command_cycle_mismatch = 0;
  std::uint64_t wall_watchdog_trips = 0, wall_watchdog_resumed = 0, sync_missing_episodes = 0;
  std::uint64_t sensor_saturated_frames = 0, physics_errors = 0;
  // real time, event-driven: where the physics steps were taken
  std::uint64_t idle_steps = 0;       ///< at deadline wake-ups (watchdog, end, a stalled controller)
  std::uint64_t arrival_steps = 0;    ///< the held command up to a command's arrival
  std::uint64_t burst_steps = 0;      ///< a new command up to the next SYNC's scheduled time
  std::uint64_t late_sync_steps = 0;  ///< the remainder up to a SYNC that came after that time
  std::uint64_t rollbacks = 0;        ///< second commands of a period: state restored, re-stepped
  std::uint64_t rolled_back_steps = 0;  ///< burst steps undone by those restores
  std::uint64_t truth_published = 0, truth_dropped = 0, health_dropped = 0;
};

/// Telemetry sink (a lock-free queue in the node binary, a vector in tests).
class TelemetrySink {
 public:
  virtual ~TelemetrySink() = default;
  virtual bool push(const mic_lcm::plant_truth_t& t) noexcept = 0;
  virtual bool push(const mic_lcm::node_health_t& h) noexcept = 0;
};

class PlantNode {
 public:
  static constexpr std::int64_t kSyncMissingNs = 100'000'000;   ///< no SYNC this long: SyncMissing
  static constexpr std::int64_t kHbMissingNs = 100'000'000;     ///< heartbeat period meanwhile
  static constexpr std::int64_t kTruthIdleNs = 10'000'000;      ///< real time without SYNC: truth period
  static constexpr std::int64_t kEndGraceNs = 300'000'000;      ///< lockstep: final SYNC wait after the last command
  static constexpr std::int64_t kEndWaitNs = 2'000'000'000;     ///< ... and after the last SYNC
  static constexpr int kMaxSignals = MIC_SAMPLER_MAX_SIGNALS;
  static constexpr int kMaxState = 1024;   ///< mjSTATE_INTEGRATION doubles kept for a restore
  static constexpr int kMaxSensorDelay = 8;  ///< samples kept for the measurement delay (cycles)

  PlantNode(mjModel* m, mjData* d, mic::bus::Driver& bus, TelemetrySink* sink)
      : m_(m), m_mut_(m), d_(d), bus_(bus), sink_(sink) {}

  /// Start-up: find sensors, actuators and custom data in the model. Empty string or an error.
  std::string configure(const NodeConfig& cfg, std::int8_t transport) {
    cfg_ = cfg;
    transport_ = transport;
    if (cfg.sensor_delay_cycles < 0 || cfg.sensor_delay_cycles > kMaxSensorDelay)
      return "plant.sensor_delay_cycles = " + std::to_string(cfg.sensor_delay_cycles) + ": the node keeps " +
             std::to_string(kMaxSensorDelay) + " past samples (PlantNode::kMaxSensorDelay), so it must be in [0, " +
             std::to_string(kMaxSensorDelay) + "]";
    n_sensor_ = 0;
    for (const char* n : kAllSensorSignals) {
      if (!is_frame_signal(n)) names_[static_cast<std::size_t>(n_sensor_++)] = n;
    }
    char err[256] = {0};
    if (mic_sampler_init(&sampler_, m_, names_.data(), n_sensor_, cfg.seed, err, sizeof err) != 0)
      return std::string("sampler: ") + err;
    // actuators named after the command signals
    n_cmd_ = 0;
    for (const char* n : kCommandSignals) {
      if (std::strcmp(n, "Cycle") == 0) continue;
      const int a = mj_name2id(m_, mjOBJ_ACTUATOR, n);
      if (a < 0) return std::string("no actuator named after command signal ") + n;
      act_[static_cast<std::size_t>(n_cmd_++)] = a;
    }
    if (n_cmd_ != m_->nu) return "the model has actuators the command frame does not drive";
    for (int i = 0; i < m_->nu; ++i) limit_[static_cast<std::size_t>(i)] = m_->actuator_ctrlrange[2 * i + 1];
    if (mj_stateSize(m_, kStateSig) > kMaxState)
      return "the model's integration state (" + std::to_string(mj_stateSize(m_, kStateSig)) +
             " numbers) exceeds the node's restore buffer (kMaxState = " + std::to_string(kMaxState) + ")";
    key_ = mj_name2id(m_, mjOBJ_KEY, "t0");
    if (key_ < 0) return "no keyframe t0 (the initial state)";
    // truth: q = the joints of the jointpos sensors, in DBC order (x0, y0, psi0, th11, ..., th31)
    n_q_ = 0;
    for (int k = 0; k < n_sensor_; ++k) {
      const int id = mj_name2id(m_, mjOBJ_SENSOR, names_[static_cast<std::size_t>(k)]);
      if (id < 0 || m_->sensor_type[id] != mjSENS_JOINTPOS) continue;
      if (n_q_ == kBusQ)
        return "more joint position sensors than the bus's q has coordinates (" + std::to_string(kBusQ) + ")";
      qadr_[static_cast<std::size_t>(n_q_++)] = m_->jnt_qposadr[m_->sensor_objid[id]];
    }
    if (n_q_ != kBusQ)
      return "expected " + std::to_string(kBusQ) + " joint position sensors for q (3 base + the bus's " +
             std::to_string(kBusJoints) + " joints), the model has " + std::to_string(n_q_);
    s_cm_ = mj_name2id(m_, mjOBJ_SITE, "object_cm");
    s_g1_ = mj_name2id(m_, mjOBJ_SITE, "object_grasp1");
    if (s_cm_ < 0 || s_g1_ < 0) return "no site object_cm / object_grasp1";
    const char* diag[] = {"rcc_dx_m", "wall_penetration_m", "dist_base_on", "ObjTheta_rad",
                          "ObjOmega_rad_per_s", "ObjVx_m_per_s", "Ee1Fx_N"};
    int* out[] = {&a_rcc_, &a_wall_, &a_dist_, &a_theta_, &a_omega_, &a_vel_, &a_ee1_};
    for (std::size_t i = 0; i < 7; ++i) {
      if (mic_sensor_component(m_, diag[i], out[i]) != 0) return std::string("no sensor component ") + diag[i];
    }
    // the RCC force: the plugin's first sensor (mic_forces.c; it reads 0 on a robot with no RCC)
    a_ee2_ = -1;
    for (int i = 0; i < m_->nsensor && a_ee2_ < 0; ++i)
      if (m_->sensor_type[i] == mjSENS_PLUGIN) a_ee2_ = m_->sensor_adr[i];
    if (a_ee2_ < 0) return "no mic.forces plugin sensor";
    const int id = mj_name2id(m_, mjOBJ_SENSOR, "Ee1Fx_N+Ee1Fy_N+_");
    if (id < 0) return "no EE1 force sensor";
    ee1_vec_ = m_->sensor_adr[id];
    for (int i = 0; i < 4; ++i) dist_[i] = 0.0;
    // the truth's arrays have the robot's sizes, set once here (telemetry/sized.h): a cycle writes
    // elements only
    mic::telemetry::size_truth(truth_, kBusQ, kBusJoints, kBusEe);
    reset();
    return {};
  }

  /// Back to t0 (keyframe, sampler seed, zero actuators).
  void reset() noexcept {
    mj_resetDataKeyframe(m_, d_, key_);  // also clears MuJoCo's warnings
    k_ = 0;
    diverged_ = false;
    diverged_at_s_ = -1.0;
    n_samples_ = 0;
    mic_sampler_reseed(&sampler_);
    std::fill(requested_.begin(), requested_.end(), 0.0);
    std::fill(applied_.begin(), applied_.end(), 0.0);
    cmd_k_ = 0;
    tripped_ = false;
    have_snap_ = false;
    mj_forward(m_, d_);
    forwarded_ = false;
  }

  double dt() const noexcept { return m_->opt.timestep; }
  double t_s() const noexcept { return static_cast<double>(k_) * dt(); }
  bool finished() const noexcept { return finished_; }
  const NodeCounters& counters() const noexcept { return c_; }
  /// The truth record, sized for the robot by configure(): the prototype of a telemetry queue's
  /// slots (SpscQueue::fill), so that pushing it never allocates.
  const mic_lcm::plant_truth_t& truth_record() const noexcept { return truth_; }
  const mic::bus::E2EMonitor& monitor() const noexcept { return monitor_; }
  bool command_timeout() const noexcept {
    return tripped_ || wall_watchdog_ ||
           (cmd_seen_ && !cfg_.lockstep && t_s() - static_cast<double>(cmd_k_) * dt() >= cfg_.command_timeout_s);
  }
  std::uint32_t last_cycle() const noexcept { return cycle_; }
  NodeState state() const noexcept { return state_; }
  double max_lag_s() const noexcept { return max_lag_s_; }
  /// MuJoCo reported the simulation unstable (and reset it); plant time of the step, else < 0.
  double diverged_at_s() const noexcept { return diverged_ ? diverged_at_s_ : -1.0; }

  /// Handle one received frame (rx_ns: its reception time).
  void on_frame(const mic::bus::Frame& f, std::int64_t rx_ns) noexcept {
    ++c_.frames_rx;
    // The receiver's checks (e2e.hpp, docs/cycle-contract.md), with the plant's freshness rule:
    // a SYNC must continue the cycle sequence (lockstep: the next cycle; real time and after
    // SyncMissing, a restarted controller: a later one; any at the first SYNC), a CMD_ACTUATORS must
    // carry the last SYNC's cycle, a heartbeat a later Freshness. A rejected frame (a replay,
    // a forgery that passed the MAC, a repeat) changes nothing.
    int idx = -1;
    const mic::bus::E2EResult r = monitor_.check(f, [this](const mic::bus::FreshnessQuery& q) {
      const std::uint32_t id = db::kMessages[q.index].id;
      if (id == db::sync::kId) return sync_fresh(q.value);
      if (id == db::cmd_actuators::kId) return c_.syncs != 0 && q.value == cycle_;
      return q.later();
    }, &idx);
    if (r != mic::bus::E2EResult::kOk) {
      e2e_flag_ = true;
      return;
    }
    if (f.id == db::sync::kId) {
      mic_sync_t s{};
      mic_sync_unpack(&s, f.data.data(), f.len);
      on_sync(s.cycle, mic_sync_period_s_decode(s.period_s), rx_ns);
    } else if (f.id == db::cmd_actuators::kId) {
      on_cmd(f, rx_ns);
    } else {  // HB_CONTROLLER: the only other message addressed to the plant
      mic_hb_controller_t h{};
      mic_hb_controller_unpack(&h, f.data.data(), f.len);
      peer_state_ = static_cast<std::int8_t>(h.state);
      peer_hb_ns_ = rx_ns;
    }
  }

  /// Time-driven duties; returns the absolute deadline (ns) until which the caller may wait for
  /// the next frame.
  std::int64_t tick(std::int64_t now) noexcept {
    const bool ending = final_wait_ns_ != 0;
    if (bus_.stats().rx_malformed + bus_.stats().rx_auth_failed != malformed_seen_) {  // garbage or forgery
      malformed_seen_ = bus_.stats().rx_malformed + bus_.stats().rx_auth_failed;  // on the wire: an E2E-level error
      e2e_flag_ = true;
    }
    if (!ending && last_sync_ns_ != 0 && now - last_sync_ns_ >= kSyncMissingNs) {
      if (!sync_missing_) {
        sync_missing_ = true;
        ++c_.sync_missing_episodes;
        next_missing_hb_ns_ = now;
        monitor_.resync_sender(db::Node::kController);  // a restarted controller starts new sequences
      }
      if (now >= next_missing_hb_ns_) {
        heartbeat(now, true);
        next_missing_hb_ns_ = now + kHbMissingNs;
      }
    }
    if (cfg_.lockstep && cmd_seen_ && !wall_watchdog_ && !ending &&
        now - std::max(last_cmd_ns_, last_sync_ns_) >= static_cast<std::int64_t>(cfg_.command_timeout_s * 1e9)) {
      wall_watchdog_ = true;
      ++c_.wall_watchdog_trips;
      held_applied_ = applied_;
      for (int i = 0; i < m_->nu; ++i) held_ctrl_[static_cast<std::size_t>(i)] = d_->ctrl[i];
      held_tripped_ = tripped_;
      have_held_ = true;
      zero_actuators();
      tripped_ = true;
    }
    if (final_wait_ns_ != 0 && now >= final_wait_ns_) {
      step_to(cfg_.duration_s);
      finish(now);
      return now;
    }
    if (!cfg_.lockstep && t0_ns_ != 0) return realtime_duties(now, ending);
    return now + 10'000'000;
  }

  /// Wall time (monotonic ns) of plant time t in real time (valid after the first SYNC).
  std::int64_t wall_ns_of(double t) const noexcept { return t0_ns_ + static_cast<std::int64_t>(std::llround(t * 1e9)); }

  /// At the end of the run (finished, or stopped by a signal): STOPPED heartbeat.
  void stop(std::int64_t now) noexcept {
    if (c_.syncs != 0) {
      state_ = NodeState::kStopped;
      heartbeat(now, true);
    }
  }

  /// Everything rejected: the receiver's checks by kind (stale freshness among them), and what
  /// the driver dropped (undecodable, or a wrong MAC).
  std::uint64_t rejected() const noexcept {
    return monitor_.total_rejected() + bus_.stats().rx_malformed + bus_.stats().rx_auth_failed;
  }

 private:
  /// A SYNC continues the cycle sequence: later than the last accepted (modulo 2^32), in lockstep
  /// the next one; after SyncMissing (a restarted controller, which continues from HB_PLANT's
  /// LastCycle) any later one. Never an earlier one: no replay starts a session.
  bool sync_fresh(std::uint32_t cyc) const noexcept {
    if (c_.syncs == 0) return true;
    const bool later = mic::bus::later_than(cyc, cycle_);
    if (sync_missing_ || !cfg_.lockstep) return later;
    return cyc == cycle_ + 1u;
  }

  // ------------------------------------------------------------------ real-time pacing
  static constexpr int kStateSig = mjSTATE_INTEGRATION;   ///< all an exact re-step needs
  static constexpr std::int64_t kMaxWaitNs = 10'000'000;  ///< longest wait (signals, SyncMissing)

  double wall_s(std::int64_t now) const noexcept { return static_cast<double>(now - t0_ns_) * 1e-9; }

  /// The controller's release grid: plant time n T, the first SYNC's arrival at n = 0. A SYNC
  /// belongs to the grid point nearest its arrival (its Cycle cannot say: the controller skips
  /// the releases an overrun passed, and counts only the cycles it runs).
  double grid_s(double wall_t) const noexcept { return std::round(wall_t / period_s_) * period_s_; }

  /// First physics step at which the plant-time watchdog zeroes the actuators (as advance()).
  std::int64_t timeout_step() const noexcept {
    return static_cast<std::int64_t>(
        std::floor((static_cast<double>(cmd_k_) * dt() + cfg_.command_timeout_s) / dt() + 1e-9));
  }

  /// The physics to plant time t (at most the run's end), counted in `counter`.
  void step_counted(double t, std::uint64_t& counter) noexcept {
    const std::int64_t before = k_;
    step_to(std::min(t, cfg_.duration_s));
    counter += static_cast<std::uint64_t>(k_ - before);
  }

  /// Real time, between frames: what is due now, and the deadline of the next duty. The physics
  /// follows the wall clock only at these wake-ups (never a wake-up of its own).
  std::int64_t realtime_duties(std::int64_t now, bool ending) noexcept {
    const double wall_t = wall_s(now);
    const std::int64_t end_ns = wall_ns_of(cfg_.duration_s + 0.5 * period_s_);
    if (now >= end_ns) {
      step_to(std::max(t_s(), cfg_.duration_s));
      finish(now);
      return now;
    }
    std::int64_t next = std::min(end_ns, now + kMaxWaitNs);
    // the plant-time watchdog: the wall time of the step after which it has zeroed the actuators
    if (cmd_seen_ && !tripped_ && any_applied()) {
      const std::int64_t wd_ns = wall_ns_of((static_cast<double>(timeout_step()) + 0.5) * dt());
      if (now >= wd_ns) step_counted(wall_t, c_.idle_steps);
      else next = std::min(next, wd_ns);
    }
    // a stalled controller (no SYNC for 10 ms): the physics follows the wall clock at each
    // wake-up, ground truth every 10 ms (the SyncMissing heartbeats come from tick())
    if (last_sync_ns_ != 0 && !ending) {
      const std::int64_t idle_ns = last_sync_ns_ + kTruthIdleNs;
      if (now >= idle_ns) {
        step_counted(wall_t, c_.idle_steps);
        if (cfg_.telemetry && now >= next_idle_truth_ns_) {
          publish_truth();
          next_idle_truth_ns_ = now + kTruthIdleNs;
        }
        next = std::min(next, cfg_.telemetry ? std::max(next_idle_truth_ns_, now + 1) : now + kMaxWaitNs);
      } else {
        next = std::min(next, idle_ns);
      }
      next = std::min(next, sync_missing_ ? std::max(next_missing_hb_ns_, now + 1) : last_sync_ns_ + kSyncMissingNs);
    }
    return next;
  }

  struct Snapshot {
    std::array<mjtNum, kMaxState> state{};
    std::array<double, 16> requested{}, applied{};
    std::int64_t k = 0, cmd_k = 0;
    bool tripped = false;
  };

  void save_snapshot() noexcept {
    mj_getState(m_, d_, snap_.state.data(), kStateSig);
    snap_.requested = requested_;
    snap_.applied = applied_;
    snap_.k = k_;
    snap_.cmd_k = cmd_k_;
    snap_.tripped = tripped_;
    have_snap_ = true;
  }

  void restore_snapshot() noexcept {
    forwarded_ = false;
    mj_setState(m_, d_, snap_.state.data(), kStateSig);
    requested_ = snap_.requested;
    applied_ = snap_.applied;
    k_ = snap_.k;
    cmd_k_ = snap_.cmd_k;
    tripped_ = snap_.tripped;
  }

  // ------------------------------------------------------------------ physics
  void zero_actuators() noexcept {
    forwarded_ = false;
    std::fill(applied_.begin(), applied_.end(), 0.0);
    for (int i = 0; i < m_->nu; ++i) d_->ctrl[i] = 0.0;
  }

  void step_to(double t) noexcept {
    const auto target = static_cast<std::int64_t>(std::llround(t / dt()));
    if (target > k_) advance(target - k_);
  }

  /// n physics steps; the plant-time watchdog at step boundaries (as mic_sffr/plant/plant.py).
  void advance(std::int64_t n) noexcept {
    if (n > 0) forwarded_ = false;
    const std::int64_t timeout_k = timeout_step();
    while (n > 0) {
      if (!tripped_ && k_ >= timeout_k && any_applied()) {
        zero_actuators();
        tripped_ = true;
      }
      std::int64_t chunk = n;
      if (!tripped_ && k_ < timeout_k) chunk = std::min(n, timeout_k - k_);
      // sensors are read only at sample time: skip them inside the steps (they do not feed back)
      m_mut_->opt.disableflags |= mjDSBL_SENSOR;
      for (std::int64_t i = 0; i < chunk && !diverged_; ++i) {
        mj_step(m_, d_);
        diverged_ = unstable_warnings() != 0;
        if (diverged_) diverged_at_s_ = t_s() + static_cast<double>(i + 1) * dt();
      }
      m_mut_->opt.disableflags &= ~mjDSBL_SENSOR;
      k_ += chunk;  // a diverged simulation keeps its clock, not its physics
      n -= chunk;
    }
  }

  /// MuJoCo's instability warnings (NaN, Inf or huge position, velocity or acceleration): each
  /// one reset the state to the model's qpos0, so the physics after it is not the robot's.
  int unstable_warnings() const noexcept {
    return d_->warning[mjWARN_BADQPOS].number + d_->warning[mjWARN_BADQVEL].number +
           d_->warning[mjWARN_BADQACC].number;
  }

  bool any_applied() const noexcept {
    for (int i = 0; i < m_->nu; ++i) {
      if (applied_[static_cast<std::size_t>(i)] != 0.0) return true;
    }
    return false;
  }

  // ------------------------------------------------------------------ events
  void on_sync(std::uint32_t cyc, double period, std::int64_t rx_ns) noexcept {
    ++c_.syncs;
    if (wall_watchdog_ && have_held_ && c_.syncs > 1 && cyc == cycle_ + 1u) {
      forwarded_ = false;
      applied_ = held_applied_;  // late, not lost: the held command again
      for (int i = 0; i < m_->nu; ++i) d_->ctrl[i] = held_ctrl_[static_cast<std::size_t>(i)];
      tripped_ = held_tripped_;
      wall_watchdog_ = false;
      ++c_.wall_watchdog_resumed;
    }
    have_held_ = false;
    cycle_ = cyc;
    last_sync_ns_ = rx_ns;
    if (period_s_ <= 0.0) period_s_ = period > 0.0 ? period : 1.0 / cfg_.control_rate_Hz;
    if (cfg_.lockstep) {
      step_to(std::min(static_cast<double>(c_.syncs - 1) * period_s_, cfg_.duration_s));
    } else if (t0_ns_ == 0) {
      t0_ns_ = rx_ns;
      sync_grid_s_ = 0.0;
    } else {
      // the SYNC's release: the state is ready for it after the last command's burst (the
      // controller's wake-up lateness is not plant time: the held command runs from the release
      // to the next command's arrival then); a SYNC of a later release (skipped releases, or no
      // command last cycle) first steps the remainder up to its own release
      const double wall_t = wall_s(rx_ns);
      const double lag = wall_t - t_s();
      if (lag > max_lag_s_) max_lag_s_ = lag;
      sync_grid_s_ = grid_s(wall_t);
      step_counted(sync_grid_s_, c_.late_sync_steps);
    }
    cmds_this_cycle_ = 0;
    if (!forwarded_) mj_forward(m_, d_);  // real time: done at the end of the command's burst
    // the sample of this SYNC into the ring; the one sent is that of SYNC k - d (the measurement
    // delay; the first d SYNCs get the first sample), with its own SampleTime_s
    const auto slot = static_cast<std::size_t>(n_samples_ % (kMaxSensorDelay + 1));
    mic_sampler_sample(&sampler_, m_, d_, ring_[slot].data());
    ring_t_[slot] = t_s();
    ++n_samples_;
    const std::int64_t sent = std::max<std::int64_t>(0, n_samples_ - 1 - cfg_.sensor_delay_cycles);
    const auto& values = ring_[static_cast<std::size_t>(sent % (kMaxSensorDelay + 1))];
    const double t_sample = ring_t_[static_cast<std::size_t>(sent % (kMaxSensorDelay + 1))];
    const double t = t_s();
    // a diverged simulation sends no sensors: it sends HB_PLANT (state fault, physics_error) and
    // ends the run (the binary exits 3, naming the plant time)
    bool finite = !diverged_;
    for (int i = 0; i < n_sensor_; ++i) finite = finite && std::isfinite(values[static_cast<std::size_t>(i)]);
    if (!finite) {
      ++c_.physics_errors;
    } else {
      send_sensors(cyc, t_sample, values);
    }
    sync_missing_ = false;
    if (state_ == NodeState::kInit) state_ = NodeState::kRun;
    if (hb_every_ == 0) {
      hb_every_ = static_cast<std::uint32_t>(
          std::max(1L, std::lround(db::hb_plant::kCycleTime_ms * 1e-3 / period_s_)));
    }
    const bool hb = cyc % hb_every_ == 0 || diverged_;
    if (hb) heartbeat(rx_ns, false);
    if (cfg_.telemetry && finite) publish_truth();
    if (hb) publish_health(rx_ns);
    if (diverged_) {  // the run is over: its physics after this point is not the robot's
      finish(rx_ns);
      return;
    }
    if (cfg_.lockstep) {
      if (t >= cfg_.duration_s - 1e-9) {
        finish(rx_ns);
      } else if (t + period_s_ >= cfg_.duration_s - 1e-9) {
        final_after_cmd_ = cyc;
        have_final_ = true;
        final_wait_ns_ = rx_ns + kEndWaitNs;
      }
    } else if (t >= cfg_.duration_s - 1e-9) {
      finish(rx_ns);
    }
  }

  double requested_ctrl(int i) const noexcept {
    const double v = requested_[static_cast<std::size_t>(i)];
    return std::isfinite(v) ? v : 0.0;
  }

  void on_cmd(const mic::bus::Frame& f, std::int64_t rx_ns) noexcept {
    const bool paced = !cfg_.lockstep && t0_ns_ != 0;
    if (paced) {
      // the held command up to the arrival. A second command of this period finds the physics
      // past its arrival (the first one's burst): back to the state saved when the first was
      // applied, then that command again up to this arrival. A first command never goes back
      // before its SYNC's sample (an early SYNC, answered from its scheduled time).
      const double arrival = std::min(wall_s(rx_ns), cfg_.duration_s);
      const auto k_arr = static_cast<std::int64_t>(std::llround(arrival / dt()));
      if (cmds_this_cycle_ > 0 && have_snap_ && k_ > k_arr) {
        c_.rolled_back_steps += static_cast<std::uint64_t>(k_ - std::max(snap_.k, k_arr));
        restore_snapshot();
        ++c_.rollbacks;
      }
      step_counted(arrival, c_.arrival_steps);
    }
    mic_cmd_actuators_t c{};
    mic_cmd_actuators_unpack(&c, f.data.data(), f.len);
    int i = 0;
#define MIC_PLANT_CMD(msg, field, Name) \
  if (!streq(#Name, "Cycle")) requested_[static_cast<std::size_t>(act_[static_cast<std::size_t>(i++)])] = mic_##msg##_##field##_decode(c.field);
    MIC_CAN_SIGNALS_CMD_ACTUATORS(MIC_PLANT_CMD)
#undef MIC_PLANT_CMD
    forwarded_ = false;
    for (int a = 0; a < m_->nu; ++a) {
      const double v = requested_ctrl(a);
      d_->ctrl[a] = v;  // MuJoCo clamps to ctrlrange
      const double lim = limit_[static_cast<std::size_t>(a)];
      applied_[static_cast<std::size_t>(a)] = std::min(std::max(v, -lim), lim);
    }
    cmd_k_ = k_;
    tripped_ = false;
    wall_watchdog_ = false;
    ++c_.commands_applied;
    cmd_seen_ = true;
    last_cmd_ns_ = rx_ns;
    if (c.cycle != cycle_) ++c_.command_cycle_mismatch;  // cannot happen: stale commands are rejected
    if (have_final_ && c.cycle == final_after_cmd_) final_wait_ns_ = std::min(final_wait_ns_, rx_ns + kEndGraceNs);
    ++cmds_this_cycle_;
    if (paced) {
      // ZOH from the arrival: the new command in one burst up to the next SYNC's scheduled time,
      // so that SYNC finds its state ready
      save_snapshot();
      step_counted(sync_grid_s_ + period_s_, c_.burst_steps);
      // the next SYNC's forward pass (kinematics, forces, sensors) now, off its critical path:
      // the state and command stand until that SYNC unless something steps or changes them,
      // which clears forwarded_ (the SYNC then runs it itself). The same function of the same
      // state, so the sample is the one the SYNC would have taken.
      mj_forward(m_, d_);
      forwarded_ = true;
    }
  }

  void finish(std::int64_t now) noexcept {
    (void)now;
    finished_ = true;
  }

  // ------------------------------------------------------------------ frames
  template <typename Msg>
  void send(std::uint32_t id, const Msg& msg, int (*pack)(std::uint8_t*, const Msg*, std::size_t)) noexcept {
    mic::bus::Frame f;
    if (!mic::bus::pack_frame(f, id, msg, pack, protector_)) {
      ++c_.tx_errors;
      bus_flag_ = true;
      return;
    }
    if (bus_.send(f) == mic::bus::Status::kOk) {
      ++c_.frames_tx;
    } else {
      ++c_.tx_errors;
      bus_flag_ = true;
    }
  }

  void send_sensors(std::uint32_t cyc, double t, const std::array<double, kMaxSignals>& values) noexcept {
    int i = 0;
    bool sat_any = false;
#define MIC_PLANT_FILL(msg, field, Name)                                                         \
  if (!is_frame_signal(#Name)) {                                                                 \
    msg.field = mic_##msg##_##field##_encode(                                                    \
        mic::bus::saturate(values[static_cast<std::size_t>(i++)], db::msg::k##Name, sat));       \
  }
    // one frame: its sampler-filled signals (saturated to the DBC range), cycle (and, in
    // SENSOR_NAV, the sample time of both)
#define MIC_PLANT_SENSOR_FRAME(msg, SIGNALS, EXTRA)                                               \
  {                                                                                              \
    mic_##msg##_t msg{};                                                                         \
    bool sat = false;                                                                            \
    SIGNALS(MIC_PLANT_FILL)                                                                      \
    msg.cycle = cyc;                                                                             \
    EXTRA                                                                                        \
    msg.saturated = sat ? 1u : 0u;                                                               \
    sat_any = sat_any || sat;                                                                    \
    send(db::msg::kId, msg, mic_##msg##_pack);                                                   \
  }
    MIC_PLANT_SENSOR_FRAME(sensor_nav, MIC_CAN_SIGNALS_SENSOR_NAV,
                           sensor_nav.sample_time_s = mic_sensor_nav_sample_time_s_encode(std::fmod(t, 4294.967296));)
    MIC_PLANT_SENSOR_FRAME(sensor_arms, MIC_CAN_SIGNALS_SENSOR_ARMS, )
#undef MIC_PLANT_SENSOR_FRAME
#undef MIC_PLANT_FILL
    if (sat_any) {
      ++c_.sensor_saturated_frames;
      sat_flag_ = true;
    }
  }

  std::uint32_t fault_bits() const noexcept {
    const bool bits[] = {command_timeout(), e2e_flag_, bus_flag_, sat_flag_, c_.physics_errors > 0, false,
                         sync_missing_};
    std::uint32_t mask = 0;
    for (std::size_t i = 0; i < sizeof bits / sizeof bits[0]; ++i) mask |= (bits[i] ? 1u : 0u) << i;
    return mask;
  }

  void heartbeat(std::int64_t now, bool with_health) noexcept {
    if (c_.physics_errors != 0) {
      state_ = NodeState::kFault;
    } else if (state_ != NodeState::kInit && state_ != NodeState::kStopped) {
      state_ = command_timeout() ? NodeState::kSafe : NodeState::kRun;
    }
    mic_hb_plant_t h{};
    h.state = static_cast<std::uint8_t>(state_);
    h.command_timeout = command_timeout() ? 1u : 0u;
    h.e2e_error = e2e_flag_ ? 1u : 0u;
    h.bus_error = bus_flag_ ? 1u : 0u;
    h.sensor_saturated = sat_flag_ ? 1u : 0u;
    h.physics_error = c_.physics_errors > 0 ? 1u : 0u;
    h.config_error = 0u;
    h.sync_missing = sync_missing_ ? 1u : 0u;
    h.e2e_rejects = static_cast<std::uint16_t>(std::min<std::uint64_t>(rejected(), 65535u));
    h.last_cycle = cycle_;  // where the cycle sequence stands, for a (re)starting controller
    health_bits_ = fault_bits();
    send(db::hb_plant::kId, h, mic_hb_plant_pack);
    e2e_flag_ = bus_flag_ = sat_flag_ = false;
    if (with_health) publish_health(now);
  }

  void publish_health(std::int64_t now) noexcept {
    if (!cfg_.telemetry || sink_ == nullptr) return;
    mic_lcm::node_health_t& h = health_;
    h.utime = static_cast<std::int64_t>(std::llround(t_s() * 1e6));
    h.node = mic_lcm::node_health_t::NODE_PLANT;
    h.state = static_cast<std::int8_t>(state_);
    h.transport = transport_;
    h.fault_bits = static_cast<std::int32_t>(health_bits_);
    h.frames_tx = static_cast<std::int64_t>(c_.frames_tx);
    h.frames_rx = static_cast<std::int64_t>(c_.frames_rx);
    h.frames_rejected = static_cast<std::int64_t>(rejected());
    h.tx_errors = static_cast<std::int64_t>(c_.tx_errors);
    h.peer_state = peer_state_;
    h.peer_heartbeat_age_s = peer_hb_ns_ == 0 ? -1.0 : static_cast<double>(now - peer_hb_ns_) * 1e-9;
    h.bus_load_percent = -1.0;
    if (!sink_->push(h)) ++c_.health_dropped;
  }

  void publish_truth() noexcept {
    if (sink_ == nullptr) return;
    mic_lcm::plant_truth_t& t = truth_;
    const mjtNum* qpos = d_->qpos;
    const mjtNum* qvel = d_->qvel;
    const mjtNum* sd = d_->sensordata;
    t.utime = static_cast<std::int64_t>(std::llround(t_s() * 1e6));
    t.sync_cycle = c_.syncs == 0 ? -1 : static_cast<std::int64_t>(cycle_);
    for (int i = 0; i < kBusQ; ++i) {
      t.q[i] = qpos[qadr_[static_cast<std::size_t>(i)]];
      t.qdot[i] = qvel[qadr_[static_cast<std::size_t>(i)]];
    }
    const mjtNum* cm = d_->site_xpos + 3 * s_cm_;
    t.object_position_m[0] = cm[0];
    t.object_position_m[1] = cm[1];
    t.object_angle_rad = sd[a_theta_];
    t.object_rate_rad_per_s = sd[a_omega_];
    t.object_velocity_m_per_s[0] = sd[a_vel_];
    t.object_velocity_m_per_s[1] = sd[a_vel_ + 1];
    const mjtNum* af = d_->actuator_force;
    t.base_force_applied_N[0] = af[act_[0]];
    t.base_force_applied_N[1] = af[act_[1]];
    t.base_torque_applied_Nm = af[act_[2]];
    for (int i = 0; i < kBusJoints; ++i) t.joint_torque_applied_Nm[i] = af[act_[static_cast<std::size_t>(3 + i)]];
    int mask = 0;
    for (int i = 0; i < n_cmd_; ++i) {
      const double r = requested_[static_cast<std::size_t>(act_[static_cast<std::size_t>(i)])];
      if (!(std::fabs(r) <= limit_[static_cast<std::size_t>(act_[static_cast<std::size_t>(i)])])) mask |= 1 << i;
    }
    t.saturation_mask = static_cast<std::int16_t>(mask);
    t.watchdog_tripped = tripped_;
    const double pen = sd[a_wall_], fw = sd[a_wall_ + 1];
    t.in_contact = fw != 0.0;
    t.contact_force_N[0] = fw;
    t.contact_force_N[1] = 0.0;
    t.contact_penetration_m = pen;
    const mjtNum* R = d_->site_xmat + 9 * s_g1_;
    const mjtNum* f1 = sd + ee1_vec_;
    t.ee_force_true_N[0][0] = R[0] * f1[0] + R[1] * f1[1] + R[2] * f1[2];
    t.ee_force_true_N[0][1] = R[3] * f1[0] + R[4] * f1[1] + R[5] * f1[2];
    if (kBusEe >= 2) {  // end-effector 2 is the RCC's; a robot with one end-effector has none
      t.ee_force_true_N[1][0] = sd[a_ee2_];
      t.ee_force_true_N[1][1] = sd[a_ee2_ + 1];
    }
    t.rcc_force_N[0] = sd[a_ee2_];
    t.rcc_force_N[1] = sd[a_ee2_ + 1];
    t.rcc_deflection_m[0] = sd[a_rcc_];
    t.rcc_deflection_m[1] = sd[a_rcc_ + 1];
    const bool bon = sd[a_dist_] != 0.0, aon = sd[a_dist_ + 1] != 0.0;
    t.disturbance_active = bon || aon;
    // disturbance magnitudes: the plugin's config, read once
    if (!dist_read_) read_disturbances();
    t.base_disturbance_force_N[0] = bon ? dist_[0] : 0.0;
    t.base_disturbance_force_N[1] = bon ? dist_[1] : 0.0;
    t.base_disturbance_torque_Nm = bon ? dist_[2] : 0.0;
    t.arm_disturbance_force_N[0] = aon ? dist_[3] : 0.0;
    t.arm_disturbance_force_N[1] = aon ? dist_[4] : 0.0;
    // momentum and energy: the one definition beside the sampler (mic_sampler.h)
    mic_momentum mo;
    mic_momentum_of(m_, d_, ls_, &mo);
    t.linear_momentum_Ns[0] = mo.p[0];
    t.linear_momentum_Ns[1] = mo.p[1];
    t.angular_momentum_Nms = mo.l_origin;
    t.kinetic_energy_J = mo.kinetic_energy;
    if (sink_->push(t)) {
      ++c_.truth_published;
    } else {
      ++c_.truth_dropped;
    }
  }

  void read_disturbances() noexcept {
    dist_read_ = true;
    const char* keys[] = {"base_dist_force", "base_dist_torque", "arm_dist_force"};
    double* out[] = {&dist_[0], &dist_[2], &dist_[3]};
    for (std::size_t i = 0; i < 3; ++i) {
      const char* v = mj_getPluginConfig(m_, 0, keys[i]);
      if (v == nullptr) continue;
      char* end = nullptr;
      out[i][0] = std::strtod(v, &end);
      if (i != 1) out[i][1] = std::strtod(end, nullptr);
    }
    const int id = mj_name2id(m_, mjOBJ_NUMERIC, "mic_momentum_source_Nms");
    ls_ = id >= 0 ? m_->numeric_data[m_->numeric_adr[id]] : 0.0;
  }

  const mjModel* m_;
  mjModel* m_mut_;  ///< only for opt.disableflags (sensors off while stepping)
  mjData* d_;
  mic::bus::Driver& bus_;
  TelemetrySink* sink_;
  NodeConfig cfg_;
  std::int8_t transport_ = 0;
  mic_sampler sampler_{};
  std::array<const char*, kMaxSignals> names_{};
  int n_sensor_ = 0;
  std::array<std::array<double, kMaxSignals>, kMaxSensorDelay + 1> ring_{};  ///< the last samples
  std::array<double, kMaxSensorDelay + 1> ring_t_{};                         ///< their plant times
  std::int64_t n_samples_ = 0;
  std::array<int, 16> act_{};
  int n_cmd_ = 0;
  std::array<double, 16> limit_{}, requested_{}, applied_{}, held_applied_{}, held_ctrl_{};
  int key_ = -1;
  std::array<int, kBusQ> qadr_{};
  int n_q_ = 0;
  int s_cm_ = -1, s_g1_ = -1, a_rcc_ = 0, a_wall_ = 0, a_dist_ = 0, a_ee2_ = 0, a_theta_ = 0, a_omega_ = 0;
  int a_vel_ = 0, a_ee1_ = 0, ee1_vec_ = 0;
  double dist_[5] = {0, 0, 0, 0, 0};
  double ls_ = 0.0;
  bool dist_read_ = false;
  mic::bus::E2EMonitor monitor_{db::Node::kPlant};
  mic::bus::E2EProtector protector_;
  mic_lcm::plant_truth_t truth_{};
  mic_lcm::node_health_t health_{};
  // run state
  std::int64_t k_ = 0, cmd_k_ = 0;
  bool tripped_ = false, cmd_seen_ = false, wall_watchdog_ = false, have_held_ = false, held_tripped_ = false;
  bool sync_missing_ = false, finished_ = false, have_final_ = false, diverged_ = false;
  double diverged_at_s_ = -1.0;
  bool e2e_flag_ = false, bus_flag_ = false, sat_flag_ = false;
  std::uint32_t cycle_ = 0, final_after_cmd_ = 0, hb_every_ = 0, health_bits_ = 0;
  double sync_grid_s_ = 0.0;           ///< real time: the last SYNC's release, plant time
  std::uint32_t cmds_this_cycle_ = 0;  ///< commands applied since the last SYNC
  Snapshot snap_{};                    ///< real time: the state when the last command was applied
  bool have_snap_ = false;
  bool forwarded_ = false;             ///< mj_forward ran on the current state and command
  double period_s_ = 0.0, max_lag_s_ = 0.0;
  std::int64_t t0_ns_ = 0, last_sync_ns_ = 0, last_cmd_ns_ = 0, final_wait_ns_ = 0;
  std::int64_t next_missing_hb_ns_ = 0, next_idle_truth_ns_ = 0, peer_hb_ns_ = 0;
  std::int8_t peer_state_ = -1;
  std::uint64_t malformed_seen_ = 0;
  NodeState state_ = NodeState::kInit;
  NodeCounters c_{};
};

}  // namespace mic::plant

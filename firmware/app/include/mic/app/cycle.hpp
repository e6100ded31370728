// mic::app::ControlCycle: one control cycle k of the contract
// (docs/cycle-contract.md, DESIGN.md section 2), behind the bus seam.
//
//   1. send SYNC {Cycle = k mod 2^32, Mode, Lockstep, Period_s}
//   2. drain frames until SENSOR_NAV and SENSOR_ARMS of cycle k arrived or the
//      deadline passed (real-time: scheduled wake + frac * T; lockstep: SYNC +
//      the wall timeout); every frame through E2EMonitor's checks (counted by
//      kind; a rejected frame changes nothing), a sensor frame of another cycle
//      is stale; the plant heartbeat is tracked
//   3. Controller::step(measurements, t_k, dt, out) (hold / safe inside the core);
//      a controller that went safe because of sensor loss is reset when a
//      complete fresh set returns (recovery, counted)
//   4. send CMD_ACTUATORS {Cycle = k, commands after limiting}
//   5. on k % 100 == 0: HB_CONTROLLER {State, fault bits latched since the last
//      heartbeat, E2eRejects} and a node_health_t record
//   6. telemetry record (controller_status_t + task_timing_t) and the status snapshot
//
// The cycle never sleeps until its release (the loop in main.cpp does); it
// reads the clock only for deadlines and durations, through an injected
// function. No heap, no exceptions, bounded loops (at most kMaxFramesPerCycle
// frames are read per drain).
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>

#include "mic/app/frames.hpp"
#include "mic/app/modes.hpp"
#include "mic/app/seqlock.hpp"
#include "mic/app/timing.hpp"
#include "mic/bus/codec.hpp"
#include "mic/bus/driver.hpp"
#include "mic/controller.hpp"
#include "mic_lcm/node_health_t.hpp"
#include "publisher.h"  // mic::telemetry::CycleRecord
#include "sized.h"

namespace mic::app {

/// The cycle record of this build's robot (the bus's joints and end-effectors: frames.hpp), its
/// telemetry arrays sized once at start-up (telemetry/sized.h): the task has the robot's
/// 3 + joints coordinates (Jc is square; check_fits_bus holds the scenario to the bus's counts).
inline void size_record(telemetry::CycleRecord& r) {
  telemetry::size_status(r.status, 3 + kBusJoints, kBusJoints, kBusManipulators);
}

struct CycleConfig {
  double period_s = 1e-3;             ///< T = 1 / rate
  bool lockstep = false;
  double sensor_deadline_frac = 0.6;  ///< real-time drain deadline, fraction of T after the scheduled wake
  double lockstep_timeout_s = 2.0;    ///< lockstep drain deadline after SYNC (wall)
  std::uint32_t heartbeat_every = 100;  ///< contract: heartbeat on cycles with k % 100 == 0
  /// Plant declared lost after this much controller time without a valid
  /// HB_PLANT: 3 x its DBC cycle time (100 ms).
  double peer_timeout_s = 3.0 * db::hb_plant::kCycleTime_ms * 1e-3;
  std::int8_t transport = mic_lcm::node_health_t::TRANSPORT_UDP_MULTICAST;
  /// Set by the signal handler; the lockstep drain gives up early (checked every 50 ms).
  const std::atomic<bool>* stop = nullptr;
};

/// What the loop tells the cycle about its release.
struct CycleInput {
  std::uint64_t k = 0;          ///< cycle counter (+1 per SYNC, no gaps)
  double t_s = 0.0;             ///< controller time of this cycle (release index * T)
  double dt_s = 0.0;            ///< controller time since the previous cycle (T unless releases were skipped)
  std::int64_t sched_ns = 0;    ///< scheduled wake-up (real-time); lockstep: = wake_ns
  std::int64_t wake_ns = 0;     ///< actual wake-up
  std::int64_t next_sched_ns = std::numeric_limits<std::int64_t>::max();  ///< next release (overrun test)
  std::uint64_t telemetry_overflows = 0;  ///< Publisher::overflows() before this cycle
};

struct CycleResult {
  bool complete = false;      ///< both sensor frames of this SYNC used
  bool overrun = false;
  bool health_ready = false;  ///< a heartbeat went out: push the node_health_t
  bool aborted = false;       ///< the drain stopped on the stop flag
  std::int64_t end_ns = 0;
};

struct CycleCounters {
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;
  std::uint64_t skipped_releases = 0;  ///< maintained by the loop
  std::uint64_t sensor_timeouts = 0;   ///< cycles whose drain ended with the set incomplete
  std::uint64_t saturated_frames = 0;  ///< sensor frames with the Saturated bit (used, counted)
  std::uint64_t tx_errors = 0;
  std::uint64_t rx_errors = 0;
  std::uint64_t recoveries = 0;        ///< safe (sensor loss) -> reset -> run
  std::uint64_t rejoins = 0;           ///< the plant's cycle sequence stood further on: Cycle moved on
  std::uint64_t heartbeats_sent = 0;
  std::uint64_t plant_heartbeats = 0;
};

/// What the status thread prints (written every cycle through a Seqlock).
struct StatusSnapshot {
  double t_s = 0.0;
  double ex_m = 0.0, ey_m = 0.0;
  std::uint64_t cycle = 0;
  std::uint64_t overruns = 0;
  std::uint64_t sensor_timeouts = 0;
  std::uint64_t e2e_rejected = 0;
  std::uint64_t stale = 0;
  std::uint8_t node_state = 0;
  std::uint8_t peer_lost = 0;
  std::int8_t peer_state = -1;
};

using MonotonicClock = std::int64_t (*)();

// The messages addressed to the controller: what the drain dispatches.
static_assert(db::messages_sent_by(db::Node::kPlant) == 3,
              "mic.dbc: the drain handles SENSOR_NAV, SENSOR_ARMS and HB_PLANT only");

template <class S = double>
class ControlCycle {
 public:
  static constexpr int kMaxFramesPerCycle = 256;
  static constexpr std::int64_t kStopCheckNs = 50'000'000;

  ControlCycle(mic::bus::Driver& bus, Controller<S>& ctl, const CycleConfig& cfg,
               MonotonicClock now = &mic::bus::monotonic_ns, Seqlock<StatusSnapshot>* snapshot = nullptr)
      : bus_(bus), ctl_(ctl), cfg_(cfg), now_(now), snapshot_(snapshot) {
    period_ns_ = static_cast<std::int64_t>(std::llround(cfg.period_s * 1e9));
    deadline_ns_ = static_cast<std::int64_t>(std::llround(cfg.sensor_deadline_frac * cfg.period_s * 1e9));
    lockstep_timeout_ns_ = static_cast<std::int64_t>(std::llround(cfg.lockstep_timeout_s * 1e9));
  }

  CycleResult run(const CycleInput& in, telemetry::CycleRecord& rec, mic_lcm::node_health_t& health) noexcept {
    CycleResult res;
    // the bus Cycle: k, moved on by a rejoin (a plant whose cycle sequence stands further on)
    auto cyc32 = static_cast<std::uint32_t>((in.k + cycle_offset_) & 0xffffffffu);

    // 1. SYNC
    mic::bus::Frame f;
    send_sync(cyc32);
    const std::int64_t sync_ns = now_();

    // 2. drain
    invalidate(meas_);
    const std::int64_t deadline = cfg_.lockstep ? sync_ns + lockstep_timeout_ns_ : in.sched_ns + deadline_ns_;
    bool nav = false, arms = false, stale_seen = false, e2e_seen = false;
    std::int16_t received = 0;
    std::int64_t last_sensor_ns = -1;
    std::uint32_t sample_time_raw = 0;
    for (int frames = 0; frames < kMaxFramesPerCycle && !(nav && arms);) {
      std::int64_t until = deadline;
      if (cfg_.lockstep && cfg_.stop != nullptr) until = std::min(deadline, now_() + kStopCheckNs);
      const mic::bus::Status st = bus_.receive(f, until);
      if (st == mic::bus::Status::kTimeout) {
        if (now_() >= deadline) break;
        if (cfg_.stop != nullptr && cfg_.stop->load(std::memory_order_relaxed)) {
          res.aborted = true;
          break;
        }
        continue;
      }
      if (st != mic::bus::Status::kOk) {
        ++counters_.rx_errors;
        faults_ |= kFaultBusError;
        break;  // never spin on a failing socket inside the period
      }
      ++frames;
      const bool sensor_id = is_sensor(f.id);
      // the receiver's checks (e2e.hpp), with the controller's freshness rule: a sensor frame
      // must answer this cycle's SYNC, a plant heartbeat carry a later Freshness (any, as a new
      // sequence, once the plant was lost). A rejected frame changes nothing.
      const mic::bus::E2EResult r = rx_.check(f, [&cyc32](const mic::bus::FreshnessQuery& q) {
        return is_sensor(db::kMessages[q.index].id) ? q.value == cyc32 : q.later();
      });
      if (r == mic::bus::E2EResult::kStale && sensor_id) {
        faults_ |= kFaultSensorStale;  // late, or a replay of an earlier cycle's
        stale_seen = true;
        continue;
      }
      if (r != mic::bus::E2EResult::kOk) {
        faults_ |= kFaultE2eError;
        e2e_seen = e2e_seen || sensor_id;
        continue;
      }
      const std::int64_t rx_ns = f.rx_time_ns != 0 ? f.rx_time_ns : now_();
      if (f.id == db::sensor_nav::kId) {
        mic_sensor_nav_t n{};
        mic_sensor_nav_unpack(&n, f.data.data(), f.len);
        if (!nav) {  // a second one of this cycle needs a new counter and the key: the first counts
          apply_nav(n, meas_);
          unwrap_object_angle();
          nav = true;
          ++received;
          sample_time_raw = n.sample_time_s;
          last_sensor_ns = std::max(last_sensor_ns, rx_ns);
          if (n.saturated != 0) ++counters_.saturated_frames;
        }
      } else if (f.id == db::sensor_arms::kId) {
        mic_sensor_arms_t a{};
        mic_sensor_arms_unpack(&a, f.data.data(), f.len);
        if (!arms) {
          apply_arms(a, meas_);
          arms = true;
          ++received;
          last_sensor_ns = std::max(last_sensor_ns, rx_ns);
          if (a.saturated != 0) ++counters_.saturated_frames;
        }
      } else {  // HB_PLANT: the only other message addressed to the controller
        mic_hb_plant_t h{};
        mic_hb_plant_unpack(&h, f.data.data(), f.len);
        have_peer_ = true;
        peer_state_ = static_cast<std::int8_t>(h.state);
        last_peer_t_s_ = in.t_s;
        ++counters_.plant_heartbeats;
        // the plant accepted a later SYNC than this one: this controller (re)started while the
        // plant ran on, and its SYNCs are stale there. Rejoin: this cycle's Cycle becomes
        // LastCycle + 2 (not + 1: the plant then knows it is not the old controller, late), its
        // SYNC is sent again and the drain goes on for the answer
        if (mic::bus::later_than(h.last_cycle, cyc32)) {
          cyc32 = static_cast<std::uint32_t>(h.last_cycle + 2u);
          cycle_offset_ = static_cast<std::uint32_t>(cyc32 - static_cast<std::uint32_t>(in.k));
          ++counters_.rejoins;
          send_sync(cyc32);
        }
      }
    }
    res.complete = nav && arms;
    if (!res.complete && !res.aborted) {
      ++counters_.sensor_timeouts;
      faults_ |= kFaultSensorMissing;
    }
    const bool lost = peer_lost(in.t_s);
    if (lost && !was_lost_) rx_.resync_sender(db::Node::kPlant);  // a restarted plant starts new sequences
    was_lost_ = lost;
    LossCause cause = LossCause::kNone;
    if (!res.complete) {
      cause = lost ? LossCause::kPeerLost
                   : stale_seen ? LossCause::kStale : e2e_seen ? LossCause::kE2e : LossCause::kMissing;
    }

    // 3. the law; joining a plant already under way (a controller restart: the first sample's
    // plant time is not 0) re-anchors the trajectory where the plant is; so does the recovery
    // out of a sensor-loss safe state (reset)
    if (res.complete && !seen_set_) {
      seen_set_ = true;
      if (sample_time_raw != 0) {
        ctl_.anchor_at_next_set();
        joined_ = true;
      }
    }
    if (res.complete && ctl_.mode() == Mode::kSafe && out_.mode_reason == Reason::kSensorLossPersistent) {
      ctl_.reset();
      recovering_ = true;
      ++counters_.recoveries;
    }
    ctl_.step(meas_, in.t_s, in.dt_s, out_);
    if (out_.reason != Reason::kNone) lcm_reason_ = to_lcm_reason(out_.reason, cause, recovering_);
    if (out_.mode == Mode::kRun) recovering_ = false;

    // 4. command
    mic_cmd_actuators_t cmd{};
    const bool dbc_clipped = make_command(out_, cyc32, cmd);
    if (dbc_clipped || out_.saturated != 0) faults_ |= kFaultCommandLimited;
    mic::bus::pack_frame(f, db::cmd_actuators::kId, cmd, mic_cmd_actuators_pack, tx_);
    send(f);
    const std::int64_t cmd_ns = now_();

    // 5. heartbeat
    const NodeState state = to_node_state(out_.mode);
    if (in.telemetry_overflows > last_overflows_) faults_ |= kFaultTelemetryDropped;
    last_overflows_ = in.telemetry_overflows;
    if (cfg_.heartbeat_every != 0 && in.k % cfg_.heartbeat_every == 0) {
      const mic_hb_controller_t hb = make_heartbeat(state, faults_, rx_.total_rejected());
      mic::bus::pack_frame(f, db::hb_controller::kId, hb, mic_hb_controller_pack, tx_);
      send(f);
      ++counters_.heartbeats_sent;
      fill_health(in, state, faults_, lost, health);
      faults_ = 0;  // the bits report what happened since the previous heartbeat
      res.health_ready = true;
    }

    // 6. bookkeeping
    res.end_ns = now_();
    res.overrun = res.end_ns > in.next_sched_ns;
    if (res.overrun) {
      ++counters_.overruns;
      faults_ |= kFaultOverrun;
    }
    ++counters_.cycles;
    const std::int64_t lateness = cfg_.lockstep ? 0 : in.wake_ns - in.sched_ns;
    const std::int64_t exec = cmd_ns - in.wake_ns;
    const std::int64_t sync_lat = res.complete ? last_sensor_ns - sync_ns : -1;
    lateness_.add(lateness);
    execution_.add(exec);
    if (res.complete) sync_latency_.add(sync_lat);
    fill_record(in, res, lateness, exec, sync_lat, received, sample_time_raw, rec);
    if (snapshot_ != nullptr) {
      StatusSnapshot s;
      s.t_s = in.t_s;
      s.cycle = in.k;
      s.ex_m = static_cast<double>(out_.object_error_m[0]);
      s.ey_m = static_cast<double>(out_.object_error_m[1]);
      s.overruns = counters_.overruns;
      s.sensor_timeouts = counters_.sensor_timeouts;
      s.e2e_rejected = rx_.total_rejected();
      s.stale = rx_.total(mic::bus::E2EResult::kStale);
      s.node_state = static_cast<std::uint8_t>(state);
      s.peer_lost = lost ? 1u : 0u;
      s.peer_state = peer_state_;
      snapshot_->write(s);
    }
    return res;
  }

  /// At the end of the run: every frame still queued goes through the receiver's checks and is
  /// counted (a sensor frame now answers no SYNC: stale), so nothing that reached the node is
  /// dropped uncounted. Returns how many were read (at most `limit`).
  std::uint64_t drain_queued(std::uint64_t limit = 1u << 20) noexcept {
    std::uint64_t n = 0;
    mic::bus::Frame f;
    while (n < limit && bus_.receive(f, now_()) == mic::bus::Status::kOk) {
      ++n;
      rx_.check(f, [](const mic::bus::FreshnessQuery& q) { return !is_sensor(db::kMessages[q.index].id) && q.later(); });
    }
    drained_at_exit_ += n;
    return n;
  }
  std::uint64_t drained_at_exit() const noexcept { return drained_at_exit_; }

  /// Plant heartbeat missing for longer than the timeout (or never seen within it).
  bool peer_lost(double t_s) const noexcept {
    return have_peer_ ? (t_s - last_peer_t_s_) > cfg_.peer_timeout_s : t_s > cfg_.peer_timeout_s;
  }
  double peer_age_s(double t_s) const noexcept { return have_peer_ ? t_s - last_peer_t_s_ : -1.0; }
  std::int8_t peer_state() const noexcept { return peer_state_; }

  CycleCounters& counters() noexcept { return counters_; }
  const CycleCounters& counters() const noexcept { return counters_; }
  const mic::bus::E2EMonitor& e2e() const noexcept { return rx_; }
  /// The driver's counters (garbage it dropped: rx_malformed, rx_unsupported).
  const mic::bus::DriverStats& bus_stats() const noexcept { return bus_.stats(); }
  const Output<S>& output() const noexcept { return out_; }
  const DurationHistogram& lateness() const noexcept { return lateness_; }
  const DurationHistogram& execution() const noexcept { return execution_; }
  const DurationHistogram& sync_latency() const noexcept { return sync_latency_; }
  std::int8_t lcm_reason() const noexcept { return lcm_reason_; }
  /// The first sensor set came from a plant already under way (plant time > 0): a restart.
  bool joined_running_plant() const noexcept { return joined_; }
  /// Re-anchorings of the desired trajectory (a restart, recoveries).
  std::uint32_t trajectory_anchors() const noexcept { return ctl_.anchors(); }
  /// The control law the controller evaluates ([controller] law).
  mic::Law law() const noexcept { return ctl_.law_kind(); }

 private:
  static constexpr bool is_sensor(std::uint32_t id) noexcept {
    return id == db::sensor_nav::kId || id == db::sensor_arms::kId;
  }

  void send_sync(std::uint32_t cyc32) noexcept {
    mic::bus::Frame f;
    const mic_sync_t sync = make_sync(cyc32, to_node_state(ctl_.mode()), cfg_.lockstep, cfg_.period_s);
    mic::bus::pack_frame(f, db::sync::kId, sync, mic_sync_pack, tx_);
    send(f);
  }

  void send(const mic::bus::Frame& f) noexcept {
    if (bus_.send(f) != mic::bus::Status::kOk) {
      ++counters_.tx_errors;
      faults_ |= kFaultBusError;
    }
  }

  /// The object angle as a continuous function of time: the measured angle (which a sensor
  /// may report wrapped into (-pi, pi]) plus the multiple of 2 pi closest to the previous
  /// value. The first value is taken as it is.
  void unwrap_object_angle() noexcept {
    S& a = meas_.object_pose[2];
    if (have_object_angle_) a = object_angle_ + wrap_angle(a - object_angle_);
    object_angle_ = a;
    have_object_angle_ = true;
  }

  void fill_health(const CycleInput& in, NodeState state, std::uint32_t faults, bool lost,
                   mic_lcm::node_health_t& h) const noexcept {
    const auto& ds = bus_.stats();
    h.utime = static_cast<std::int64_t>(std::llround(in.t_s * 1e6));
    h.node = mic_lcm::node_health_t::NODE_CONTROLLER;
    h.state = static_cast<std::int8_t>(state);
    h.transport = cfg_.transport;
    h.fault_bits = static_cast<std::int32_t>(faults);
    h.frames_tx = static_cast<std::int64_t>(ds.tx_frames);
    h.frames_rx = static_cast<std::int64_t>(ds.rx_frames);
    h.frames_rejected = static_cast<std::int64_t>(rx_.total_rejected());
    h.tx_errors = static_cast<std::int64_t>(ds.tx_errors);
    // No heartbeat within the timeout: peer state reported as none (-1) with the age kept.
    h.peer_state = (have_peer_ && !lost) ? peer_state_ : std::int8_t{-1};
    h.peer_heartbeat_age_s = peer_age_s(in.t_s);
    h.bus_load_percent = -1.0;
    h.telemetry_published = 0;  // overwritten by the Publisher
    h.telemetry_overflows = 0;
    h.telemetry_errors = 0;
  }

  void fill_record(const CycleInput& in, const CycleResult& res, std::int64_t lateness, std::int64_t exec,
                   std::int64_t sync_lat, std::int16_t received, std::uint32_t sample_time_raw,
                   telemetry::CycleRecord& rec) const noexcept {
    using mic::bus::E2EResult;
    const auto d = [](S v) { return static_cast<double>(v); };
    auto& st = rec.status;
    const std::int64_t utime = static_cast<std::int64_t>(std::llround(in.t_s * 1e6));
    st.utime = utime;
    st.cycle = static_cast<std::int64_t>(in.k);
    // SampleTime_s has a 1 us quantum: the raw value is the plant time in us.
    st.sensor_plant_utime = res.complete ? static_cast<std::int64_t>(sample_time_raw) : -1;
    st.mode = to_lcm_mode(out_.mode);
    st.mode_reason = lcm_reason_;
    st.missed_sensor_cycles = static_cast<std::int16_t>(std::min<std::uint32_t>(out_.missed_cycles, 32767u));
    const auto& law = ctl_.law();
    const auto& des = ctl_.desired();
    for (int i = 0; i < 2; ++i) {
      const auto u = static_cast<std::size_t>(i);
      st.object_position_m[i] = d(meas_.object_pose[u]);
      st.object_desired_m[i] = d(out_.object_desired_m[u]);
      st.object_error_m[i] = d(out_.object_error_m[u]);
      st.object_error_rate_m_per_s[i] = d(law.e_dot(i));
      st.base_position_m[i] = d(meas_.base_pose[u]);
      st.base_desired_position_m[i] = des.xt.size() > i ? d(des.xt(i)) : 0.0;
      st.contact_force_est_N[i] = d(out_.contact_force_est[u]);
      st.base_force_cmd_N[i] = d(out_.base_force_body_N[u]);
    }
    // the record's arrays have the robot's sizes (size_record at start-up): elements only
    for (int i = 0; i < st.n_ee; ++i) {
      for (int c = 0; c < 2; ++c) {
        const auto e = static_cast<std::size_t>(2 * i + c);
        const auto ui = static_cast<std::size_t>(i), uc = static_cast<std::size_t>(c);
        st.ee_force_measured_N[ui][uc] = d(out_.ee_force_measured_N[e]);
        st.ee_force_required_N[ui][uc] = d(out_.ee_force_required_N[e]);
      }
    }
    st.object_angle_rad = d(meas_.object_pose[2]);
    // continuous (the angle is unwrapped on reception): no jump of 2 pi when it passes +-pi
    st.object_angle_error_rad = d(ctl_.trajectory().object_angle - meas_.object_pose[2]);
    st.base_angle_rad = d(meas_.base_pose[2]);
    st.base_desired_angle_rad = d(ctl_.trajectory().base_angle);
    for (int i = 0; i < st.n_task; ++i) {
      const auto u = static_cast<std::size_t>(i);
      st.task_error[u] = d(out_.task_error[u]);
      st.task_error_rate[u] = d(out_.task_error_rate[u]);
    }
    st.contact_torque_est_Nm = d(out_.contact_force_est[2]);
    st.base_torque_cmd_Nm = d(out_.base_torque_Nm);
    for (int j = 0; j < st.n_joints; ++j) {
      const auto u = static_cast<std::size_t>(j);
      st.joint_torque_cmd_Nm[u] = d(out_.joint_torque_Nm[u]);
    }
    st.saturation_mask = static_cast<std::int16_t>(out_.saturated & 0x7fffu);
    const auto& gov = ctl_.governor();
    st.governor_active = gov.active ? 1 : 0;
    st.governor_bound_N = d(gov.bound_N);
    st.governor_inertia_factor = d(gov.inertia);
    st.governor_scale = d(gov.scale);

    auto& tt = rec.timing;
    tt.utime = utime;
    tt.cycle = static_cast<std::int64_t>(in.k);
    tt.period_ns = saturate_ns(period_ns_);
    tt.wake_lateness_ns = saturate_ns(lateness);
    tt.execution_ns = saturate_ns(exec);
    tt.sync_to_last_sensor_ns = saturate_ns(sync_lat);
    tt.sensor_frames_expected = 2;
    tt.sensor_frames_received = received;
    tt.overrun = res.overrun;
    tt.overruns_total = static_cast<std::int64_t>(counters_.overruns);
    tt.sensor_timeouts_total = static_cast<std::int64_t>(counters_.sensor_timeouts);
    tt.stale_frames_total = static_cast<std::int64_t>(rx_.total(E2EResult::kStale));
    tt.e2e_crc_errors_total = static_cast<std::int64_t>(rx_.total(E2EResult::kBadCrc));
    tt.e2e_counter_repeated_total = static_cast<std::int64_t>(rx_.total(E2EResult::kRepeated));
    tt.e2e_counter_gap_total = static_cast<std::int64_t>(rx_.total_gap());
    tt.not_receiver_total = static_cast<std::int64_t>(rx_.total(E2EResult::kNotReceiver));
    tt.e2e_length_errors_total = static_cast<std::int64_t>(rx_.total(E2EResult::kWrongLength));
    tt.unknown_id_total = static_cast<std::int64_t>(rx_.total(E2EResult::kUnknownId));
    tt.bus_malformed_total = static_cast<std::int64_t>(bus_.stats().rx_malformed);
    tt.bus_auth_failed_total = static_cast<std::int64_t>(bus_.stats().rx_auth_failed);
    tt.bus_unsupported_total = static_cast<std::int64_t>(bus_.stats().rx_unsupported);
    tt.telemetry_overflows_total = static_cast<std::int64_t>(in.telemetry_overflows);
  }

  mic::bus::Driver& bus_;
  Controller<S>& ctl_;
  CycleConfig cfg_;
  MonotonicClock now_;
  Seqlock<StatusSnapshot>* snapshot_;
  std::int64_t period_ns_ = 0, deadline_ns_ = 0, lockstep_timeout_ns_ = 0;

  mic::bus::E2EProtector tx_;
  mic::bus::E2EMonitor rx_{db::Node::kController};
  Measurements<S> meas_{};
  Output<S> out_{};
  std::int8_t lcm_reason_ = mic_lcm::controller_status_t::REASON_STARTUP;
  bool recovering_ = false;
  bool have_object_angle_ = false;
  S object_angle_ = S(0);  ///< last unwrapped object angle (rad)
  std::uint32_t faults_ = 0;
  std::uint64_t last_overflows_ = 0;
  bool have_peer_ = false;
  bool was_lost_ = false;
  bool seen_set_ = false, joined_ = false;
  std::uint32_t cycle_offset_ = 0;  ///< bus Cycle = k + this (a rejoin moves it on)
  std::uint64_t drained_at_exit_ = 0;
  std::int8_t peer_state_ = -1;
  double last_peer_t_s_ = 0.0;
  CycleCounters counters_{};
  DurationHistogram lateness_, execution_, sync_latency_;
};

}  // namespace mic::app

// A scripted fake plant behind the Driver seam: answers each SYNC it is sent
// with SENSOR_NAV + SENSOR_ARMS of a fixed state, as the script for that
// cycle says (fresh, nothing, stale, a corrupted CRC, ...), and a HB_PLANT on
// cycles k % 100 == 0. Fixed-size storage (no heap after construction), so the
// no-allocation test can run the cycle against it. receive() never waits: an
// empty queue is an immediate timeout.
#pragma once

#include <array>
#include <functional>

#include "mic/app/frames.hpp"
#include "mic/bus/codec.hpp"
#include "mic/bus/driver.hpp"
#include "mic/config.hpp"

namespace mic::app::test {

enum class Answer { kFresh, kNothing, kStale, kBadCrcNav, kNavOnly, kNoHeartbeat };

struct PlantState {
  std::array<double, 3> base_pose{}, base_rate{}, object_pose{}, object_rate{};
  std::array<double, kBusJoints> joint_angle{}, joint_rate{};
  std::array<std::array<double, 3>, kBusManipulators> ee_force{};

  /// The scenario's start: desired base/object start, initial joint angles.
  static PlantState from(const ControllerConfig& c) {
    PlantState s;
    s.base_pose = {c.base_start_m[0], c.base_start_m[1], c.base_initial_angle_rad};
    s.object_pose = {c.object_start_m[0], c.object_start_m[1], c.object_initial_angle_rad};
    int j = 0;
    for (int a = 0; a < c.n_appendages; ++a)
      for (int i = 0; i < c.appendage[static_cast<std::size_t>(a)].n_joints && j < kBusJoints; ++i)
        s.joint_angle[static_cast<std::size_t>(j++)] =
            c.appendage[static_cast<std::size_t>(a)].initial_joint_angle_rad[static_cast<std::size_t>(i)];
    return s;
  }
};

class FakePlant final : public mic::bus::Driver {
 public:
  static constexpr std::size_t kQueue = 64;
  static constexpr std::size_t kLog = 4096;

  explicit FakePlant(const PlantState& s, double period_s) : state_(s), period_s_(period_s) {}

  std::function<Answer(std::uint32_t)> script = [](std::uint32_t) { return Answer::kFresh; };
  /// When not 0: the LastCycle its heartbeats report (a plant whose sequence stands further on).
  std::uint32_t last_cycle_override = 0;

  mic::bus::Status send(const mic::bus::Frame& f) noexcept override {
    ++stats_.tx_frames;
    log_[log_n_++ % kLog] = f;
    if (f.id == db::sync::kId && plant_rx_.check(f) == mic::bus::E2EResult::kOk) {
      mic_sync_t s{};
      mic_sync_unpack(&s, f.data.data(), f.len);
      on_sync(s.cycle);
    }
    return mic::bus::Status::kOk;
  }

  mic::bus::Status receive(mic::bus::Frame& out, std::int64_t) noexcept override {
    if (head_ == tail_) return mic::bus::Status::kTimeout;
    out = queue_[head_++ % kQueue];
    out.rx_time_ns = mic::bus::monotonic_ns();
    ++stats_.rx_frames;
    return mic::bus::Status::kOk;
  }

  const mic::bus::DriverStats& stats() const noexcept override { return stats_; }
  const char* name() const noexcept override { return "fake"; }
  int rx_fd() const noexcept override { return -1; }

  /// Frames the controller sent, in order (the last kLog).
  std::size_t sent_count() const { return log_n_; }
  const mic::bus::Frame& sent(std::size_t i) const { return log_[i % kLog]; }
  std::uint64_t syncs_seen() const { return syncs_; }
  /// What a real driver does with garbage on the wire: count it, return nothing.
  void drop_garbage(std::uint64_t malformed, std::uint64_t unsupported) {
    stats_.rx_malformed += malformed;
    stats_.rx_unsupported += unsupported;
  }

  PlantState state_;

 private:
  void on_sync(std::uint32_t cycle) noexcept {
    ++syncs_;
    const Answer a = script(cycle);
    const double t = static_cast<double>(cycle) * period_s_;
    if (a == Answer::kFresh || a == Answer::kNavOnly || a == Answer::kNoHeartbeat) {
      push(nav(cycle, t));
      if (a != Answer::kNavOnly) push(arms(cycle, t));
    } else if (a == Answer::kStale) {
      push(nav(cycle - 1, t));
      push(arms(cycle - 1, t));
    } else if (a == Answer::kBadCrcNav) {
      mic::bus::Frame f = nav(cycle, t);
      f.data[10] ^= 0x01;  // a bit flip on the wire, after the sender's CRC
      push(f);
      push(arms(cycle, t));
    }
    if (cycle % 100 == 0 && a != Answer::kNothing && a != Answer::kNoHeartbeat) {
      mic_hb_plant_t h{};
      h.state = 1;
      h.last_cycle = last_cycle_override != 0 ? last_cycle_override : cycle;  // the SYNC it answered
      mic::bus::Frame f;
      mic::bus::pack_frame(f, db::hb_plant::kId, h, mic_hb_plant_pack, tx_);
      push(f);
    }
  }

  void push(const mic::bus::Frame& f) noexcept { queue_[tail_++ % kQueue] = f; }

// The state's members carry the core's names, so the controller's MicField table places them.
#define MIC_FAKE_ENCODE(ns, field, Name, group, index) m.field = mic_##ns##_##field##_encode(MIC_APP_MEAS_##group(s, index));

  mic::bus::Frame nav(std::uint32_t cycle, double t) noexcept {
    mic_sensor_nav_t m{};
    m.cycle = cycle;
    m.sample_time_s = mic_sensor_nav_sample_time_s_encode(t);
    const auto& s = state_;
    MIC_CAN_FIELDS_SENSOR_NAV(MIC_FAKE_ENCODE)
    mic::bus::Frame f;
    mic::bus::pack_frame(f, db::sensor_nav::kId, m, mic_sensor_nav_pack, tx_);
    return f;
  }

  mic::bus::Frame arms(std::uint32_t cycle, double t) noexcept {
    mic_sensor_arms_t m{};
    m.cycle = cycle;
    (void)t;  // the sample time travels in SENSOR_NAV only
    const auto& s = state_;
    MIC_CAN_FIELDS_SENSOR_ARMS(MIC_FAKE_ENCODE)
    mic::bus::Frame f;
    mic::bus::pack_frame(f, db::sensor_arms::kId, m, mic_sensor_arms_pack, tx_);
    return f;
  }

#undef MIC_FAKE_ENCODE

  double period_s_;
  mic::bus::E2EProtector tx_;
  mic::bus::E2EMonitor plant_rx_;
  std::array<mic::bus::Frame, kQueue> queue_{};
  std::size_t head_ = 0, tail_ = 0;
  std::array<mic::bus::Frame, kLog> log_{};
  std::size_t log_n_ = 0;
  std::uint64_t syncs_ = 0;
  mic::bus::DriverStats stats_{};
};

}  // namespace mic::app::test

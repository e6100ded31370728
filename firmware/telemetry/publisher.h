// Telemetry publisher of the controller: the control task hands fixed-size
// records to lock-free queues (try_push: no blocking, no allocation, no
// system call); a lower-priority thread owned by the Publisher pops them and
// publishes them with liblcm on the channels of lcm_types/channels.txt.
//
// Use (controller application):
//   mic::telemetry::Publisher telemetry({/*lcm_url=*/mic_lcm::kDefaultUrl});
//   if (!telemetry.start()) { fprintf(stderr, "%s\n", telemetry.error()); return 1; }  // start-up
//   ...every cycle, in the control task:
//   mic::telemetry::CycleRecord& r = ...;       // fill status and timing
//   r.timing.telemetry_overflows_total = telemetry.overflows();
//   telemetry.try_push(r);                      // false = dropped, counted
//   ...a few times per second: telemetry.try_push(health);
//   telemetry.stop();                           // at shutdown: drains, joins
//
// Threads: exactly one thread (the control task) may call try_push; start()
// and stop() belong to the thread that owns the Publisher. The publishing
// thread is set to SCHED_OTHER explicitly (a thread created by a SCHED_FIFO
// task would otherwise inherit the real-time policy and compete with it).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>

#include "mic_lcm/controller_status_t.hpp"
#include "mic_lcm_channels.h"  // generated from lcm_types/channels.txt: kDefaultUrl
#include "mic_lcm/node_health_t.hpp"
#include "mic_lcm/task_timing_t.hpp"
#include "spsc_queue.h"

namespace lcm {
class LCM;
}

namespace mic::telemetry {

// The per-cycle telemetry of the controller: published as two LCM messages,
// MIC_CONTROLLER_STATUS and MIC_TASK_TIMING (same utime and cycle).
struct CycleRecord {
  mic_lcm::controller_status_t status;
  mic_lcm::task_timing_t timing;
};

struct PublisherConfig {
  // LCM URL: default group/port of LCM with ttl=0 (never leaves the host).
  // "file:///path/x.lcmlog?mode=w" writes a log directly (tests).
  std::string lcm_url = mic_lcm::kDefaultUrl;   // lcm_types/channels.txt
  // Sleep of the publishing thread when both queues are empty: 2 ms holds 2 cycle records at
  // 1 kHz (8 at 4 kHz) and wakes 500 times a second (500 us woke 2000: a cost on two host cores
  // and in user-mode Linux's one vCPU, where each wake-up is a host context switch).
  std::chrono::microseconds poll_period{2000};
  // Channel for node_health_t records (the plant uses MIC_HEALTH_PLANT).
  std::string health_channel = "MIC_HEALTH_CONTROLLER";
};

class Publisher {
 public:
  // 1024 cycle records = 1.02 s of telemetry at 1 kHz before a drop.
  static constexpr std::size_t kCycleQueueCapacity = 1024;
  static constexpr std::size_t kHealthQueueCapacity = 16;

  explicit Publisher(PublisherConfig config = {});
  ~Publisher();  // stop()
  Publisher(const Publisher&) = delete;
  Publisher& operator=(const Publisher&) = delete;

  // Start-up: opens LCM and starts the publishing thread. false (with error())
  // when LCM cannot be opened (e.g. no multicast route) or already started.
  // proto: a record with the robot's array sizes (sized.h), which every record pushed
  // later has; the queue's slots are sized from it, so a push never allocates.
  bool start(const CycleRecord& proto = CycleRecord{});
  // Publishes what is still queued, then joins the thread. Idempotent.
  void stop();
  const char* error() const noexcept { return error_.c_str(); }

  // Control task only (single producer). Never blocks or allocates; false
  // when the queue is full (record dropped and counted in overflows()).
  bool try_push(const CycleRecord& record) noexcept { return cycle_queue_.try_push(record); }
  // Its node_health_t fields telemetry_published/_overflows/_errors are
  // overwritten with this Publisher's counters when published.
  bool try_push(const mic_lcm::node_health_t& health) noexcept {
    return health_queue_.try_push(health);
  }

  // Any thread.
  std::uint64_t overflows() const noexcept {
    return cycle_queue_.overflows() + health_queue_.overflows();
  }
  std::uint64_t published() const noexcept { return published_.load(std::memory_order_relaxed); }
  std::uint64_t publish_errors() const noexcept { return errors_.load(std::memory_order_relaxed); }
  bool running() const noexcept { return running_.load(std::memory_order_acquire); }

 private:
  void run() noexcept;
  void drain() noexcept;
  template <typename Msg>
  void publish(const std::string& channel, const Msg& msg) noexcept;

  PublisherConfig config_;
  std::string error_;
  std::string status_channel_;
  std::string timing_channel_;
  std::unique_ptr<lcm::LCM> lcm_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> stop_requested_{false};
  std::atomic<std::uint64_t> published_{0};
  std::atomic<std::uint64_t> errors_{0};
  SpscQueue<CycleRecord, kCycleQueueCapacity> cycle_queue_;
  SpscQueue<mic_lcm::node_health_t, kHealthQueueCapacity> health_queue_;
  CycleRecord popped_cycle_{};
  mic_lcm::node_health_t popped_health_{};
  // Encode buffer of the publishing thread (largest message: controller status).
  alignas(8) std::uint8_t encode_buffer_[4096];
};

}  // namespace mic::telemetry

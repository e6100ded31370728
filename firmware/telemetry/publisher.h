// Telemetry publisher of both real-time nodes: the node's loop hands records to lock-free queues
// (try_push: no blocking, no allocation, no system call); a lower-priority thread owned by the
// publisher pops them and publishes them with liblcm on the channels of lcm_types/channels.txt.
// One implementation, two record types:
//   - mic_controller: Publisher = RecordPublisher<CycleRecord, ...>: per cycle MIC_CONTROLLER_STATUS
//     and MIC_TASK_TIMING, and MIC_HEALTH_CONTROLLER;
//   - mic_plant: TruthPublisher = RecordPublisher<plant_truth_t, ...>: MIC_PLANT_TRUTH per SYNC,
//     and MIC_HEALTH_PLANT.
//
// Use (controller application):
//   mic::telemetry::Publisher telemetry({/*lcm_url=*/mic_lcm::kDefaultUrl});
//   mic::telemetry::CycleRecord r;  size_record(r);             // the robot's array sizes
//   if (!telemetry.start(r)) { fprintf(stderr, "%s\n", telemetry.error()); return 1; }  // start-up
//   ...every cycle, in the control task:
//   fill r; telemetry.try_push(r);              // false = dropped, counted
//   ...a few times per second: telemetry.try_push(health);
//   telemetry.stop();                           // at shutdown: drains, joins
//
// Threads: exactly one thread (the node's loop) may call try_push; start() and stop() belong to
// the thread that owns the publisher. The publishing thread is set to SCHED_OTHER explicitly (a
// thread created by a SCHED_FIFO task would otherwise inherit the real-time policy and compete
// with it). Each message is encoded into the publisher's own buffer and handed to liblcm as bytes.
#pragma once

#include <pthread.h>
#include <sched.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <lcm/lcm-cpp.hpp>
#include <memory>
#include <string>
#include <thread>

#include "mic_lcm/controller_status_t.hpp"
#include "mic_lcm/node_health_t.hpp"
#include "mic_lcm/plant_truth_t.hpp"
#include "mic_lcm/task_timing_t.hpp"
#include "mic_lcm_channels.h"  // generated from lcm_types/channels.txt: kDefaultUrl, channel names
#include "spsc_queue.h"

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
  // Sleep of the publishing thread between passes over the queues: 2 ms holds 2 cycle records at
  // 1 kHz (8 at 4 kHz) and wakes 500 times a second (500 us woke 2000: a cost on two host cores and
  // in user-mode Linux's one vCPU, where each wake-up is a host context switch).
  std::chrono::microseconds poll_period{2000};
  // Channel of the node_health_t records (the controller's; the plant's is MIC_HEALTH_PLANT).
  std::string health_channel = mic_lcm::channels::kMIC_HEALTH_CONTROLLER;
};

/// The queues, the publishing thread and its counters, for records of type Record, each published
/// by Emit (on the publishing thread: `Emit{}(publisher, record)` calls publisher.publish for each
/// of the record's messages), plus node_health_t records on config.health_channel.
template <typename Record, std::size_t kRecordQueue, typename Emit>
class RecordPublisher {
 public:
  static constexpr std::size_t kCycleQueueCapacity = kRecordQueue;
  static constexpr std::size_t kHealthQueueCapacity = 16;

  explicit RecordPublisher(PublisherConfig config = {}) : config_(std::move(config)) {}
  ~RecordPublisher() { stop(); }
  RecordPublisher(const RecordPublisher&) = delete;
  RecordPublisher& operator=(const RecordPublisher&) = delete;

  // Start-up: opens LCM and starts the publishing thread. false (with error()) when LCM cannot be
  // opened (e.g. no multicast route), a message would not fit the encode buffer, or already
  // started. proto: a record with the robot's array sizes (sized.h), which every record pushed
  // later has; the queue's slots are sized from it, so a push never allocates.
  bool start(const Record& proto = Record{}) {
    if (thread_.joinable()) {
      error_ = "telemetry: publisher already started";
      return false;
    }
    const int sizes[] = {Emit::encoded_size(proto), mic_lcm::node_health_t{}.getEncodedSize()};
    for (int s : sizes) {
      if (s < 0 || static_cast<std::size_t>(s) > sizeof(encode_buffer_)) {
        error_ = "telemetry: encode buffer smaller than a message (" + std::to_string(s) + " B)";
        return false;
      }
    }
    lcm_ = std::make_unique<lcm::LCM>(config_.lcm_url);
    if (!lcm_->good()) {
      error_ = "telemetry: cannot open LCM at '" + config_.lcm_url +
               "' (udpm needs a multicast route: run it inside tools/netns-run; firmware/telemetry/README.md)";
      lcm_.reset();
      return false;
    }
    // the robot-sized arrays of every queued record and of the popped one: sized once, here
    queue_.fill(proto);
    popped_ = proto;
    stop_requested_.store(false, std::memory_order_release);
    running_.store(true, std::memory_order_release);
    thread_ = std::thread([this] { run(); });
    return true;
  }

  // Publishes what is still queued, then joins the thread. Idempotent.
  void stop() {
    if (!thread_.joinable()) return;
    stop_requested_.store(true, std::memory_order_release);
    thread_.join();
    running_.store(false, std::memory_order_release);
    if (overflows() != 0) {
      std::fprintf(stderr, "telemetry: %llu records dropped (queue full), %llu published\n",
                   static_cast<unsigned long long>(overflows()), static_cast<unsigned long long>(published()));
    }
    lcm_.reset();
  }
  const char* error() const noexcept { return error_.c_str(); }

  // The node's loop only (single producer). Never blocks or allocates; false when the queue is
  // full (record dropped and counted in overflows()).
  bool try_push(const Record& record) noexcept { return queue_.try_push(record); }
  // Its node_health_t fields telemetry_published/_overflows/_errors are overwritten with this
  // publisher's counters when published.
  bool try_push(const mic_lcm::node_health_t& health) noexcept { return health_queue_.try_push(health); }

  // Any thread.
  std::uint64_t overflows() const noexcept { return queue_.overflows() + health_queue_.overflows(); }
  std::uint64_t published() const noexcept { return published_.load(std::memory_order_relaxed); }
  std::uint64_t publish_errors() const noexcept { return errors_.load(std::memory_order_relaxed); }
  bool running() const noexcept { return running_.load(std::memory_order_acquire); }

  // The publishing thread only (Emit): encode `msg` into the buffer and publish it on `channel`.
  template <typename Msg>
  void publish(const std::string& channel, const Msg& msg) noexcept {
    const int n = msg.encode(encode_buffer_, 0, static_cast<int>(sizeof(encode_buffer_)));
    if (n < 0 || lcm_->publish(channel, encode_buffer_, static_cast<unsigned int>(n)) != 0) {
      errors_.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    published_.fetch_add(1, std::memory_order_relaxed);
  }

 private:
  void drain() noexcept {
    bool any = true;
    while (any) {
      any = false;
      // Bounded per pass so health records interleave with a full record queue.
      for (std::size_t i = 0; i < kRecordQueue && queue_.try_pop(popped_); ++i) {
        Emit{}(*this, popped_);
        any = true;
      }
      while (health_queue_.try_pop(popped_health_)) {
        popped_health_.telemetry_published = static_cast<int64_t>(published());
        popped_health_.telemetry_overflows = static_cast<int64_t>(overflows());
        popped_health_.telemetry_errors = static_cast<int64_t>(publish_errors());
        publish(config_.health_channel, popped_health_);
        any = true;
      }
    }
  }

  void run() noexcept {
    // Lower priority than the node's loop, whatever policy it was created with.
    sched_param param{};
    param.sched_priority = 0;
    pthread_setschedparam(pthread_self(), SCHED_OTHER, &param);
    pthread_setname_np(pthread_self(), "mic_telemetry");
    while (!stop_requested_.load(std::memory_order_acquire)) {
      drain();
      std::this_thread::sleep_for(config_.poll_period);
    }
    drain();  // what was pushed before stop()
  }

  PublisherConfig config_;
  std::string error_;
  std::unique_ptr<lcm::LCM> lcm_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> stop_requested_{false};
  std::atomic<std::uint64_t> published_{0};
  std::atomic<std::uint64_t> errors_{0};
  SpscQueue<Record, kRecordQueue> queue_;
  SpscQueue<mic_lcm::node_health_t, kHealthQueueCapacity> health_queue_;
  Record popped_{};
  mic_lcm::node_health_t popped_health_{};
  // Encode buffer of the publishing thread (largest message: the controller status of a robot of
  // kMaxDof coordinates is under 1 kB).
  alignas(8) std::uint8_t encode_buffer_[4096];
};

/// The controller's record: its status and timing messages.
struct CycleEmit {
  template <typename P>
  void operator()(P& p, const CycleRecord& r) const noexcept {
    static const std::string status(mic_lcm::channels::kMIC_CONTROLLER_STATUS), timing(mic_lcm::channels::kMIC_TASK_TIMING);
    p.publish(status, r.status);
    p.publish(timing, r.timing);
  }
  static int encoded_size(const CycleRecord& r) {
    const int a = r.status.getEncodedSize(), b = r.timing.getEncodedSize();
    return a > b ? a : b;
  }
};

/// The plant's record: its ground truth.
struct TruthEmit {
  template <typename P>
  void operator()(P& p, const mic_lcm::plant_truth_t& t) const noexcept {
    static const std::string truth(mic_lcm::channels::kMIC_PLANT_TRUTH);
    p.publish(truth, t);
  }
  static int encoded_size(const mic_lcm::plant_truth_t& t) { return t.getEncodedSize(); }
};

// 1024 cycle records = 1.02 s of telemetry at 1 kHz before a drop.
using Publisher = RecordPublisher<CycleRecord, 1024, CycleEmit>;
// 2048 truth records: 2 s at 1 kHz.
using TruthPublisher = RecordPublisher<mic_lcm::plant_truth_t, 2048, TruthEmit>;

}  // namespace mic::telemetry

#include "publisher.h"

#include <pthread.h>
#include <sched.h>

#include <cstdio>
#include <lcm/lcm-cpp.hpp>

#include "mic_lcm_channels.h"

namespace mic::telemetry {

Publisher::Publisher(PublisherConfig config)
    : config_(std::move(config)),
      status_channel_(mic_lcm::channels::kMIC_CONTROLLER_STATUS),
      timing_channel_(mic_lcm::channels::kMIC_TASK_TIMING) {}

Publisher::~Publisher() { stop(); }

bool Publisher::start(const CycleRecord& proto) {
  if (thread_.joinable()) {
    error_ = "telemetry: Publisher already started";
    return false;
  }
  static_assert(sizeof(encode_buffer_) >= 2048, "encode buffer");
  const int sizes[] = {proto.status.getEncodedSize(),
                       mic_lcm::task_timing_t{}.getEncodedSize(),
                       mic_lcm::node_health_t{}.getEncodedSize()};
  for (int s : sizes) {
    if (s < 0 || static_cast<std::size_t>(s) > sizeof(encode_buffer_)) {
      error_ = "telemetry: encode buffer smaller than a message (" + std::to_string(s) + " B)";
      return false;
    }
  }
  lcm_ = std::make_unique<lcm::LCM>(config_.lcm_url);
  if (!lcm_->good()) {
    error_ = "telemetry: cannot open LCM at '" + config_.lcm_url +
             "' (udpm needs a multicast route: see firmware/telemetry/README.md)";
    lcm_.reset();
    return false;
  }
  // the robot-sized arrays of every queued record and of the popped one: sized once, here
  cycle_queue_.fill(proto);
  popped_cycle_ = proto;
  stop_requested_.store(false, std::memory_order_release);
  running_.store(true, std::memory_order_release);
  thread_ = std::thread([this] { run(); });
  return true;
}

void Publisher::stop() {
  if (!thread_.joinable()) return;
  stop_requested_.store(true, std::memory_order_release);
  thread_.join();
  running_.store(false, std::memory_order_release);
  if (overflows() != 0) {
    std::fprintf(stderr, "telemetry: %llu records dropped (queue full), %llu published\n",
                 static_cast<unsigned long long>(overflows()),
                 static_cast<unsigned long long>(published()));
  }
  lcm_.reset();
}

template <typename Msg>
void Publisher::publish(const std::string& channel, const Msg& msg) noexcept {
  const int n = msg.encode(encode_buffer_, 0, static_cast<int>(sizeof(encode_buffer_)));
  if (n < 0 || lcm_->publish(channel, encode_buffer_, static_cast<unsigned int>(n)) != 0) {
    errors_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  published_.fetch_add(1, std::memory_order_relaxed);
}

void Publisher::drain() noexcept {
  bool any = true;
  while (any) {
    any = false;
    // Bounded per pass so health records interleave with a full cycle queue.
    for (std::size_t i = 0; i < kCycleQueueCapacity && cycle_queue_.try_pop(popped_cycle_); ++i) {
      publish(status_channel_, popped_cycle_.status);
      publish(timing_channel_, popped_cycle_.timing);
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

void Publisher::run() noexcept {
  // Lower priority than the control task, whatever policy it was created with.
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

}  // namespace mic::telemetry

// Real-time set-up of the calling thread, start-up only: the one set-up both real-time nodes
// (mic_controller, mic_plant) make before their loop. In order:
//  - CPU affinity (cpu >= 0): the thread runs on that CPU only;
//  - timer slack 1 ns (PR_SET_TIMERSLACK): a SCHED_OTHER thread's clock_nanosleep wakes at its
//    time instead of up to 50 us later (the kernel's default slack; SCHED_FIFO threads have none);
//  - with a priority > 0: mlockall (no page faults in the loop), SCHED_FIFO at that priority, the
//    PM QoS request cpu_dma_latency = 0 while `qos` lives (cpu_latency.hpp), and the stack the
//    loop uses touched once (its pages faulted in now).
// Every step is tried; what could not be set is reported, never fatal (an unprivileged run is a
// valid run, only a less punctual one): the node prints `failed` as a warning and both go into its
// summary. Threads created before this call (telemetry, status) keep SCHED_OTHER.
#pragma once

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>

#include <cerrno>
#include <cstddef>
#include <cstring>
#include <string>

#include "mic/rt/cpu_latency.hpp"

namespace mic::rt {

struct RealtimeRequest {
  int priority = 0;         ///< SCHED_FIFO priority; 0 = stay SCHED_OTHER (then no mlockall, no QoS)
  int cpu = -1;             ///< pin the thread to this CPU; -1 = any
  bool timer_slack = true;  ///< PR_SET_TIMERSLACK 1 ns
};

struct RealtimeSetup {
  bool pinned = false, slack = false, mlocked = false, fifo = false, idle_polling = false;
  std::string done;    ///< what was set, comma-separated ("affinity cpu 1, mlockall, SCHED_FIFO 80, ...")
  std::string failed;  ///< what could not be set, with the reason; empty when everything asked was set
};

inline RealtimeSetup setup_realtime(const RealtimeRequest& req, CpuLatencyRequest* qos) {
  RealtimeSetup r;
  const auto add = [](std::string& to, const std::string& s) { to += (to.empty() ? "" : ", ") + s; };
  if (req.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(req.cpu, &set);
    r.pinned = ::sched_setaffinity(0, sizeof set, &set) == 0;
    if (r.pinned) add(r.done, "affinity cpu " + std::to_string(req.cpu));
    else add(r.failed, "affinity cpu " + std::to_string(req.cpu) + ": " + std::strerror(errno));
  }
  if (req.timer_slack) {
    r.slack = ::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL) == 0;
    if (r.slack) add(r.done, "timer slack 1 ns");
    else add(r.failed, std::string("timer slack: ") + std::strerror(errno));
  }
  if (req.priority <= 0) return r;
  r.mlocked = ::mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
  if (r.mlocked) add(r.done, "mlockall");
  else add(r.failed, std::string("mlockall: ") + std::strerror(errno));
  sched_param sp{};
  sp.sched_priority = req.priority;
  const int e = ::pthread_setschedparam(::pthread_self(), SCHED_FIFO, &sp);
  r.fifo = e == 0;
  if (r.fifo) add(r.done, "SCHED_FIFO " + std::to_string(req.priority));
  else add(r.failed, "SCHED_FIFO " + std::to_string(req.priority) + ": " + std::strerror(e));
  if (qos != nullptr) {
    const std::string note = qos->hold(0);
    r.idle_polling = qos->held();
    add(r.idle_polling ? r.done : r.failed, note);
  }
  volatile unsigned char stack[256 * 1024];  // pre-fault the stack the loop uses
  for (std::size_t i = 0; i < sizeof stack; i += 4096) stack[i] = 0;
  return r;
}

}  // namespace mic::rt

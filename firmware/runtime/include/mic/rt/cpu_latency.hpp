// mic::rt::CpuLatencyRequest: the kernel's PM QoS request for the CPU idle states' exit latency,
// held for the life of the object (write a 32-bit value to /dev/cpu_dma_latency and keep the file
// open; closing it drops the request). 0 us keeps every idle CPU in its polling state. cyclictest
// does the same for the length of its own measurement (unless --laptop), so a real-time node
// that does not compares its wake-ups with a machine whose idle CPUs never halt. On a VM guest
// with the haltpoll cpuidle driver (this workplace's VMs) a halted vCPU is descheduled by the
// host, and the wake-up after it waits for the host.
//
// Start-up only (it opens a file); both real-time nodes (firmware/app, plant/node) hold one.
#pragma once

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <string>

namespace mic::rt {

class CpuLatencyRequest {
 public:
  CpuLatencyRequest() = default;
  CpuLatencyRequest(const CpuLatencyRequest&) = delete;
  CpuLatencyRequest& operator=(const CpuLatencyRequest&) = delete;
  ~CpuLatencyRequest() {
    if (fd_ >= 0) ::close(fd_);
  }

  /// Requests `us` microseconds; a note for the node's set-up line: "cpu_dma_latency 0 us" or
  /// "cpu_dma_latency failed: <why>" (not root, no such device).
  std::string hold(std::int32_t us = 0) {
    fd_ = ::open(kPath, O_WRONLY | O_CLOEXEC);
    if (fd_ < 0) return std::string("cpu_dma_latency failed: ") + kPath + ": " + std::strerror(errno);
    if (::write(fd_, &us, sizeof us) != static_cast<ssize_t>(sizeof us)) {
      const std::string why = std::strerror(errno);
      ::close(fd_);
      fd_ = -1;
      return std::string("cpu_dma_latency failed: write: ") + why;
    }
    return "cpu_dma_latency " + std::to_string(us) + " us";
  }
  bool held() const noexcept { return fd_ >= 0; }

  static constexpr const char* kPath = "/dev/cpu_dma_latency";

 private:
  int fd_ = -1;
};

}  // namespace mic::rt

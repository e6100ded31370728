// mic::rt::CpuLatencyRequest against the kernel's PM QoS interface: reading /dev/cpu_dma_latency
// gives the aggregate target (a 32-bit value), the minimum over every open request. While the
// request of 0 us is held the target is 0; after the object is destroyed it is what it was.
#include <fcntl.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cstdint>

#include "mic/rt/cpu_latency.hpp"

namespace {

bool read_target(std::int32_t& v) {
  const int fd = ::open(mic::rt::CpuLatencyRequest::kPath, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool ok = ::read(fd, &v, sizeof v) == static_cast<ssize_t>(sizeof v);
  ::close(fd);
  return ok;
}

TEST(CpuLatency, TheRequestHoldsZeroWhileItLivesAndIsDroppedAfter) {
  std::int32_t before = -1;
  if (!read_target(before) || ::access(mic::rt::CpuLatencyRequest::kPath, W_OK) != 0)
    GTEST_SKIP() << mic::rt::CpuLatencyRequest::kPath << " not readable and writable here (needs root)";
  if (before == 0) GTEST_SKIP() << "another process holds a 0 us request already: nothing to observe";
  {
    mic::rt::CpuLatencyRequest q;
    EXPECT_EQ(q.hold(0), "cpu_dma_latency 0 us");
    EXPECT_TRUE(q.held());
    std::int32_t during = -1;
    ASSERT_TRUE(read_target(during));
    EXPECT_EQ(during, 0);
  }
  std::int32_t after = -1;
  ASSERT_TRUE(read_target(after));
  EXPECT_EQ(after, before) << "the request lasts while its file is open, and no longer";
}

}  // namespace

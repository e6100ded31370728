#include "mic/bus/udp_multicast_driver.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>

#include "mic/bus/msgpack_wire.hpp"
#include "wait.hpp"

namespace mic::bus {

namespace {
double realtime_s() noexcept {  // python-can stamps with time.time()
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}
}  // namespace

UdpMulticastDriver::~UdpMulticastDriver() {
  if (rx_fd_ >= 0) ::close(rx_fd_);
  if (tx_fd_ >= 0) ::close(tx_fd_);
}

bool UdpMulticastDriver::open(const UdpMulticastConfig& c, char* error,
                              std::size_t error_cap) noexcept {
  std::snprintf(name_.data(), name_.size(), "udp:%s:%u", c.group, static_cast<unsigned>(c.port));
  in_addr group{};
  if (::inet_pton(AF_INET, c.group, &group) != 1 || !IN_MULTICAST(ntohl(group.s_addr))) {
    std::snprintf(error, error_cap, "%s: '%s' is not an IPv4 multicast group (224.0.0.0/4)",
                  name_.data(), c.group);
    return false;
  }
  if (c.ttl < 0 || c.ttl > 255) {
    std::snprintf(error, error_cap, "%s: ttl %d out of 0..255", name_.data(), c.ttl);
    return false;
  }
  group_ = group.s_addr;
  port_ = htons(c.port);
  auto fail = [&](const char* what) {
    std::snprintf(error, error_cap, "%s: %s: %s", name_.data(), what, std::strerror(errno));
    return false;
  };

  rx_fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (rx_fd_ < 0) return fail("socket");
  const int on = 1;
  if (::setsockopt(rx_fd_, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on) != 0) return fail("SO_REUSEADDR");
  if (::setsockopt(rx_fd_, SOL_SOCKET, SO_REUSEPORT, &on, sizeof on) != 0) return fail("SO_REUSEPORT");
  // 4 MB receive buffer (the kernel's default of ~208 kB holds ~70 ms of this bus's traffic, so a
  // reader stalled longer on a loaded machine lost frames); FORCE past rmem_max when permitted
  // (root), else as much as rmem_max allows. Not an error when refused: the default still works.
  const int rcvbuf = 4 << 20;
  if (::setsockopt(rx_fd_, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) != 0) {
    (void)::setsockopt(rx_fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  }
  sockaddr_in any{};
  any.sin_family = AF_INET;
  any.sin_addr.s_addr = htonl(INADDR_ANY);
  any.sin_port = port_;
  if (::bind(rx_fd_, reinterpret_cast<sockaddr*>(&any), sizeof any) != 0) return fail("bind rx");
  ip_mreq mreq{};
  mreq.imr_multiaddr = group;
  mreq.imr_interface.s_addr = htonl(INADDR_ANY);
  if (::setsockopt(rx_fd_, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mreq, sizeof mreq) != 0) {
    return fail("IP_ADD_MEMBERSHIP (no multicast route? see firmware/bus/README.md)");
  }

  tx_fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (tx_fd_ < 0) return fail("socket");
  const int ttl = c.ttl;
  if (::setsockopt(tx_fd_, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof ttl) != 0) return fail("IP_MULTICAST_TTL");
  if (::setsockopt(tx_fd_, IPPROTO_IP, IP_MULTICAST_LOOP, &on, sizeof on) != 0) return fail("IP_MULTICAST_LOOP");
  sockaddr_in eph{};
  eph.sin_family = AF_INET;
  eph.sin_addr.s_addr = htonl(INADDR_ANY);
  eph.sin_port = 0;
  if (::bind(tx_fd_, reinterpret_cast<sockaddr*>(&eph), sizeof eph) != 0) return fail("bind tx");
  socklen_t len = sizeof eph;
  if (::getsockname(tx_fd_, reinterpret_cast<sockaddr*>(&eph), &len) != 0) return fail("getsockname");
  tx_port_ = eph.sin_port;
  return true;
}

Status UdpMulticastDriver::send_raw(const std::uint8_t* bytes, std::size_t len) noexcept {
  sockaddr_in dst{};
  dst.sin_family = AF_INET;
  dst.sin_addr.s_addr = group_;
  dst.sin_port = port_;
  const ssize_t n = ::sendto(tx_fd_, bytes, len, 0, reinterpret_cast<sockaddr*>(&dst), sizeof dst);
  if (n != static_cast<ssize_t>(len)) {
    ++stats_.tx_errors;
    return Status::kError;
  }
  ++stats_.tx_frames;
  return Status::kOk;
}

Status UdpMulticastDriver::send(const Frame& f) noexcept {
  if (!is_valid(f)) {
    ++stats_.tx_errors;
    return Status::kInvalidFrame;
  }
  std::uint8_t buf[wire::kMaxEncodedSize];
  const std::size_t n = wire::encode_datagram(f, realtime_s(), buf, sizeof buf);
  if (n == 0) {
    ++stats_.tx_errors;
    return Status::kInvalidFrame;
  }
  return send_raw(buf, n);
}

Status UdpMulticastDriver::receive(Frame& out, std::int64_t deadline_ns) noexcept {
  for (;;) {
    sockaddr_in src{};
    socklen_t src_len = sizeof src;
    const ssize_t n = ::recvfrom(rx_fd_, rx_buf_.data(), rx_buf_.size(), MSG_DONTWAIT | MSG_TRUNC,
                                 reinterpret_cast<sockaddr*>(&src), &src_len);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) {
        if (!detail::wait_readable(rx_fd_, deadline_ns)) return Status::kTimeout;
        continue;
      }
      ++stats_.rx_errors;
      return Status::kError;
    }
    if (src.sin_port == tx_port_) {
      ++stats_.rx_own;
      continue;
    }
    if (static_cast<std::size_t>(n) > rx_buf_.size()) {  // truncated: larger than python-can reads
      ++stats_.rx_malformed;
      continue;
    }
    switch (wire::decode_datagram(rx_buf_.data(), static_cast<std::size_t>(n), out)) {
      case wire::DecodeResult::kFrame:
        out.rx_time_ns = monotonic_ns();
        ++stats_.rx_frames;
        return Status::kOk;
      case wire::DecodeResult::kUnsupported:
        ++stats_.rx_unsupported;
        break;
      case wire::DecodeResult::kMalformed:
        ++stats_.rx_malformed;
        break;
    }
  }
}

}  // namespace mic::bus

// Fuzz target: the udp_multicast wire parser (mic/bus/msgpack_wire.hpp) on
// arbitrary datagrams, the bytes any host in the multicast group can send.
//
// Properties checked (abort = finding):
//  - decode_datagram() never reads outside the buffer (ASan) and has no UB (UBSan);
//  - a datagram decoded as a frame holds an ID in range for its kind and a
//    payload of at most 64 bytes (8 classic);
//  - round trip: the frame re-encoded by encode_datagram() decodes to the same
//    ID, flags, length, payload and timestamp (the encoder and decoder agree).
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "mic/bus/msgpack_wire.hpp"

namespace wire = mic::bus::wire;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  mic::bus::Frame f;
  double ts = -1.0;
  if (wire::decode_datagram(data, size, f, &ts) != wire::DecodeResult::kFrame) return 0;
  if (f.id >= (f.extended() ? (1u << 29) : (1u << 11))) std::abort();
  if (f.len > (f.fd() ? 64u : 8u)) std::abort();
  if (!(ts >= 0.0)) std::abort();
  std::uint8_t buf[wire::kMaxEncodedSize];
  const std::size_t n = wire::encode_datagram(f, ts, buf, sizeof buf);
  if (n == 0) std::abort();
  mic::bus::Frame g;
  double ts2 = -1.0;
  if (wire::decode_datagram(buf, n, g, &ts2) != wire::DecodeResult::kFrame) std::abort();
  if (g.id != f.id || g.len != f.len || g.flags != f.flags || ts2 != ts) std::abort();
  if (std::memcmp(g.data.data(), f.data.data(), f.len) != 0) std::abort();
  return 0;
}

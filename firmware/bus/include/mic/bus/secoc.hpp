// mic::bus::SecOc / SecOcDriver: AUTOSAR-SecOC-style authentication of every frame of the DBC
// (each ends in its SecOcMac signal), behind the Driver seam.
//
// MAC = the first 8 bytes of AES-128-CMAC (OpenSSL 3, EVP_MAC "CMAC") under the sender's
// direction key over
//   data ID (2 bytes, little endian: the E2E data ID of the DBC) | CAN ID (4 bytes, LE) |
//   the payload before the SecOcMac field, i.e. every other byte (E2E CRC and counter in it).
// Keys per direction: the key file holds one 128-bit key K; each sending node's frames are
// signed with K_sender = AES-128-CMAC(K, [1]_32 | "MIC SecOC" | 0x00 | sender | [128]_32)
// (NIST SP 800-108r1, counter mode, sender = "CONTROLLER" or "PLANT"), so a MAC made in one
// direction never verifies in the other, whatever IDs a DBC reuses.
// The freshness value is the payload's Cycle or Freshness (covered by the MAC; each node's
// freshness rule accepts only the value it expects, e2e.hpp), so a captured frame cannot be
// replayed and a node that knows the DBC but not the key cannot forge one.
//
// Layering: E2E protects the frame with SecOcMac = 0, then send() writes the MAC; receive()
// verifies it, zeroes the field again and hands the frame up, where the E2E check sees exactly
// what the sender protected. A secured frame with a wrong MAC or a wrong length is counted
// (DriverStats::rx_auth_failed) and never returned. IDs not in the DBC pass through unchanged
// (the E2E check rejects them as unknown).
//
// The key: a file of 32 hexadecimal digits (16 bytes; whitespace around them ignored), a
// regular file, mode 0600 or stricter (no group/other bits), checked at start-up; errors name
// the file, never its content. Enabled by "+secoc=KEYFILE" on a bus spec (factory.hpp).
// After start-up: no heap, no exceptions (the EVP_MAC context is created once; checked in
// the tests with the allocation counter).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "mic/bus/driver.hpp"
#include "mic_can_db.hpp"  // generated from mic.dbc

namespace mic::bus {

inline constexpr std::size_t kSecOcMacBytes = 8;

/// The keyed MAC of the DBC's secured frames.
class SecOc {
 public:
  SecOc();
  ~SecOc();
  SecOc(const SecOc&) = delete;
  SecOc& operator=(const SecOc&) = delete;

  /// Reads and checks the key file; "" on success, else one line naming the file and the fault.
  std::string load_key_file(const std::string& path);
  /// The same from 16 key bytes (tests, benches).
  std::string set_key(const std::array<std::uint8_t, 16>& key);

  /// The KDF's context string of a sender's direction key ("CONTROLLER", "PLANT").
  static const char* direction_label(can::db::Node sender) noexcept;
  static constexpr const char* kKdfLabel = "MIC SecOC";

  /// Byte offset of the MAC in frames of `id`, or -1 when the DBC does not secure them.
  static int mac_offset(std::uint32_t id) noexcept;
  /// Writes the MAC of `f` into its SecOcMac field (f must have the DBC length). False when
  /// the ID is not secured or the length is wrong.
  bool sign(Frame& f) noexcept;
  /// True when the MAC in `f` is the one of its content (constant-time compare).
  bool verify(const Frame& f) noexcept;

 private:
  bool mac(const Frame& f, int offset, std::uint8_t* out) noexcept;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Driver decorator: signs what it sends, verifies what it receives (see the header comment).
class SecOcDriver final : public Driver {
 public:
  SecOcDriver(std::unique_ptr<Driver> inner, std::unique_ptr<SecOc> secoc);
  Status send(const Frame& frame) noexcept override;
  Status receive(Frame& out, std::int64_t deadline_ns) noexcept override;
  const DriverStats& stats() const noexcept override;
  const char* name() const noexcept override { return name_.c_str(); }
  int rx_fd() const noexcept override { return inner_->rx_fd(); }

 private:
  std::unique_ptr<Driver> inner_;
  std::unique_ptr<SecOc> secoc_;
  std::string name_;
  std::uint64_t auth_failed_ = 0;
  mutable DriverStats stats_{};
};

}  // namespace mic::bus

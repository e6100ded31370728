// SecOc / SecOcDriver (secoc.hpp). Properties:
// - the MAC is AES-128-CMAC (RFC 4493 test vector through the same OpenSSL call path);
// - every frame of the DBC is secured, its MAC in its last 8 bytes;
// - the MAC is computed under the sender's direction key (SP 800-108r1 counter-mode KDF, CMAC);
// - a frame signed with the key verifies; any change of any byte, of the CAN ID, of the
//   length, another key or the other direction's key makes it fail;
// - the decorator returns verified frames with the MAC field zeroed (what E2E protected) and
//   counts and drops every frame that fails;
// - the key file must be a regular 0600 file of 32 hex digits; errors name the file, never
//   the key;
// - signing and verifying allocate nothing after start-up (OpenSSL's allocation hooks).
#include "mic/bus/secoc.hpp"

#include <gtest/gtest.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <unistd.h>
#include <sys/stat.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <fstream>
#include <string>
#include <vector>

#include "mic/bus/e2e.hpp"
#include "mic/bus/factory.hpp"
#include "mic_can_db.hpp"

namespace mic::bus {
namespace {

namespace db = mic::can::db;

constexpr std::array<std::uint8_t, 16> kKey = {0x2b, 0x7e, 0x15, 0x16, 0x28, 0xae, 0xd2, 0xa6,
                                               0xab, 0xf7, 0x15, 0x88, 0x09, 0xcf, 0x4f, 0x3c};

Frame cmd_frame(std::uint32_t cycle) {
  Frame f;
  f.id = db::cmd_actuators::kId;
  f.len = db::cmd_actuators::kLength;
  f.flags = kFlagFd | kFlagBrs;
  for (std::size_t i = 3; i < 40; ++i) f.data[i] = static_cast<std::uint8_t>(i * 7 + cycle);
  f.data[4] = static_cast<std::uint8_t>(cycle);
  return f;
}

std::unique_ptr<SecOc> keyed(const std::array<std::uint8_t, 16>& k = kKey) {
  auto s = std::make_unique<SecOc>();
  EXPECT_EQ(s->set_key(k), "");
  return s;
}

TEST(SecOc, DbcSecuresEveryFrameInItsLast8Bytes) {
  for (const auto& m : db::kMessages) EXPECT_EQ(SecOc::mac_offset(m.id), m.length - 8) << m.name;
  EXPECT_EQ(SecOc::mac_offset(0x7ff), -1);
}

/// AES-128-CMAC through OpenSSL's one-shot call (independent of SecOc's context handling).
std::array<std::uint8_t, 16> cmac(const std::uint8_t* key, const std::uint8_t* msg, std::size_t n) {
  std::array<std::uint8_t, 16> out{};
  std::size_t len = 0;
  EXPECT_NE(EVP_Q_mac(nullptr, "CMAC", nullptr, "AES-128-CBC", nullptr, key, 16, msg, n, out.data(), out.size(), &len),
            nullptr);
  EXPECT_EQ(len, 16u);
  return out;
}

/// The direction key of `sender` by NIST SP 800-108r1, counter mode, written out from the standard.
std::array<std::uint8_t, 16> direction_key(const char* sender) {
  std::vector<std::uint8_t> in = {0, 0, 0, 1};
  for (const char* c = "MIC SecOC"; *c; ++c) in.push_back(static_cast<std::uint8_t>(*c));
  in.push_back(0);
  for (const char* c = sender; *c; ++c) in.push_back(static_cast<std::uint8_t>(*c));
  for (int b : {0, 0, 0, 128}) in.push_back(static_cast<std::uint8_t>(b));
  return cmac(kKey.data(), in.data(), in.size());
}

/// The MAC of a frame under `key`: CMAC over data ID | CAN ID | the bytes before the field.
std::array<std::uint8_t, 16> frame_mac(const Frame& f, std::uint16_t data_id, const std::array<std::uint8_t, 16>& key) {
  std::vector<std::uint8_t> buf = {static_cast<std::uint8_t>(data_id & 0xff), static_cast<std::uint8_t>(data_id >> 8),
                                   static_cast<std::uint8_t>(f.id & 0xff), static_cast<std::uint8_t>(f.id >> 8), 0, 0};
  buf.insert(buf.end(), f.data.begin(), f.data.begin() + (f.len - 8));
  return cmac(key.data(), buf.data(), buf.size());
}

TEST(SecOc, CmacIsRfc4493AndTheMacIsUnderTheSendersDirectionKey) {
  // RFC 4493 example 2 (16-byte message): 070a16b4 6b4d4144 f79bdd9d d04a287c
  const std::uint8_t msg[16] = {0x6b, 0xc1, 0xbe, 0xe2, 0x2e, 0x40, 0x9f, 0x96,
                                0xe9, 0x3d, 0x7e, 0x11, 0x73, 0x93, 0x17, 0x2a};
  const std::uint8_t want[16] = {0x07, 0x0a, 0x16, 0xb4, 0x6b, 0x4d, 0x41, 0x44,
                                 0xf7, 0x9b, 0xdd, 0x9d, 0xd0, 0x4a, 0x28, 0x7c};
  EXPECT_EQ(0, std::memcmp(cmac(kKey.data(), msg, sizeof msg).data(), want, 16));
  auto s = keyed();
  Frame c = cmd_frame(5);  // sent by the controller
  ASSERT_TRUE(s->sign(c));
  EXPECT_EQ(0, std::memcmp(frame_mac(c, db::cmd_actuators::kDataId, direction_key("CONTROLLER")).data(),
                           c.data.data() + 40, kSecOcMacBytes));
  Frame nav;  // sent by the plant
  nav.id = db::sensor_nav::kId;
  nav.len = db::sensor_nav::kLength;
  nav.flags = kFlagFd | kFlagBrs;
  for (std::size_t i = 0; i < 56; ++i) nav.data[i] = static_cast<std::uint8_t>(3 * i + 1);
  ASSERT_TRUE(s->sign(nav));
  EXPECT_EQ(0, std::memcmp(frame_mac(nav, db::sensor_nav::kDataId, direction_key("PLANT")).data(),
                           nav.data.data() + 56, kSecOcMacBytes));
  // a MAC made under the other direction's key does not verify
  Frame swapped = c;
  std::memcpy(swapped.data.data() + 40, frame_mac(c, db::cmd_actuators::kDataId, direction_key("PLANT")).data(), 8);
  EXPECT_FALSE(s->verify(swapped));
  // nor one under the key file's key itself
  std::memcpy(swapped.data.data() + 40, frame_mac(c, db::cmd_actuators::kDataId, kKey).data(), 8);
  EXPECT_FALSE(s->verify(swapped));
}

TEST(SecOc, EveryByteIdAndKeyMatter) {
  auto s = keyed();
  Frame f = cmd_frame(9);
  ASSERT_TRUE(s->sign(f));
  ASSERT_TRUE(s->verify(f));
  for (std::size_t i = 0; i < f.len; ++i) {  // payload, padding and MAC bytes: all covered
    for (int bit = 0; bit < 8; bit += 3) {
      Frame g = f;
      g.data[i] = static_cast<std::uint8_t>(g.data[i] ^ (1u << bit));
      EXPECT_FALSE(s->verify(g)) << "byte " << i << " bit " << bit;
    }
  }
  Frame shorter = f;
  shorter.len = 32;
  EXPECT_FALSE(s->verify(shorter));
  Frame other = f;
  other.id = db::sync::kId;  // a command's bytes presented as a SYNC
  other.len = db::sync::kLength;
  EXPECT_FALSE(s->verify(other));
  std::array<std::uint8_t, 16> k2 = kKey;
  k2[15] ^= 1;
  EXPECT_FALSE(keyed(k2)->verify(f));
}

class Script final : public Driver {
 public:
  std::deque<Frame> in;
  std::vector<Frame> sent;
  Status send(const Frame& f) noexcept override {
    sent.push_back(f);
    return Status::kOk;
  }
  Status receive(Frame& out, std::int64_t) noexcept override {
    if (in.empty()) return Status::kTimeout;
    out = in.front();
    in.pop_front();
    ++st_.rx_frames;
    return Status::kOk;
  }
  const DriverStats& stats() const noexcept override { return st_; }
  const char* name() const noexcept override { return "script"; }
  int rx_fd() const noexcept override { return -1; }

 private:
  DriverStats st_;
};

TEST(SecOcDriver, SignsOnSendVerifiesZeroesAndCountsOnReceive) {
  // sender: E2E-protected command with MAC 0 -> on the wire with the MAC
  auto tx_inner = std::make_unique<Script>();
  Script* tx_wire = tx_inner.get();
  SecOcDriver tx(std::move(tx_inner), keyed());
  E2EProtector prot;
  Frame c = cmd_frame(3);
  std::memset(c.data.data() + 40, 0, 8);
  prot.protect(c);
  const Frame protected_frame = c;
  ASSERT_EQ(tx.send(c), Status::kOk);
  Frame hb;
  ASSERT_TRUE(E2EProtector::prepare(hb, db::hb_controller::kId));
  prot.protect(hb);
  ASSERT_EQ(tx.send(hb), Status::kOk);
  ASSERT_EQ(tx_wire->sent.size(), 2u);
  EXPECT_NE(0, std::memcmp(tx_wire->sent[0].data.data() + 40, protected_frame.data.data() + 40, 8));
  EXPECT_NE(0, std::memcmp(tx_wire->sent[1].data.data() + 12, hb.data.data() + 12, 8));  // heartbeats too

  // receiver: the signed frame, a forged copy, a truncated copy, the heartbeat
  auto rx_inner = std::make_unique<Script>();
  Frame forged = tx_wire->sent[0];
  forged.data[10] ^= 0x40;
  Frame truncated = tx_wire->sent[0];
  truncated.len = 32;
  Frame unknown = tx_wire->sent[1];
  unknown.id = 0x123;  // not in the DBC: passed up, for the E2E check to reject
  rx_inner->in = {forged, tx_wire->sent[0], truncated, tx_wire->sent[1], unknown};
  SecOcDriver rx(std::move(rx_inner), keyed());
  Frame got;
  ASSERT_EQ(rx.receive(got, kPoll), Status::kOk);  // the forged one is skipped
  EXPECT_EQ(got.len, protected_frame.len);
  EXPECT_EQ(0, std::memcmp(got.data.data(), protected_frame.data.data(), got.len));  // MAC zeroed again
  E2EMonitor mon;
  EXPECT_EQ(mon.check(got), E2EResult::kOk);  // E2E sees what the sender protected
  ASSERT_EQ(rx.receive(got, kPoll), Status::kOk);  // truncated skipped, the heartbeat passes
  EXPECT_EQ(got.id, db::hb_controller::kId);
  EXPECT_EQ(0, std::memcmp(got.data.data(), hb.data.data(), hb.len));
  ASSERT_EQ(rx.receive(got, kPoll), Status::kOk);
  EXPECT_EQ(got.id, 0x123u);
  EXPECT_EQ(mon.check(got), E2EResult::kUnknownId);
  EXPECT_EQ(rx.receive(got, kPoll), Status::kTimeout);
  EXPECT_EQ(rx.stats().rx_auth_failed, 2u);
  EXPECT_EQ(rx.stats().rx_frames, 3u);
}

std::string write_key(const std::string& text, mode_t mode) {
  char tmpl[] = "/tmp/mic_secoc_key_XXXXXX";
  const int fd = mkstemp(tmpl);
  EXPECT_GE(fd, 0);
  EXPECT_EQ(write(fd, text.data(), text.size()), static_cast<ssize_t>(text.size()));
  close(fd);
  chmod(tmpl, mode);
  return tmpl;
}

TEST(SecOc, KeyFileIsCheckedAndNeverEchoed) {
  const std::string hex = "2b7e151628aed2a6abf7158809cf4f3c";
  const std::string good = write_key(hex + "\n", 0600);
  EXPECT_EQ(SecOc().load_key_file(good), "");
  const std::string open = write_key(hex, 0644);
  const std::string e1 = SecOc().load_key_file(open);
  EXPECT_NE(e1.find(open), std::string::npos);
  EXPECT_NE(e1.find("0644"), std::string::npos);
  EXPECT_EQ(e1.find(hex), std::string::npos);
  const std::string shortk = write_key(hex.substr(0, 30), 0600);
  EXPECT_NE(SecOc().load_key_file(shortk).find("32 hexadecimal digits"), std::string::npos);
  const std::string junk = write_key(hex.substr(0, 31) + "g", 0600);
  const std::string e3 = SecOc().load_key_file(junk);
  EXPECT_NE(e3.find("32 hexadecimal digits"), std::string::npos);
  EXPECT_EQ(e3.find(hex.substr(0, 31)), std::string::npos);
  EXPECT_NE(SecOc().load_key_file("/nonexistent/key").find("/nonexistent/key"), std::string::npos);
  EXPECT_NE(SecOc().load_key_file("/tmp").find("not a regular file"), std::string::npos);
  for (const auto& p : {good, open, shortk, junk}) std::remove(p.c_str());
}

TEST(SecOc, FactoryOpensWithKeyAndRejectsBadOptions) {
  const std::string good = write_key("2b7e151628aed2a6abf7158809cf4f3c", 0600);
  std::string err;
  auto d = open_driver("udp:239.74.163.9:43999+secoc=" + good, err);
  ASSERT_TRUE(d) << err;
  EXPECT_NE(std::string(d->name()).find("+secoc"), std::string::npos);
  EXPECT_FALSE(open_driver("udp+secoc=", err));
  EXPECT_NE(err.find("needs a key file"), std::string::npos);
  EXPECT_FALSE(open_driver("udp+nonsense=1", err));
  EXPECT_NE(err.find("unknown option '+nonsense=1'"), std::string::npos);
  std::remove(good.c_str());
}

// OpenSSL allocates with CRYPTO_malloc (malloc, not operator new): count through its own hooks,
// which can only be installed before its first allocation in the process (ctest runs each test
// in its own process).
std::atomic<long> g_openssl_allocs{0};
void* count_malloc(std::size_t n, const char*, int) {
  ++g_openssl_allocs;
  return std::malloc(n);
}
void* count_realloc(void* p, std::size_t n, const char*, int) {
  ++g_openssl_allocs;
  return std::realloc(p, n);
}
void count_free(void* p, const char*, int) { std::free(p); }

TEST(SecOc, SignAndVerifyDoNotAllocate) {
  if (CRYPTO_set_mem_functions(count_malloc, count_realloc, count_free) != 1)
    GTEST_SKIP() << "OpenSSL allocated before this test (run it alone: ctest -R SignAndVerifyDoNotAllocate)";
  auto s = keyed();  // start-up: allocates
  Frame f = cmd_frame(1);
  ASSERT_TRUE(s->sign(f));
  const long before = g_openssl_allocs.load();
  bool ok = true;
  for (std::uint32_t k = 0; k < 1000; ++k) {
    Frame g = cmd_frame(k);
    ok = ok && s->sign(g) && s->verify(g);
  }
  EXPECT_TRUE(ok);
  EXPECT_EQ(g_openssl_allocs.load() - before, 0) << "OpenSSL allocations per sign/verify after start-up";
  EXPECT_GT(before, 0) << "the hooks saw no allocation at all: they are not installed";
}

}  // namespace
}  // namespace mic::bus

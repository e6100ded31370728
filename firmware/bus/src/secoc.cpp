#include "mic/bus/secoc.hpp"

#include <openssl/core_names.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/params.h>
#include <sys/stat.h>

#include <cctype>
#include <cstdio>
#include <cstring>

#include "mic_can_db.hpp"  // generated from mic.dbc

namespace mic::bus {

namespace db = mic::can::db;

struct SecOc::Impl {
  EVP_MAC* mac = nullptr;
  EVP_MAC_CTX* ctx[2] = {nullptr, nullptr};  ///< index = db::Node of the sender: its direction key
  bool keyed = false;
  ~Impl() {
    EVP_MAC_CTX_free(ctx[0]);
    EVP_MAC_CTX_free(ctx[1]);
    EVP_MAC_free(mac);
  }
};

namespace {

bool init_cmac(EVP_MAC_CTX* ctx, const std::uint8_t* key) {
  char cipher[] = "AES-128-CBC";
  const OSSL_PARAM params[] = {OSSL_PARAM_construct_utf8_string(OSSL_MAC_PARAM_CIPHER, cipher, 0),
                               OSSL_PARAM_construct_end()};
  return EVP_MAC_init(ctx, key, 16, params) == 1;
}

}  // namespace

SecOc::SecOc() : impl_(std::make_unique<Impl>()) {}
SecOc::~SecOc() = default;

int SecOc::mac_offset(std::uint32_t id) noexcept {
  const int i = db::message_index(id);
  if (i < 0) return -1;
  const int off = db::kMessages[static_cast<std::size_t>(i)].mac_offset;
  return off > 0 ? off : -1;
}

const char* SecOc::direction_label(db::Node sender) noexcept {
  return sender == db::Node::kController ? "CONTROLLER" : "PLANT";
}

std::string SecOc::set_key(const std::array<std::uint8_t, 16>& key) {
  if (!impl_->mac) impl_->mac = EVP_MAC_fetch(nullptr, "CMAC", nullptr);
  if (!impl_->mac) return "OpenSSL has no CMAC (EVP_MAC_fetch failed)";
  for (auto*& c : impl_->ctx) {
    if (!c) c = EVP_MAC_CTX_new(impl_->mac);
    if (!c) return "EVP_MAC_CTX_new failed";
  }
  // The direction keys: NIST SP 800-108r1 KDF in counter mode, PRF = AES-128-CMAC under the
  // key file's key, one 128-bit block: [1]_32 || "MIC SecOC" || 0x00 || sender || [128]_32.
  for (int n = 0; n < 2; ++n) {
    const char* sender = direction_label(static_cast<db::Node>(n));
    std::uint8_t in[64];
    std::size_t len = 0;
    const std::uint8_t one[4] = {0, 0, 0, 1}, bits[4] = {0, 0, 0, 128};
    std::memcpy(in + len, one, 4), len += 4;
    std::memcpy(in + len, kKdfLabel, std::strlen(kKdfLabel)), len += std::strlen(kKdfLabel);
    in[len++] = 0;
    std::memcpy(in + len, sender, std::strlen(sender)), len += std::strlen(sender);
    std::memcpy(in + len, bits, 4), len += 4;
    std::uint8_t derived[16];
    std::size_t out = 0;
    const bool ok = init_cmac(impl_->ctx[n], key.data()) && EVP_MAC_update(impl_->ctx[n], in, len) == 1 &&
                    EVP_MAC_final(impl_->ctx[n], derived, &out, sizeof derived) == 1 && out == sizeof derived &&
                    init_cmac(impl_->ctx[n], derived);
    OPENSSL_cleanse(derived, sizeof derived);
    if (!ok) return "EVP_MAC_init (AES-128 CMAC) failed";
  }
  impl_->keyed = true;
  return "";
}

std::string SecOc::load_key_file(const std::string& path) {
  const std::string where = "SecOC key file " + path + ": ";
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return where + std::strerror(errno);
  if (!S_ISREG(st.st_mode)) return where + "not a regular file";
  if ((st.st_mode & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    return where + "mode " + mode + " gives group or others access (chmod 600)";
  }
  if (st.st_size > 256) return where + "larger than 256 bytes (expected 32 hexadecimal digits)";
  std::FILE* f = std::fopen(path.c_str(), "r");
  if (!f) return where + std::strerror(errno);
  char buf[257] = {0};
  const std::size_t n = std::fread(buf, 1, 256, f);
  std::fclose(f);
  std::array<std::uint8_t, 16> key{};
  std::size_t digits = 0;
  bool bad = false;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char c = static_cast<unsigned char>(buf[i]);
    if (std::isspace(c)) continue;
    if (!std::isxdigit(c) || digits >= 32) {
      bad = true;
      break;
    }
    const int v = std::isdigit(c) ? c - '0' : std::tolower(c) - 'a' + 10;
    key[digits / 2] = static_cast<std::uint8_t>(key[digits / 2] | (digits % 2 == 0 ? v << 4 : v));
    ++digits;
  }
  OPENSSL_cleanse(buf, sizeof buf);
  if (bad || digits != 32) {
    OPENSSL_cleanse(key.data(), key.size());
    return where + "expected exactly 32 hexadecimal digits (a 128-bit key: openssl rand -hex 16)";
  }
  std::string err = set_key(key);
  OPENSSL_cleanse(key.data(), key.size());
  return err.empty() ? err : where + err;
}

bool SecOc::mac(const Frame& f, int offset, std::uint8_t* out) noexcept {
  if (!impl_->keyed) return false;
  const int i = db::message_index(f.id);
  const auto& m = db::kMessages[static_cast<std::size_t>(i)];
  const std::uint16_t data_id = m.data_id;
  EVP_MAC_CTX* ctx = impl_->ctx[static_cast<int>(m.sender)];
  const std::uint8_t head[6] = {static_cast<std::uint8_t>(data_id & 0xffu), static_cast<std::uint8_t>(data_id >> 8),
                                static_cast<std::uint8_t>(f.id & 0xffu), static_cast<std::uint8_t>((f.id >> 8) & 0xffu),
                                static_cast<std::uint8_t>((f.id >> 16) & 0xffu),
                                static_cast<std::uint8_t>((f.id >> 24) & 0xffu)};
  std::uint8_t full[16];
  std::size_t len = 0;
  // a NULL key re-initialises the context with the key set at start-up (no allocation)
  if (EVP_MAC_init(ctx, nullptr, 0, nullptr) != 1 || EVP_MAC_update(ctx, head, sizeof head) != 1 ||
      EVP_MAC_update(ctx, f.data.data(), static_cast<std::size_t>(offset)) != 1 ||
      EVP_MAC_final(ctx, full, &len, sizeof full) != 1 || len != sizeof full)
    return false;
  std::memcpy(out, full, kSecOcMacBytes);
  return true;
}

bool SecOc::sign(Frame& f) noexcept {
  const int off = mac_offset(f.id);
  const int i = db::message_index(f.id);
  if (off < 0 || f.len != db::kMessages[static_cast<std::size_t>(i)].length) return false;
  return mac(f, off, f.data.data() + off);
}

bool SecOc::verify(const Frame& f) noexcept {
  const int off = mac_offset(f.id);
  const int i = db::message_index(f.id);
  if (off < 0 || f.extended() || f.len != db::kMessages[static_cast<std::size_t>(i)].length) return false;
  std::uint8_t want[kSecOcMacBytes];
  if (!mac(f, off, want)) return false;
  return CRYPTO_memcmp(want, f.data.data() + off, kSecOcMacBytes) == 0;
}

SecOcDriver::SecOcDriver(std::unique_ptr<Driver> inner, std::unique_ptr<SecOc> secoc)
    : inner_(std::move(inner)), secoc_(std::move(secoc)), name_(std::string(inner_->name()) + "+secoc") {}

Status SecOcDriver::send(const Frame& frame) noexcept {
  if (SecOc::mac_offset(frame.id) < 0) return inner_->send(frame);
  Frame f = frame;
  if (!secoc_->sign(f)) return inner_->send(frame);  // wrong length: the receivers' E2E rejects it
  return inner_->send(f);
}

Status SecOcDriver::receive(Frame& out, std::int64_t deadline_ns) noexcept {
  for (;;) {
    const Status s = inner_->receive(out, deadline_ns);
    if (s != Status::kOk) return s;
    const int off = SecOc::mac_offset(out.id);
    if (off < 0 || out.extended()) return s;
    if (!secoc_->verify(out)) {
      ++auth_failed_;  // forged, replayed with another content, corrupted, or truncated: never returned
      continue;
    }
    std::memset(out.data.data() + off, 0, kSecOcMacBytes);
    return s;
  }
}

const DriverStats& SecOcDriver::stats() const noexcept {
  stats_ = inner_->stats();
  stats_.rx_auth_failed = auth_failed_;
  stats_.rx_frames -= auth_failed_ <= stats_.rx_frames ? auth_failed_ : stats_.rx_frames;
  return stats_;
}

}  // namespace mic::bus

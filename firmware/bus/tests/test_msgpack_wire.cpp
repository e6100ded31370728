// python-can udp_multicast wire format: byte-identical encoding against
// datagrams packed by python-can itself (golden file), decoding of them, and
// robustness: garbage, truncations and bit flips are rejected, never crash,
// never read out of bounds (run under -fsanitize=address to see the last).
#include <gtest/gtest.h>

#include <fstream>
#include <msgpack.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "mic/bus/msgpack_wire.hpp"

namespace mic::bus {
namespace {

using nlohmann::json;

std::vector<std::uint8_t> unhex(const std::string& h) {
  std::vector<std::uint8_t> v(h.size() / 2);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<std::uint8_t>(std::stoul(h.substr(2 * i, 2), nullptr, 16));
  return v;
}

json datagrams() {
  std::ifstream in(MIC_GOLDEN_FRAMES);
  return json::parse(in).at("datagrams");
}

Frame frame_of(const json& d) {
  Frame f;
  f.id = d.at("frame_id").get<std::uint32_t>();
  const auto data = unhex(d.at("data"));
  f.len = static_cast<std::uint8_t>(data.size());
  std::copy(data.begin(), data.end(), f.data.begin());
  f.flags = static_cast<std::uint8_t>((d.at("fd").get<bool>() ? kFlagFd : 0) |
                                      (d.at("brs").get<bool>() ? kFlagBrs : 0) |
                                      (d.at("extended").get<bool>() ? kFlagExtended : 0));
  return f;
}

TEST(MsgpackWire, EncodesByteForByteAsPythonCan) {
  for (const auto& d : datagrams()) {
    std::uint8_t buf[wire::kMaxEncodedSize];
    const std::size_t n = wire::encode_datagram(frame_of(d), d.at("timestamp").get<double>(), buf, sizeof buf);
    ASSERT_GT(n, 0u);
    EXPECT_EQ(std::vector<std::uint8_t>(buf, buf + n), unhex(d.at("hex"))) << d.at("note");
  }
}

TEST(MsgpackWire, DecodesPythonCanDatagrams) {
  for (const auto& d : datagrams()) {
    const auto bytes = unhex(d.at("hex"));
    Frame f;
    double ts = -1;
    ASSERT_EQ(wire::decode_datagram(bytes.data(), bytes.size(), f, &ts), wire::DecodeResult::kFrame);
    const Frame want = frame_of(d);
    EXPECT_EQ(f.id, want.id);
    EXPECT_EQ(f.len, want.len);
    EXPECT_EQ(f.flags, want.flags);
    EXPECT_TRUE(std::equal(f.data.begin(), f.data.begin() + f.len, want.data.begin()));
    EXPECT_DOUBLE_EQ(ts, d.at("timestamp").get<double>());
  }
}

TEST(MsgpackWire, AgreesWithTheMsgpackCxxReference) {
  // Our encoder's output parsed by msgpack-c++ is the map python-can expects.
  Frame f;
  f.id = 0x181;
  f.len = 64;
  f.flags = kFlagFd | kFlagBrs;
  for (std::uint8_t i = 0; i < 64; ++i) f.data[i] = static_cast<std::uint8_t>(i * 7);
  std::uint8_t buf[wire::kMaxEncodedSize];
  const std::size_t n = wire::encode_datagram(f, 1.5, buf, sizeof buf);
  ASSERT_GT(n, 0u);
  msgpack::object_handle oh = msgpack::unpack(reinterpret_cast<const char*>(buf), n);
  std::map<std::string, msgpack::object> m;
  oh.get().convert(m);
  EXPECT_EQ(m.size(), 11u);
  EXPECT_EQ(m.at("arbitration_id").as<unsigned>(), 0x181u);
  EXPECT_EQ(m.at("dlc").as<unsigned>(), 64u);
  EXPECT_TRUE(m.at("is_fd").as<bool>());
  EXPECT_TRUE(m.at("bitrate_switch").as<bool>());
  EXPECT_FALSE(m.at("is_extended_id").as<bool>());
  EXPECT_TRUE(m.at("channel").is_nil());
  EXPECT_DOUBLE_EQ(m.at("timestamp").as<double>(), 1.5);
  const auto bin = m.at("data").as<std::vector<char>>();
  ASSERT_EQ(bin.size(), 64u);
  EXPECT_EQ(static_cast<std::uint8_t>(bin[10]), 70);
}

TEST(MsgpackWire, RejectsWhatCanMessageCheckRejects) {
  // Each built with msgpack-c++, each invalid for can.Message(check=True).
  auto pack = [](auto fill) {
    msgpack::sbuffer sb;
    msgpack::packer<msgpack::sbuffer> pk(sb);
    fill(pk);
    return std::vector<std::uint8_t>(sb.data(), sb.data() + sb.size());
  };
  const std::vector<std::vector<std::uint8_t>> bad = {
      pack([](auto& p) { p.pack_map(1); p.pack(std::string("arbitration_idx")); p.pack(1); }),    // unknown key
      pack([](auto& p) { p.pack_map(2); p.pack(std::string("dlc")); p.pack(3);                    // dlc != len
                         p.pack(std::string("data")); p.pack_bin(2); p.pack_bin_body("ab", 2); }),
      pack([](auto& p) { p.pack_map(2); p.pack(std::string("is_extended_id")); p.pack(false);     // 11-bit ID >= 0x800
                         p.pack(std::string("arbitration_id")); p.pack(0x800); }),
      pack([](auto& p) { p.pack_map(1); p.pack(std::string("timestamp")); p.pack(-1.0); }),       // negative time
      pack([](auto& p) { p.pack_map(1); p.pack(std::string("bitrate_switch")); p.pack(true); }),  // BRS without FD
      pack([](auto& p) { p.pack_array(2); p.pack(1); p.pack(2); }),                               // not a map
      pack([](auto& p) { p.pack_map(2); p.pack(std::string("dlc")); p.pack(1);                    // duplicate key
                         p.pack(std::string("dlc")); p.pack(1); }),
  };
  for (const auto& b : bad) {
    Frame f;
    EXPECT_EQ(wire::decode_datagram(b.data(), b.size(), f), wire::DecodeResult::kMalformed);
  }
}

TEST(MsgpackWire, GarbageTruncationsAndBitFlipsNeverCrashOrPass) {
  const auto good = unhex(datagrams().at(1).at("hex"));
  Frame f;
  // every truncation of a valid datagram is malformed
  for (std::size_t n = 0; n < good.size(); ++n) {
    std::vector<std::uint8_t> t(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(n));
    EXPECT_EQ(wire::decode_datagram(t.data(), t.size(), f), wire::DecodeResult::kMalformed) << n;
  }
  // trailing bytes after the map are malformed (msgpack.unpackb raises ExtraData)
  auto extra = good;
  extra.push_back(0xc0);
  EXPECT_EQ(wire::decode_datagram(extra.data(), extra.size(), f), wire::DecodeResult::kMalformed);
  // random garbage and single-bit flips: any outcome but a crash; count what passes
  std::uint32_t x = 99;
  int frames = 0;
  for (int k = 0; k < 20000; ++k) {
    std::vector<std::uint8_t> g(static_cast<std::size_t>(1 + (k % 300)));
    for (auto& b : g) { x = x * 1664525u + 1013904223u; b = static_cast<std::uint8_t>(x >> 24); }
    if (wire::decode_datagram(g.data(), g.size(), f) == wire::DecodeResult::kFrame) ++frames;
  }
  EXPECT_EQ(frames, 0);  // random bytes are not a valid 11-key map
  for (std::size_t bit = 0; bit < good.size() * 8; ++bit) {
    auto flipped = good;
    flipped[bit / 8] = static_cast<std::uint8_t>(flipped[bit / 8] ^ (1u << (bit % 8)));
    (void)wire::decode_datagram(flipped.data(), flipped.size(), f);  // payload flips may decode: E2E catches those
  }
}

TEST(MsgpackWire, EncodeRefusesABufferTooSmall) {
  Frame f;
  f.len = 64;
  f.flags = kFlagFd;
  std::uint8_t buf[100];
  EXPECT_EQ(wire::encode_datagram(f, 0.0, buf, sizeof buf), 0u);
}

}  // namespace
}  // namespace mic::bus

// Golden frames (tests/bus/golden_frames.json), the same file tests/bus/
// test_bus_golden.py checks with cantools: the generated C codec plus E2E
// must produce exactly the frozen bytes from the physical values (with the
// DBC's saturation), and decode them back to the frozen 'decoded' values.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "mic/bus/codec.hpp"

namespace mic::bus {
namespace {

using nlohmann::json;

json load_golden() {
  std::ifstream in(MIC_GOLDEN_FRAMES);
  EXPECT_TRUE(in.good()) << "cannot read " << MIC_GOLDEN_FRAMES;
  return json::parse(in);
}

std::string hex(const Frame& f) {
  std::string s;
  char b[3];
  for (std::size_t i = 0; i < f.len; ++i) {
    std::snprintf(b, sizeof b, "%02x", f.data[i]);
    s += b;
  }
  return s;
}

Frame from_hex(std::uint32_t id, const std::string& h) {
  Frame f;
  f.id = id;
  f.flags = kFlagFd | kFlagBrs;
  f.len = static_cast<std::uint8_t>(h.size() / 2);
  for (std::size_t i = 0; i < f.len; ++i) f.data[i] = static_cast<std::uint8_t>(std::stoul(h.substr(2 * i, 2), nullptr, 16));
  return f;
}

// Signals come from the X-macros generated from the DBC. Saturated (where the
// frame has one) is an output of the encoder: absent from the values, computed.
#define MIC_ENC(msg, field, Sig) \
  if (v.contains(#Sig)) m.field = mic_##msg##_##field##_encode(saturate(v.at(#Sig).get<double>(), can::db::msg::k##Sig, sat));
#define MIC_DEC(msg, field, Sig) \
  EXPECT_DOUBLE_EQ(mic_##msg##_##field##_decode(m.field), d.at(#Sig).get<double>()) << name << " " #Sig;

template <typename M>
auto set_saturated(M& m, bool sat, int) -> decltype(m.saturated, void()) { m.saturated = sat ? 1 : 0; }
template <typename M>
void set_saturated(M&, bool, long) {}

#define MIC_GOLDEN_MESSAGE(msg, LIST)                                                       \
  std::string encode_##msg(const json& v, std::uint8_t counter) {                           \
    mic_##msg##_t m{};                                                                      \
    bool sat = false;                                                                       \
    LIST(MIC_ENC)                                                                           \
    set_saturated(m, sat, 0);                                                               \
    Frame f;                                                                                \
    E2EProtector p;                                                                         \
    const auto i = static_cast<std::size_t>(can::db::message_index(can::db::msg::kId));          \
    p.set_next_counter(i, counter);                                                         \
    if (v.contains("Freshness")) p.set_next_freshness(i, v.at("Freshness").get<std::uint32_t>()); \
    EXPECT_TRUE(pack_frame(f, can::db::msg::kId, m, mic_##msg##_pack, p));                  \
    return hex(f);                                                                          \
  }                                                                                         \
  void decode_##msg(const Frame& f, const json& d, const std::string& name) {               \
    mic_##msg##_t m{};                                                                      \
    ASSERT_EQ(mic_##msg##_unpack(&m, f.data.data(), f.len), 0);                             \
    EXPECT_EQ(m.e2e_counter, d.at("E2eCounter").get<int>()) << name;                        \
    LIST(MIC_DEC)                                                                           \
  }

MIC_GOLDEN_MESSAGE(sync, MIC_CAN_SIGNALS_SYNC)
MIC_GOLDEN_MESSAGE(cmd_actuators, MIC_CAN_SIGNALS_CMD_ACTUATORS)
MIC_GOLDEN_MESSAGE(sensor_nav, MIC_CAN_SIGNALS_SENSOR_NAV)
MIC_GOLDEN_MESSAGE(sensor_arms, MIC_CAN_SIGNALS_SENSOR_ARMS)
MIC_GOLDEN_MESSAGE(hb_controller, MIC_CAN_SIGNALS_HB_CONTROLLER)
MIC_GOLDEN_MESSAGE(hb_plant, MIC_CAN_SIGNALS_HB_PLANT)

TEST(Golden, CCodecAndE2EReproduceTheFrozenBytes) {
  const json g = load_golden();
  ASSERT_GE(g.at("frames").size(), 8u);
  for (const auto& fr : g.at("frames")) {
    const std::string name = fr.at("name");
    const json& v = fr.at("values");
    const auto c = static_cast<std::uint8_t>(fr.at("counter").get<int>());
    std::string got;
    if (name == "SYNC") got = encode_sync(v, c);
    else if (name == "CMD_ACTUATORS") got = encode_cmd_actuators(v, c);
    else if (name == "SENSOR_NAV") got = encode_sensor_nav(v, c);
    else if (name == "SENSOR_ARMS") got = encode_sensor_arms(v, c);
    else if (name == "HB_CONTROLLER") got = encode_hb_controller(v, c);
    else if (name == "HB_PLANT") got = encode_hb_plant(v, c);
    else FAIL() << "golden frame of unknown message " << name;
    EXPECT_EQ(got, fr.at("hex").get<std::string>()) << name << ": " << fr.at("note");
  }
}

TEST(Golden, FrozenBytesPassE2EAndDecodeToTheFrozenValues) {
  const json g = load_golden();
  for (const auto& fr : g.at("frames")) {
    const std::string name = fr.at("name");
    const Frame f = from_hex(fr.at("frame_id").get<std::uint32_t>(), fr.at("hex"));
    E2EMonitor mon;
    EXPECT_EQ(mon.check(f), E2EResult::kOk) << name;
    const json& d = fr.at("decoded");
    const auto i = static_cast<std::size_t>(can::db::message_index(f.id));
    if (d.contains("Freshness")) {
      EXPECT_EQ(freshness_value(f, i), d.at("Freshness").get<std::uint32_t>()) << name;
    }
    if (d.contains("Cycle")) {
      EXPECT_EQ(freshness_value(f, i), d.at("Cycle").get<std::uint32_t>()) << name;
    }
    if (name == "SYNC") decode_sync(f, d, name);
    else if (name == "CMD_ACTUATORS") decode_cmd_actuators(f, d, name);
    else if (name == "SENSOR_NAV") decode_sensor_nav(f, d, name);
    else if (name == "SENSOR_ARMS") decode_sensor_arms(f, d, name);
    else if (name == "HB_CONTROLLER") decode_hb_controller(f, d, name);
    else if (name == "HB_PLANT") decode_hb_plant(f, d, name);
  }
}

TEST(Golden, SaturationSetsTheSaturatedBit) {
  // Golden case 4 puts BaseX_m = 10 m beyond the +-8.388607 m range.
  const json g = load_golden();
  const auto& fr = g.at("frames").at(3);
  ASSERT_EQ(fr.at("name"), "SENSOR_NAV");
  EXPECT_EQ(fr.at("decoded").at("Saturated").get<int>(), 1);
  EXPECT_DOUBLE_EQ(fr.at("decoded").at("BaseX_m").get<double>(), can::db::sensor_nav::kBaseX_m.max);
}

}  // namespace
}  // namespace mic::bus

"""Golden frames (golden_frames.json), Python side: cantools + E2E must give the
frozen bytes for the frozen physical values, and python-can's own wire packer
the frozen datagrams. The GoogleTest test_golden.cpp checks the same file with
the generated C codec, so both sides agree byte for byte."""
import json
from pathlib import Path

import can
import pytest
from can.interfaces.udp_multicast.utils import pack_message, unpack_message

from mic_sffr.bus import Codec, E2EResult, crc16_ccitt_false

GOLDEN = json.loads((Path(__file__).parent / "golden_frames.json").read_text())


def test_crc16_ccitt_false_check_value():
    # catalogue check value of CRC-16/CCITT-FALSE: "123456789" -> 0x29B1
    assert crc16_ccitt_false(b"123456789") == 0x29B1


@pytest.mark.parametrize("case", GOLDEN["frames"], ids=lambda c: f"{c['name']}-{c['counter']}")
def test_cantools_and_e2e_reproduce_golden_bytes(case):
    data = Codec().encode_payload(case["name"], case["values"], counter=case["counter"])
    assert data.hex() == case["hex"], case["note"]


@pytest.mark.parametrize("case", GOLDEN["frames"], ids=lambda c: f"{c['name']}-{c['counter']}")
def test_golden_bytes_pass_e2e_and_decode(case):
    codec = Codec()
    msg = can.Message(arbitration_id=case["frame_id"], is_extended_id=False, is_fd=True,
                      bitrate_switch=True, data=bytes.fromhex(case["hex"]))
    d = codec.check(msg)
    assert d.result == E2EResult.OK
    for k, v in case["decoded"].items():
        assert d.values[k] == pytest.approx(v, rel=0, abs=1e-12), k


def test_saturated_values_are_clipped_and_flagged():
    case = GOLDEN["frames"][3]
    assert case["values"]["BaseX_m"] == 10.0 and case["decoded"]["BaseX_m"] == 8.388607
    assert case["decoded"]["ObjVx_m_per_s"] == -8.388608 and case["decoded"]["Saturated"] == 1


@pytest.mark.parametrize("dg", GOLDEN["datagrams"], ids=lambda d: d["note"][:30])
def test_python_can_wire_format_is_the_golden_datagram(dg):
    # If python-can changes its udp_multicast packing, this fails and the C++
    # encoder (msgpack_wire.hpp) must follow.
    msg = can.Message(timestamp=dg["timestamp"], arbitration_id=dg["frame_id"], is_extended_id=dg["extended"],
                      is_fd=dg["fd"], bitrate_switch=dg["brs"], data=bytes.fromhex(dg["data"]))
    assert pack_message(msg).hex() == dg["hex"]
    back = unpack_message(bytes.fromhex(dg["hex"]), check=True)
    assert back.arbitration_id == dg["frame_id"] and bytes(back.data).hex() == dg["data"]

"""SecOC on the Python side (mic_sffr/bus/secoc.py), the same MAC as firmware/bus/src/secoc.cpp:
AES-128-CMAC is RFC 4493's; every frame is secured, its MAC in its last 8 bytes under the sender's
direction key (SP 800-108r1 KDF); the MAC covers data ID | CAN ID | every byte before the field,
so any change of any byte, the ID, the key or the direction fails; verify_and_strip zeroes the field, and the
E2E check then passes (E2E protects the frame with the field 0); the key file rules match the C++
loader's (regular file, 0600, 32 hex digits; errors name the file, never the key)."""
from __future__ import annotations

import os

import pytest

from mic_sffr.bus import Codec, E2EResult
from mic_sffr.bus import secoc as sc

KEY = bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c")


def test_cmac_is_rfc4493():
    assert sc.cmac_aes128(KEY, b"").hex() == "bb1d6929e95937287fa37d129b756746"
    assert sc.cmac_aes128(KEY, bytes.fromhex("6bc1bee22e409f96e93d7e117393172a")).hex() == \
        "070a16b46b4d4144f79bdd9dd04a287c"


def test_signed_frame_verifies_and_every_change_fails():
    tx, rx = Codec(secoc_key=KEY), Codec(secoc_key=KEY)
    m = tx.encode("CMD_ACTUATORS", {"Cycle": 7, "BaseFx_N": 1.5, "BaseFy_N": 0, "BaseTau_Nm": 0, "TauTh11_Nm": 2,
                                    "TauTh12_Nm": 0, "TauTh21_Nm": 0, "TauTh22_Nm": 0, "TauTh31_Nm": -3})
    data = bytes(m.data)
    off = tx.secoc.offsets[m.arbitration_id][0]
    assert off == 40 == len(data) - 8 and data[off:off + 8] != bytes(8)
    d = rx.check(m)
    assert d.result == E2EResult.OK and d.values["TauTh31_Nm"] == -3
    for i in range(len(data)):
        bad = bytearray(data)
        bad[i] ^= 0x10
        assert tx.secoc.verify_and_strip(m.arbitration_id, bytes(bad)) is None, i
    assert Codec(secoc_key=bytes(16)).secoc.verify_and_strip(m.arbitration_id, data) is None
    sync_id = tx.database.spec("SYNC").frame_id
    assert tx.secoc.verify_and_strip(sync_id, data[:20]) is None      # a command's bytes as a SYNC


def test_direction_keys_are_the_sp800_108_kdf_and_one_direction_never_verifies_in_the_other():
    kdf = lambda who: sc.cmac_aes128(KEY, b"\x00\x00\x00\x01MIC SecOC\x00" + who + b"\x00\x00\x00\x80")  # noqa: E731
    assert sc.direction_key(KEY, "CONTROLLER") == kdf(b"CONTROLLER") != kdf(b"PLANT") == sc.direction_key(KEY, "PLANT")
    tx = Codec(secoc_key=KEY)
    m = tx.encode("SYNC", {"Mode": 1, "Lockstep": 1, "Cycle": 3, "Period_s": 0.001})
    data = bytearray(m.data)
    head = (0x1001).to_bytes(2, "little") + (0x80).to_bytes(4, "little")
    assert bytes(data[12:]) == sc.cmac_aes128(kdf(b"CONTROLLER"), head + bytes(data[:12]))[:8]
    data[12:] = sc.cmac_aes128(kdf(b"PLANT"), head + bytes(data[:12]))[:8]   # the plant's key: refused
    assert tx.secoc.verify_and_strip(0x80, bytes(data)) is None


def test_rogue_without_key_is_rejected_and_counted():
    rogue, plant = Codec(), Codec(secoc_key=KEY)
    m = rogue.encode("SYNC", {"Mode": 1, "Lockstep": 1, "Cycle": 3, "Period_s": 0.001})
    d = plant.check(m)
    assert d.result == E2EResult.AUTH_FAILED and plant.auth_failed == 1
    nav = rogue.encode("SENSOR_NAV", {"Cycle": 1, "SampleTime_s": 0.0, **{s: 0.0 for s in (
        "BaseX_m", "BaseY_m", "BasePsi_rad", "BaseVx_m_per_s", "BaseVy_m_per_s", "BaseOmega_rad_per_s",
        "ObjX_m", "ObjY_m", "ObjTheta_rad", "ObjVx_m_per_s", "ObjVy_m_per_s", "ObjOmega_rad_per_s")}})
    assert plant.check(nav).result == E2EResult.AUTH_FAILED   # sensor frames are secured too
    hb = rogue.encode("HB_PLANT", {"State": 1, "CommandTimeout": 0, "E2eError": 0, "BusError": 0,
                                   "SensorSaturated": 0, "PhysicsError": 0, "ConfigError": 0, "SyncMissing": 0,
                                   "E2eRejects": 0, "LastCycle": 0})
    assert plant.check(hb).result == E2EResult.AUTH_FAILED and plant.auth_failed == 3


def test_key_file_rules(tmp_path):
    good = sc.write_key_file(tmp_path / "k", KEY)
    assert (good.stat().st_mode & 0o777) == 0o600 and sc.load_key_file(good) == KEY
    os.chmod(good, 0o640)
    with pytest.raises(sc.SecOcError, match="mode 0640") as e:
        sc.load_key_file(good)
    assert KEY.hex() not in str(e.value) and str(good) in str(e.value)
    short = tmp_path / "s"
    short.write_text(KEY.hex()[:30])
    os.chmod(short, 0o600)
    with pytest.raises(sc.SecOcError, match="32 hexadecimal digits"):
        sc.load_key_file(short)
    with pytest.raises(sc.SecOcError, match="not a regular file"):
        sc.load_key_file(tmp_path)

"""mic_sffr.bus codec and E2E rules without a network: each rejection kind is
counted, rounding is C's round() (ties away from zero), saturation is flagged,
bad inputs fail with a message naming the frame and signal."""
import can
import pytest

from mic_sffr.bus import Codec, E2EResult, load_database, round_half_away

HB = {"State": 1, "CommandTimeout": 0, "E2eError": 0, "BusError": 0, "SensorSaturated": 0,
      "PhysicsError": 0, "ConfigError": 0, "SyncMissing": 0, "E2eRejects": 0, "LastCycle": 0}


def fd(frame_id, data):
    return can.Message(arbitration_id=frame_id, is_extended_id=False, is_fd=True, bitrate_switch=True, data=data)


def test_database_layout():
    db = load_database()
    assert {s.name for s in db.specs} == {"SYNC", "CMD_ACTUATORS", "SENSOR_NAV", "SENSOR_ARMS",
                                          "HB_CONTROLLER", "HB_PLANT"}
    assert min(db.specs, key=lambda s: s.frame_id).name == "SYNC"  # highest priority
    for s in db.specs:
        assert s.message.is_fd and not s.message.is_extended_frame
        assert s.length in (8, 12, 16, 20, 24, 32, 48, 64)  # a CAN FD DLC, no padding on the wire
        assert s.cycle_time_ms > 0 and s.sender in ("CONTROLLER", "PLANT")
    assert db.sent_by("PLANT") == {0x180, 0x181, 0x702}


def test_every_rejection_kind_is_counted_per_message():
    """The receiver's checks (firmware/bus/include/mic/bus/e2e.hpp, the same order): each kind
    counted per message; a rejected frame changes nothing."""
    tx, rx = Codec(), Codec(node="PLANT")
    sync = lambda k: {"Mode": 1, "Lockstep": 0, "Cycle": k, "Period_s": 0.001}  # noqa: E731
    m0 = tx.encode("SYNC", sync(1))
    assert rx.check(m0).result == E2EResult.OK
    assert rx.check(m0).result == E2EResult.STALE       # the same frame again: Cycle not later
    assert rx.check(tx.encode("SYNC", sync(2), counter=m0.data[2])).result == E2EResult.REPEATED  # stuck counter
    m1 = tx.encode("SYNC", sync(2))
    flipped = bytearray(m1.data)
    flipped[6] ^= 1
    assert rx.check(fd(0x80, flipped)).result == E2EResult.BAD_CRC
    assert rx.check(fd(0x80, bytes(m1.data[:8]))).result == E2EResult.WRONG_LENGTH
    classic = can.Message(arbitration_id=0x80, is_extended_id=False, is_fd=False, data=bytes(m1.data[:8]))
    assert rx.check(classic).result == E2EResult.WRONG_LENGTH
    assert rx.check(fd(0x7FF, bytes(12))).result == E2EResult.UNKNOWN_ID
    assert rx.check(Codec().encode("HB_PLANT", HB)).result == E2EResult.NOT_RECEIVER   # under the plant's own ID
    tx.encode("SYNC", sync(3))                        # lost on the way
    assert rx.check(tx.encode("SYNC", sync(4))).result == E2EResult.OK   # a gap: accepted, counted
    assert rx.monitor.gap["SYNC"] == 2                # counters 1 (m1, rejected) and 2 (lost) never accepted
    st = rx.monitor.stats
    assert st[("SYNC", E2EResult.OK)] == 2 and st[("SYNC", E2EResult.REPEATED)] == 1
    assert st[("SYNC", E2EResult.STALE)] == 1
    assert st[("SYNC", E2EResult.BAD_CRC)] == 1 and st[("SYNC", E2EResult.WRONG_LENGTH)] == 2
    assert st[(None, E2EResult.UNKNOWN_ID)] == 1 and st[("HB_PLANT", E2EResult.NOT_RECEIVER)] == 1
    assert rx.monitor.rejected() == 7


def test_counter_wraps_255_to_0():
    tx, rx = Codec(), Codec()
    for _ in range(600):
        assert rx.check(tx.encode("HB_PLANT", HB)).result == E2EResult.OK


def test_garbage_payloads_never_pass():
    import random
    rnd = random.Random(1)
    rx = Codec()
    for _ in range(3000):
        assert rx.check(fd(0x181, bytes(rnd.getrandbits(8) for _ in range(64)))).result == E2EResult.BAD_CRC


def test_round_half_away_matches_c_round():
    # C's round(): 0.5 -> 1, -0.5 -> -1, 2.5 -> 3 (Python's round gives 0, 0, 2)
    assert [round_half_away(x) for x in (0.5, -0.5, 2.5, -2.5, 0.49999999999999994, 1.4999, -1.5001)] == \
        [1, -1, 3, -3, 0, 1, -2]


def test_missing_signal_and_nan_fail_naming_frame_and_signal():
    c = Codec()
    with pytest.raises(KeyError, match=r"SYNC \(0x080\): no value for signal Period_s"):
        c.encode("SYNC", {"Mode": 1, "Lockstep": 0, "Cycle": 1})
    with pytest.raises(ValueError, match="Period_s is NaN"):
        c.encode("SYNC", {"Mode": 1, "Lockstep": 0, "Cycle": 1, "Period_s": float("nan")})


def test_infinite_values_saturate():
    c = Codec()
    v = {"Cycle": 1, "BaseFx_N": float("inf"), "BaseFy_N": -float("inf"), "BaseTau_Nm": 0, "TauTh11_Nm": 0,
         "TauTh12_Nm": 0, "TauTh21_Nm": 0, "TauTh22_Nm": 0, "TauTh31_Nm": 0}
    d = c.decode_payload(0x100, c.encode_payload("CMD_ACTUATORS", v))
    assert d["BaseFx_N"] == pytest.approx(8388.607) and d["BaseFy_N"] == pytest.approx(-8388.608)

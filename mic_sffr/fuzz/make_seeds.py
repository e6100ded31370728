"""Write the small seed corpora of the fuzz targets (firmware/fuzz/corpus/<target>/).

Seeds come from the project's own sources of truth: the golden frames and
datagrams (tests/bus/golden_frames.json), the DBC lengths, and the scenario
files. Run from the repository root: ``python -m mic_sffr.fuzz.make_seeds``. The
output is committed; re-run only on purpose (it overwrites seed_* files).
"""
from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "firmware" / "fuzz" / "corpus"


def write(target: str, name: str, data: bytes) -> None:
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / f"seed_{name}").write_bytes(data)


def main() -> None:
    gold = json.loads((ROOT / "tests" / "bus" / "golden_frames.json").read_text())
    by_id = {}
    for i, dg in enumerate(gold["datagrams"]):
        write("fuzz_msgpack_wire", f"golden_{i}", bytes.fromhex(dg["hex"]))
    for f in gold["frames"]:
        by_id.setdefault(f["frame_id"], bytes.fromhex(f["hex"]))
    ids = sorted(by_id)  # kMessages order (sorted by ID)
    # codec_e2e records: [selector][flags][len][payload]; flags bit 7 = protect
    stream = b""
    for sel, fid in enumerate(ids):
        p = by_id[fid]
        stream += bytes([sel, 0x03, len(p)]) + p          # golden bytes as they are (valid)
    write("fuzz_codec_e2e", "golden_stream", stream)
    prot = b"".join(bytes([sel, 0x80, len(by_id[fid])]) + by_id[fid] for sel, fid in enumerate(ids))
    write("fuzz_codec_e2e", "protected_stream", prot)
    # replays (issue 24): the genuine stream, the same frames again (stale, repeated), then new ones
    write("fuzz_codec_e2e", "replayed_stream", prot + stream + stream + prot)
    # frames records: [op][payload]; op 0x0c/0x0d = nav/arms with this cycle, protected; 0x10 ends
    nav, arms = by_id[0x180], by_id[0x181]
    cyc = bytes([0x0C]) + nav + bytes([0x1D]) + arms
    write("fuzz_frames", "fresh_cycles", cyc * 4)
    write("fuzz_frames", "stale_then_fresh", bytes([0x08]) + nav + bytes([0x19]) + arms + cyc * 2)
    write("fuzz_frames", "heartbeat", bytes([0x0E]) + by_id[0x702] + cyc * 2)
    for name in ("base", "fig4_mdes_1"):
        write("fuzz_scenario", name, (ROOT / "scenarios" / f"{name}.toml").read_bytes())
    write("fuzz_scenario", "extends", b'extends = "base"\n[controller]\ndesired_mass_kg = 0.5\n')
    lcmlog_seeds()


def lcmlog_seeds() -> None:
    """fuzz_lcmlog: LCM logs written by liblcm's own EventLog (the format lcm-logger writes),
    with one sample message per telemetry channel of lcm_types/channels.txt (needs the
    generated Python types: make build), an unlisted channel of a known type, an event of
    unknown fingerprint, and a log cut mid-event."""
    import tempfile

    import lcm

    from mic_sffr.telemetry import telemetry_types as tt

    chans = tt.channels()

    def log_bytes(events) -> bytes:
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "seed.lcmlog"
            log = lcm.EventLog(str(path), "w", overwrite=True)
            for utime, ch, data in events:
                log.write_event(utime, ch, data)
            log.close()
            return path.read_bytes()

    every = [(1000 + 1000 * i, ch, tt.sample_message(cls, i).encode()) for i, (ch, cls) in enumerate(chans.items())]
    write("fuzz_lcmlog", "every_channel", log_bytes(every))
    first_ch, first_cls = next(iter(chans.items()))
    write("fuzz_lcmlog", "unlisted_and_unknown", log_bytes([
        (1000, first_ch + "_COPY", first_cls().encode()),
        (2000, "NOT_OURS", b"\x01\x02\x03\x04\x05\x06\x07\x08payload")]))
    whole = log_bytes(every[:2])
    write("fuzz_lcmlog", "truncated", whole[:len(whole) - 5])


if __name__ == "__main__":
    main()

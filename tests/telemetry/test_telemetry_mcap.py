"""The telemetry as MCAP (mic_sffr/report/telemetry_mcap.py): an LCM log with messages of every channel of
lcm_types/channels.txt, a NaN in a float field, and an event that does not decode, converted and
read back with the mcap library's reader:
- every channel's schema is a JSON Schema generated from its LCM type, and every message
  validates against it (jsonschema);
- the message count per channel equals mic_sffr/telemetry/lcmlog.py's count of the same log, the undecodable
  event is counted and named, not converted;
- values survive: every field of every message equals the LCM message's, NaN as null;
- log time is the logger's receive time, publish time the message's utime.
"""
from __future__ import annotations

import json
import math

import jsonschema
import pytest

from mic_sffr.telemetry import lcmlog, telemetry_types as tt

from mic_sffr.report import telemetry_mcap


@pytest.fixture
def log_file(tmp_path):
    import lcm

    p = tmp_path / "telemetry.lcmlog"
    w = lcm.EventLog(str(p), "w", overwrite=True)
    sent = {}
    t = 1_000_000
    for k in range(3):
        for ch, cls in sorted(tt.channels().items()):
            m = tt.sample_message(cls, seed=k)
            if ch == "MIC_CONTROLLER_STATUS" and k == 1:
                m.object_error_m = [float("nan"), 0.5]
            w.write_event(t, ch, m.encode())
            sent.setdefault(ch, []).append((t, m))
            t += 1000
    w.write_event(t, "MIC_CONTROLLER_STATUS", b"\x00" * 16)   # a cut, undecodable event
    w.close()
    return p, sent


def test_every_message_validates_against_its_generated_schema_and_keeps_its_values(log_file, tmp_path):
    from mcap.reader import make_reader

    p, sent = log_file
    out = tmp_path / "telemetry.mcap"
    r = telemetry_mcap.convert(p, out)
    assert r["undecodable"] == {"MIC_CONTROLLER_STATUS": 1}
    lc = lcmlog.read(p)
    assert r["messages"] == {ch: c.n for ch, c in lc.channels.items()}
    got: dict[str, list] = {}
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()} \
            == r["messages"]
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            s = json.loads(schema.data)
            d = json.loads(message.data)
            jsonschema.validate(d, s)
            got.setdefault(channel.topic, []).append((message.log_time, message.publish_time, d))
    assert set(got) == set(tt.channels())
    for ch, msgs in sent.items():
        assert len(got[ch]) == len(msgs)
        for (t_us, m), (log_ns, pub_ns, d) in zip(msgs, got[ch]):
            assert log_ns == t_us * 1000
            assert pub_ns == (m.utime * 1000 if m.utime >= 0 else log_ns)
            assert d == telemetry_mcap.message_dict(m)
    nan_row = got["MIC_CONTROLLER_STATUS"][1][2]
    assert nan_row["object_error_m"] == [None, 0.5]


def test_the_schema_refuses_what_the_lcm_type_cannot_hold():
    cls = tt.channels()["MIC_CONTROLLER_STATUS"]
    s = telemetry_mcap.json_schema(cls)
    good = telemetry_mcap.message_dict(tt.sample_message(cls))
    jsonschema.validate(good, s)
    for bad in (dict(good, mode=200),                      # int8 out of range
                dict(good, object_error_m=[0.1]),          # wrong fixed length
                {k: v for k, v in good.items() if k != "cycle"},   # a field missing
                dict(good, extra=1)):                      # a field the type does not have
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, s)
    assert not any(isinstance(v, float) and not math.isfinite(v) for v in good.values())

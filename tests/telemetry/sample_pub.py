"""A test publisher of the plant's telemetry types (ground truth, node health) over LCM: what the
telemetry tests decode (the plant node itself, plant/, publishes from C++). It owns the LCM handle,
the channel names (lcm_types/channels.txt) and the type check, so a wrong message on a channel fails
at once with a clear error.

    from tests.telemetry.sample_pub import TelemetryPublisher
    pub = TelemetryPublisher()                        # DEFAULT_URL, ttl=0
    truth = pub.new_truth()                           # plant_truth_t, sentinels set
    truth.utime = int(round(t_s * 1e6)); truth.q = list(q); ...
    pub.publish_truth(truth)                          # MIC_PLANT_TRUTH
    health = pub.new_health(); ...; pub.publish_health(health)   # MIC_HEALTH_PLANT

``publish_*`` never raises on a send error (the plant must keep stepping): a
failed send is counted in ``errors`` and the message is dropped; ``published``
counts the rest. The health message's telemetry_* fields are filled with
these counters.

Command line: ``python -m tests.telemetry.sample_pub --sample`` (from the repository root)
publishes one message on every channel of channels.txt, fields set by
``telemetry_types.sample_message``.
"""
from __future__ import annotations

import argparse
import sys
import time

from mic_sffr.telemetry import telemetry_types as tt

TRUTH_CHANNEL = "MIC_PLANT_TRUTH"
HEALTH_CHANNEL = "MIC_HEALTH_PLANT"


class TelemetryPublisher:
    def __init__(self, url: str = tt.DEFAULT_URL):
        import lcm

        self.url = url
        self._channels = tt.channels()
        for ch in (TRUTH_CHANNEL, HEALTH_CHANNEL):
            if ch not in self._channels:
                raise tt.TelemetryTypesError(f"{tt.CHANNELS_TXT}: channel {ch} missing")
        try:
            self._lcm = lcm.LCM(url)
        except RuntimeError as e:
            raise RuntimeError(f"telemetry: cannot open LCM at {url!r}: {e} (udpm needs a "
                               "multicast route; see mic_sffr/README.md)") from None
        self.published = 0
        self.errors = 0

    def new_truth(self):
        m = self._channels[TRUTH_CHANNEL]()
        m.sync_cycle = -1
        return m

    def new_health(self):
        m = self._channels[HEALTH_CHANNEL]()
        m.node = m.NODE_PLANT
        m.peer_state = -1
        m.peer_heartbeat_age_s = -1.0
        m.bus_load_percent = -1.0
        return m

    def publish(self, channel: str, msg) -> bool:
        cls = self._channels.get(channel)
        if cls is None:
            raise KeyError(f"channel {channel!r} is not in {tt.CHANNELS_TXT}")
        if not isinstance(msg, cls):
            raise TypeError(f"channel {channel} carries {cls.__name__}, got {type(msg).__name__}")
        data = msg.encode()  # raises struct.error on a wrong array length: a programming error
        try:
            self._lcm.publish(channel, data)
        except (OSError, IOError):
            self.errors += 1
            return False
        self.published += 1
        return True

    def publish_truth(self, msg) -> bool:
        return self.publish(TRUTH_CHANNEL, msg)

    def publish_health(self, msg) -> bool:
        msg.telemetry_published = self.published
        msg.telemetry_errors = self.errors
        msg.telemetry_overflows = 0  # publishing is synchronous here: no queue to overflow
        return self.publish(HEALTH_CHANNEL, msg)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="publish telemetry samples on every channel")
    ap.add_argument("--url", default=tt.DEFAULT_URL)
    ap.add_argument("--sample", action="store_true", help="one sample message per channel")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    if not a.sample:
        ap.error("nothing to do (use --sample)")
    try:
        pub = TelemetryPublisher(a.url)
    except (RuntimeError, tt.TelemetryTypesError) as e:
        print(f"telemetry_pub: {e}", file=sys.stderr)
        return 1
    for ch, cls in tt.channels().items():
        pub.publish(ch, tt.sample_message(cls, a.seed))
        time.sleep(0.001)
    print(f"telemetry_pub: published {pub.published} messages on {a.url}, errors {pub.errors}")
    return 0 if pub.errors == 0 else 1


if __name__ == "__main__":
    sys.exit(main())

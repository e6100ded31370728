"""Telemetry: the LCM types (lcm_types/, generated), LCM logs, MCAP export, Foxglove scenes."""

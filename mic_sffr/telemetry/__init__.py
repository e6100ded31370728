"""Telemetry: the LCM types (lcm_types/, generated) and LCM logs."""

"""Campaigns: sweeps and Monte Carlo over scenarios (`make campaign`); see mic_sffr/experiments/campaign/__main__.py."""

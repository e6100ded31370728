"""Campaigns: sweeps and Monte Carlo over scenarios (`make campaign`); see tools/campaign/__main__.py."""

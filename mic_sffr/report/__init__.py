"""Reports, figures and exports: the paper report, a run's plots, MCAP with Foxglove's scene."""

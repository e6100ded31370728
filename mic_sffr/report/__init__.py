"""Reports and figures: the paper report, a run's plots, the gallery."""

"""A running stack inspected: the terminal monitor, the 3D view, the Foxglove bridge."""

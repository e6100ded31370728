"""mic-sffr's Python half, in layers along the data flow (mic_sffr/README.md):

- ``scenario``: scenario files (load, merge, validate against scenarios/schema/keys.toml), URDF
  import, planar kinematics;
- ``bus``: the CAN message database, codec, E2E, SecOC, transports, bus logger;
- ``plant``: the plant model (MJCF writer, the Python reference plant, the native plugin and
  sampler), ``python -m mic_sffr.plant`` (describe, simulate, mjcf, dbc, resolve);
- ``telemetry``: LCM types and logs;
- ``analysis``: one run measured (run_analysis), the paper's claims, run comparison;
- ``report``: reports, figures and exports (paper_report, plot_run, MCAP, Foxglove scenes);
- ``stack``: starting a stack run (``stack.run``, ``run_stack``: make run), robot builds, the rogue node;
- ``experiments``: the campaign runner and what runs many times on it (make paper, faults, robots, compare);
- ``bench``: make bench, make soak;
- ``live``: inspection of a running stack (monitor, view, Foxglove bridge);
- ``fuzz``: the fuzz harness.

Each layer imports only the ones listed before it (tests/docs/test_layers.py); ``paths`` (the
repository and build-folder rule) is shared.

Installed with the project (``pip install -e .``, done by ``make setup``): ``python -m
mic_sffr.<layer>.<module>`` runs from any folder. Importing a layer imports nothing heavy.
"""

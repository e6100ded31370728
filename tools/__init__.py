"""Orchestration, telemetry and analysis tools of the MIC HIL stack (see tools/README.md).

Installed with the project (``pip install -e .``, done by ``make setup``), so every tool runs as
``python -m tools.<module>`` from any folder and imports its siblings as ``tools.<module>``.
"""

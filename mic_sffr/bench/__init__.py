"""Timing and benchmark tools of the MIC hardware-in-the-loop stack (issue 6).

Modules (each also a CLI: ``python -m mic_sffr.bench.<module> --help`` from the repo root):
busload, jitter, cyclictest, pin_baseline, scaling, report. See mic_sffr/bench/README.md.
"""

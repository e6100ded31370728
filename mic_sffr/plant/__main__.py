"""``python -m mic_sffr.plant COMMAND ...``: the plant's command-line entry point.

Subcommands are registered by the modules listed in ``COMMAND_MODULES``: each provides
``register(subparsers)`` which adds its subcommands with ``set_defaults(func=...)``; ``func(args)``
returns the exit code. A module that is not installed yet (``mic_sffr.plant.node``, the bus node
with the ``run`` subcommand) is skipped. Keep heavy imports of such modules inside their
command functions so that ``describe`` and ``--help`` stay fast.
"""
from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

COMMAND_MODULES = ("mic_sffr.plant.cli",)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m mic_sffr.plant",
                                description="MuJoCo plant of the paper's space free-flyer.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        if importlib.util.find_spec(name) is None:
            continue
        importlib.import_module(name).register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    from mic_sffr.scenario.scenario import ScenarioError
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ScenarioError as e:
        print(f"mic_sffr: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

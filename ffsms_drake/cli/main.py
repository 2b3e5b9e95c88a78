"""The ``ffsms-drake`` command line.

Each command lives in its own module, which exposes ``register(subparsers)``;
``register`` adds a sub-parser whose ``func`` default runs the command and
returns the exit status. Bad input exits with status 2 and writes nothing.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# Modules that contribute commands; each must define register(subparsers).
_COMMAND_MODULES = (
    "ffsms_drake.cli.model",
    "ffsms_drake.cli.mpc_design",
    "ffsms_drake.cli.run",
    "ffsms_drake.cli.report",
    "ffsms_drake.cli.workspace",
    "ffsms_drake.cli.montecarlo",
)


class UsageError(ValueError):
    """Bad command-line input; reported with exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every registered sub-command."""
    from ffsms_drake import __version__

    parser = argparse.ArgumentParser(
        prog="ffsms-drake",
        description="Free-floating space manipulator simulation and MPC on Drake.",
    )
    parser.add_argument("--version", action="version", version=f"ffsms-drake {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv=None) -> int:
    """Entry point of the console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (UsageError, ValueError, FileExistsError) as e:
        print(f"ffsms-drake {args.command}: error: {e}", file=sys.stderr)
        return 2



"""The ``ffsms-drake`` command line.

Each command lives in its own module, which exposes ``register(subparsers)``;
``register`` adds a sub-parser whose ``func`` default runs the command and
returns the exit status.

What a user can cause ends in one line on standard error, never a traceback:

- bad input (an argument, a configuration file, an output folder that exists, is locked by
  another process or cannot be written) exits with status 2 and writes nothing;
- a run that fails (the integrator, a dynamic singularity, a full disk) exits with status 1;
- SIGINT and SIGTERM end the command with status 130 and 143; results go to temporary
  siblings that are renamed into place only when complete, so nothing half-written is left.

``FFSMS_DRAKE_TRACEBACK=1`` shows the traceback of a failed run, for a bug report.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

from ffsms_drake.common.io import OutputError
from ffsms_drake.common.signals import RECEIVED, Terminated, raise_if_received

# Modules that contribute commands; each must define register(subparsers).
_COMMAND_MODULES = (
    "ffsms_drake.cli.model",
    "ffsms_drake.cli.mpc_design",
    "ffsms_drake.cli.run",
    "ffsms_drake.cli.report",
    "ffsms_drake.cli.workspace",
    "ffsms_drake.cli.montecarlo",
    "ffsms_drake.cli.robust",
    "ffsms_drake.cli.plan",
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


# The signals received during this command (``common.signals``). pybind11 can turn the exception a
# signal handler raises into a TypeError when the signal lands while it converts a calc method's
# arguments (seen: SIGINT during an integrator stage gave "SetFromVector(): incompatible function
# arguments"), or lose it (the run went on and ended 0), so a failure after a signal is reported as
# that signal, and nothing is committed after one (``io.atomic_output_dir``).
_RECEIVED = RECEIVED


# While the command modules are imported a signal is recorded only, and raised once they are: an
# exception raised inside the import of a C extension leaves it half-initialized and its own logs
# on stderr (pydrake prints "Could not initialize pydrake: KeyboardInterrupt" and a stack).
_DEFERRED = [False]


def _on_sigterm(signum, frame):
    _RECEIVED.append(signum)
    if not _DEFERRED[0]:
        raise Terminated()


def _on_sigint(signum, frame):
    _RECEIVED.append(signum)
    if not _DEFERRED[0]:
        raise KeyboardInterrupt()


def _signal_status(prefix: str):
    """The exit status and line of the first signal received, or None."""
    if not _RECEIVED:
        return None
    if _RECEIVED[0] == signal.SIGTERM:
        print(f"{prefix}: terminated; nothing half-written was left", file=sys.stderr)
        return 143
    print(f"{prefix}: interrupted; nothing half-written was left", file=sys.stderr)
    return 130


def main(argv=None) -> int:
    """Entry point of the console script: the exit status (0 ok, 1 failed run, 2 bad input, 130 / 143
    after SIGINT / SIGTERM).

    The handlers are armed first, before the command modules are imported (seconds of NumPy, Drake
    and the rest): a Ctrl-C then, during an import (which C extensions turn into an ImportError) or
    after the command's own work ends the command as interrupted too, never with a traceback or 0.
    """
    _RECEIVED.clear()  # the same list common.signals checks before a commit
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    previous_int = signal.signal(signal.SIGINT, _on_sigint) if signal.getsignal(signal.SIGINT) is \
        signal.default_int_handler else None  # a command that installs its own keeps it
    prefix = "ffsms-drake"
    try:
        _DEFERRED[0] = True
        try:
            parser = build_parser()
        finally:
            _DEFERRED[0] = False
        raise_if_received()  # a signal that came during the imports
        args = parser.parse_args(argv)
        prefix = f"ffsms-drake {args.command}"
        status = int(args.func(args) or 0)
        # a signal whose exception a C++ call lost after the last commit point: still the signal
        signalled = _signal_status(prefix)
        return status if signalled is None else signalled
    except SystemExit as e:
        if e.code is None or isinstance(e.code, int):
            raise  # argparse (--help, a usage error) or a command's own exit status
        # pydrake turns a Drake assertion (DRAKE_DEMAND, an abort) into SystemExit with its message
        status = _signal_status(prefix)
        if status is not None:
            return status
        print(f"{prefix}: failed: Drake aborted: {str(e.code).strip().splitlines()[0] if str(e.code).strip() else ''}",
              file=sys.stderr)
        return 1
    except (KeyboardInterrupt, Terminated) as e:
        if not _RECEIVED:  # raised without a signal handler of ours (e.g. a command's own)
            _RECEIVED.append(signal.SIGTERM if isinstance(e, Terminated) else signal.SIGINT)
        return _signal_status(prefix)
    except (UsageError, ValueError, FileExistsError, OutputError) as e:
        status = _signal_status(prefix)
        if status is not None:
            return status
        print(f"{prefix}: error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 - the one place that turns a failure into one line
        status = _signal_status(prefix)
        if status is not None:
            return status
        if os.environ.get("FFSMS_DRAKE_TRACEBACK"):
            raise
        what = str(e).strip().splitlines()
        detail = what[0] if what else type(e).__name__
        print(f"{prefix}: failed: {type(e).__name__}: {detail} (set FFSMS_DRAKE_TRACEBACK=1 for the traceback)",
              file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)
        if previous_int is not None:
            signal.signal(signal.SIGINT, previous_int)

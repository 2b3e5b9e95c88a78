"""The signals a command has received, for the code that commits its results.

The command line's handlers raise KeyboardInterrupt (SIGINT) or ``Terminated`` (SIGTERM) in the
main thread, which usually ends a run at once. An exception raised while pybind11 converts the
arguments of a call into C++ can be lost, though (pybind11 takes it for a failed conversion and
tries the next overload), and the run then goes on as if nothing happened. So the handlers also
record the signal here, and :func:`raise_if_received` is called before anything is committed
(``io.atomic_output_dir``): a signal whose exception was lost still ends the command, with nothing
half-written left.
"""

from __future__ import annotations

import signal

#: The signal numbers received during the current command (the command line clears it).
RECEIVED: list = []


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that cleanup runs as for SIGINT."""


def raise_if_received() -> None:
    """Raise what the first recorded signal raises (KeyboardInterrupt or Terminated), if any."""
    if RECEIVED:
        raise Terminated() if RECEIVED[0] == signal.SIGTERM else KeyboardInterrupt()


__all__ = ["RECEIVED", "Terminated", "raise_if_received"]

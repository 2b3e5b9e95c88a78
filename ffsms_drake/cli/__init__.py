"""The ``ffsms-drake`` command line: one module per command, above every other layer."""

from ffsms_drake.cli.main import UsageError, build_parser, main

__all__ = ["UsageError", "build_parser", "main"]

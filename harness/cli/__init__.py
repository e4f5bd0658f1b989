"""The command layer: ``mtepp`` and its subcommands (argparse lives here only).

The public API of :mod:`harness.cli.main`, re-exported.
"""

from harness.cli.main import (
    COMMANDS,
    ERRORS,
    USAGE_ERROR,
    Command,
    ErrorKind,
    build_parser,
    main,
    report_error,
    version,
)

__all__ = [
    "COMMANDS",
    "ERRORS",
    "USAGE_ERROR",
    "Command",
    "ErrorKind",
    "build_parser",
    "main",
    "report_error",
    "version",
]

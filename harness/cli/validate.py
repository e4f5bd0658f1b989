"""``mtepp validate FILE...``: check scenario files (:func:`harness.scenario.check_scenario`)."""

from __future__ import annotations

import argparse
import sys

from harness.cli.main import USAGE_ERROR

__all__ = ["register"]


def _validate(args: argparse.Namespace) -> int:
    from harness.scenario import check_scenario

    status = 0
    for path in args.files:
        findings = check_scenario(path)
        errors = [f for f in findings if f.severity == "error"]
        for finding in findings:
            print(
                f"{path}: {finding}", file=sys.stderr if finding.severity == "error" else sys.stdout
            )
        if errors:
            status = USAGE_ERROR
        else:
            print(f"{path}: ok" + (f" ({len(findings)} warning(s))" if findings else ""))
    return status


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``mtepp validate`` to the command line."""
    validate = subparsers.add_parser(
        "validate",
        help="check scenario files",
        description="Check MJCF scenarios; exit 2 on errors.",
    )
    validate.add_argument("files", nargs="+", metavar="FILE")
    validate.set_defaults(handler=_validate)

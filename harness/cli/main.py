"""``mtepp``: the command line.

``mtepp validate FILE`` checks a scenario; ``mtepp run FILE`` runs one episode and reports it;
:data:`COMMANDS` lists every subcommand. Every failure the user can fix is one line on stderr
and exit status 2 (:data:`ERRORS`); nothing prints a traceback.

Start-up is lazy: ``mtepp --help`` and ``mtepp --version`` import no subcommand module, and
``mtepp COMMAND ...`` imports only that command's module (so ``mtepp run --help`` loads neither
MuJoCo nor matplotlib, and ``mtepp check`` loads no simulator).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

__all__ = [
    "COMMANDS",
    "ERRORS",
    "USAGE_ERROR",
    "Command",
    "ErrorKind",
    "build_parser",
    "import_mujoco_headless",
    "main",
    "report_error",
    "version",
]

USAGE_ERROR = 2
PACKAGE = "mtepp"


@dataclass(frozen=True)
class Command:
    """A subcommand, imported only when it runs.

    Attributes
    ----------
    name : str
        As typed (``"run"``).
    summary : str
        The line ``mtepp --help`` shows.
    register : str
        ``"module:function"``; the function takes argparse's subparsers and adds the command.
    simulates : bool
        The command loads MuJoCo: :func:`main` imports it without an OpenGL context class
        (:func:`import_mujoco_headless`).
    """

    name: str
    summary: str
    register: str
    simulates: bool = False

    def add_to(self, subparsers: argparse._SubParsersAction) -> None:
        """Import the command's module and add its full parser."""
        module, _, function = self.register.partition(":")
        getattr(importlib.import_module(module), function)(subparsers)


COMMANDS: tuple[Command, ...] = (
    Command("validate", "check scenario files", "harness.cli.validate:register", simulates=True),
    Command("run", "run one episode", "harness.cli.run:register", simulates=True),
    Command(
        "reference",
        "offline optimum with the wind known (needs the 'reference' extra)",
        "harness.cli.reference:register",
        simulates=True,
    ),
    Command(
        "replay",
        "regenerate the plots of a run from its MCAP log",
        "harness.cli.replay:register",
    ),
    Command(
        "montecarlo",
        "run a Monte Carlo suite over disturbance draws",
        "harness.cli.montecarlo:register",
        simulates=True,
    ),
    Command("check", "gate CI on a Monte Carlo summary", "harness.cli.check:register"),
    Command(
        "generate",
        "write a random, valid team scenario (MJCF) from a seed",
        "harness.cli.generate:register",
    ),
)
"""Every ``mtepp`` subcommand, in the order ``mtepp --help`` lists them."""


@dataclass(frozen=True)
class ErrorKind:
    """An exception class the command line reports as one line instead of a traceback.

    Named by module and class so that nothing is imported to recognise it: an exception of a
    module never imported cannot have been raised.

    Attributes
    ----------
    module, name : str
        Where the class is defined (``"harness.wind"``, ``"DisturbanceError"``).
    status : int
        Exit status: 2 for input the user can fix, 1 for a run that failed.
    label : str
        Printed after ``mtepp:`` (``"error"``).
    """

    module: str
    name: str
    status: int = USAGE_ERROR
    label: str = "error"

    def matches(self, exc: BaseException) -> bool:
        """Whether ``exc`` is an instance of this kind's class (if its module was imported)."""
        loaded = sys.modules.get(self.module)
        cls = getattr(loaded, self.name, None) if loaded is not None else None
        return isinstance(cls, type) and isinstance(exc, cls)


ERRORS: tuple[ErrorKind, ...] = (
    ErrorKind("harness.scenario.findings", "ScenarioError"),
    ErrorKind("harness.scenario.generate", "GenerateError"),
    ErrorKind("harness.suite.config", "SuiteError"),
    ErrorKind("harness.suite.summary_file", "SummaryError"),
    ErrorKind("harness.cli.outputs", "OutputError"),
    ErrorKind("harness.wind", "DisturbanceError"),
    ErrorKind("harness.faults", "FaultError"),
    ErrorKind("mtepp.problem", "ProblemError"),
    ErrorKind("harness.world", "CouplingError"),
    ErrorKind("harness.controllers", "UnknownControllerError"),
    ErrorKind("harness.controllers.peers", "PeerUnavailable"),
    ErrorKind("harness.view.backend", "RenderError"),
    ErrorKind("harness.runner", "ControllerError", status=1, label="controller failed"),
    ErrorKind("builtins", "OSError", status=1),
)
"""What :func:`main` reports as one line on stderr, first match first; add a class here."""


def _lines(exc: BaseException) -> list[str]:
    """The message of ``exc``: a scenario's error findings one per line, else its text."""
    findings = getattr(exc, "findings", None)
    if findings is not None and hasattr(exc, "path"):
        return [f"{exc.path}: {f}" for f in findings if f.severity == "error"]
    return [str(exc)]


def report_error(exc: BaseException) -> int | None:
    """Print a known error as one line on stderr and return its exit status; ``None`` if
    ``exc`` is not in :data:`ERRORS`.
    """
    for kind in ERRORS:
        if kind.matches(exc):
            if hasattr(exc, "findings"):  # a scenario's errors: one line each, as validate
                lines = _lines(exc)
            else:
                lines = [f"mtepp: {kind.label}: {' '.join(_lines(exc)[0].split())}"]
            for line in lines:
                print(line, file=sys.stderr)
            return kind.status
    return None


def version() -> str:
    """The installed package's version (``pyproject.toml`` is its single source)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed(PACKAGE)
    except PackageNotFoundError:
        return "unknown (the mtepp package is not installed: pip install -e .)"


class _VersionAction(argparse.Action):
    """``--version``: looks the version up only when asked (package metadata is slow to read)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, help="show the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        print(f"mtepp {version()}", file=sys.stdout)
        parser.exit()


def _parser(
    commands: Sequence[Command], add: Callable[[Command, argparse._SubParsersAction], None]
) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mtepp",
        description="Minimum time-energy path planning for robot teams (IRL) and its MuJoCo "
        "validation harness.",
    )
    parser.add_argument("--version", action=_VersionAction)
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in commands:
        add(command, subparsers)
    return parser


def _stub(command: Command, subparsers: argparse._SubParsersAction) -> None:
    """The command's name and summary only; its arguments are parsed once it is imported."""
    subparsers.add_parser(command.name, help=command.summary, add_help=False)


def build_parser() -> argparse.ArgumentParser:
    """The complete ``mtepp`` argument parser (imports every subcommand's module)."""
    return _parser(COMMANDS, Command.add_to)


def import_mujoco_headless() -> None:
    """Import MuJoCo without binding an OpenGL context class, unless ``MUJOCO_GL`` is set.

    ``import mujoco`` picks a context class from ``MUJOCO_GL`` and, unset, loads GLFW (about a
    tenth of a second). The harness renders offscreen through
    :func:`harness.view.backend.use_backend`, which sets the class itself, so the command line
    imports MuJoCo with ``MUJOCO_GL=disable`` and unsets it again (a user's setting is kept).
    """
    if "mujoco" in sys.modules or os.environ.get("MUJOCO_GL"):
        return
    os.environ["MUJOCO_GL"] = "disable"
    try:
        importlib.import_module("mujoco")
    except ImportError:
        pass  # the command reports a missing MuJoCo itself
    finally:
        del os.environ["MUJOCO_GL"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mtepp`` console script; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    chosen, _ = _parser(COMMANDS, _stub).parse_known_args(argv)  # --help, --version exit here
    command = next(c for c in COMMANDS if c.name == chosen.command)
    args = _parser([command], Command.add_to).parse_args(argv)
    if command.simulates:
        import_mujoco_headless()
    try:
        return args.handler(args)
    except KeyboardInterrupt as exc:
        # SIGTERM (a CI timeout) arrives as harness.log.writer.Terminated: the shell's 128 + 15
        terminated = type(exc).__name__ == "Terminated"
        print("mtepp: terminated" if terminated else "mtepp: interrupted", file=sys.stderr)
        return 143 if terminated else 130
    except Exception as exc:
        status = report_error(exc)
        if status is None:
            raise  # a bug: its traceback is the report
        return status


if __name__ == "__main__":
    sys.exit(main())

"""``mtepp generate``: write a random, valid team scenario (MJCF) from a seed.

Usage::

    mtepp generate --robots N --seed S [--box M] [--safety-distance R] [--margin M]
                   [--min-trip M] [--max-trip M] [--max-wind V] [--out FILE]

The generator is :func:`harness.scenario.generate.generate_scenario`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from harness.cli.arguments import finite_number, positive_number, seed, whole_number
from harness.cli.outputs import Output, check_outputs
from harness.scenario.generate import GeneratorSettings, generate_scenario

__all__ = ["add_arguments", "register", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``mtepp generate``."""
    defaults = GeneratorSettings()
    parser.add_argument("--robots", type=whole_number(1), required=True, help="number of robots")
    parser.add_argument("--seed", type=seed, default=0, help="random seed (default: %(default)s)")
    parser.add_argument(
        "--box",
        type=positive_number,
        default=defaults.box,
        help="side of the square of starts and goals, m (default: %(default)s)",
    )
    parser.add_argument(
        "--safety-distance",
        type=positive_number,
        default=defaults.safety_distance,
        help="r_s, m (default: %(default)s)",
    )
    parser.add_argument(
        "--margin",
        type=finite_number,
        default=defaults.margin,
        help="starts are r_s + margin apart, m (default: %(default)s)",
    )
    parser.add_argument(
        "--min-trip",
        type=positive_number,
        default=defaults.min_trip,
        help="shortest start-goal distance, m (default: %(default)s)",
    )
    parser.add_argument(
        "--max-trip",
        type=positive_number,
        default=defaults.max_trip,
        help="longest start-goal distance, m (default: %(default)s)",
    )
    parser.add_argument(
        "--max-wind",
        type=finite_number,
        default=defaults.max_wind,
        help="largest constant wind speed, m/s (default: %(default)s)",
    )
    parser.add_argument(
        "--out", default="-", help="write the MJCF here, an .xml file (default -: standard output)"
    )


def run(args: argparse.Namespace) -> int:
    """Generate one scenario into ``--out`` (checked first) or standard output.

    Bad settings raise :class:`~harness.scenario.generate.GenerateError`, which the command
    line reports as one line with exit status 2.
    """
    out = Output("--out", args.out, suffixes=(".xml",), stdout=True, example="scenario.xml")
    check_outputs([out])
    settings = GeneratorSettings(
        box=args.box,
        safety_distance=args.safety_distance,
        margin=args.margin,
        min_trip=args.min_trip,
        max_trip=args.max_trip,
        max_wind=args.max_wind,
    )
    text = generate_scenario(n_robots=args.robots, seed=args.seed, settings=settings)
    if out.is_stdout:
        sys.stdout.write(text)
        return 0
    Path(args.out).write_text(text)
    print(f"wrote {args.out}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``mtepp generate`` to the CLI."""
    parser = subparsers.add_parser(
        "generate",
        help="write a random, valid team scenario (MJCF) from a seed",
        description="Write a random team scenario that mtepp validate accepts: starts and goals "
        "uniform in a square, starts r_s + margin apart, goals 2 r_s apart, trips between "
        "--min-trip and --max-trip, a constant wind up to --max-wind in the file. The same "
        "arguments give the same file, byte for byte.",
    )
    add_arguments(parser)
    parser.set_defaults(handler=run)

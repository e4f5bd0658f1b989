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

from harness.cli.arguments import positive_number, seed, whole_number
from harness.scenario.generate import GenerateError, GeneratorSettings, generate_scenario

__all__ = ["add_arguments", "register", "run"]

USAGE_ERROR = 2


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
        type=float,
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
        type=float,
        default=defaults.max_wind,
        help="largest constant wind speed, m/s (default: %(default)s)",
    )
    parser.add_argument(
        "--out", default=None, help="write the MJCF here (default: standard output)"
    )


def run(args: argparse.Namespace) -> int:
    """Generate one scenario; exit status 0, or 2 with one line on stderr for bad settings."""
    try:
        settings = GeneratorSettings(
            box=args.box,
            safety_distance=args.safety_distance,
            margin=args.margin,
            min_trip=args.min_trip,
            max_trip=args.max_trip,
            max_wind=args.max_wind,
        )
        text = generate_scenario(n_robots=args.robots, seed=args.seed, settings=settings)
    except GenerateError as error:
        print(f"mtepp generate: {error}", file=sys.stderr)
        return USAGE_ERROR
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        Path(args.out).write_text(text)
    except OSError as error:
        print(f"mtepp generate: cannot write --out {args.out!r}: {error.strerror}", file=sys.stderr)
        return USAGE_ERROR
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

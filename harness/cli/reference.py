"""``mtepp reference``: the offline optimum of a scenario with the wind known.

Usage::

    mtepp reference FILE [--wind SPEC] [--accounting team|per-robot] [--json OUT]
                         [--trajectory OUT.npz] [--nodes K] [--starts S] [--seed N]

The wind defaults to the scenario's ``mtepp_wind``. Only constant winds (``none``,
``constant:wx,wy``) define the problem this solver answers; any other kind is refused with a
one-line error. Without CasADi installed the command says how to install the extra.

``--json`` and ``--trajectory`` are checked before the solve
(:func:`harness.cli.outputs.check_outputs`); ``--json -`` writes the JSON to standard output and
the summary to standard error.

:data:`harness.cli.COMMANDS` lists the command; this module is imported when it runs.
"""

from __future__ import annotations

import argparse
import sys
from typing import TextIO

import numpy as np

from harness.cli.arguments import seed, whole_number
from harness.cli.outputs import STDOUT, Output, check_outputs
from harness.cli.results import write_json
from harness.scenario import load_scenario
from harness.wind import DISTURBANCE_HELP, DisturbanceError, parse_disturbance
from mtepp.optimum.reference import ReferenceError, ReferenceUnavailable, solve_reference

__all__ = ["ReferenceCommandError", "register", "run_reference", "wind_from_spec"]

USAGE_ERROR = 2


class ReferenceCommandError(ValueError):
    """The command's arguments do not define an offline reference problem."""


def wind_from_spec(text: str | None) -> tuple[np.ndarray, str]:
    """The constant wind of a disturbance spec, ``((2,) array, canonical text)``.

    Raises
    ------
    ReferenceCommandError
        The spec is not ``none`` or ``constant``.
    harness.wind.DisturbanceError
        The spec does not parse.
    """
    spec = parse_disturbance("none" if text is None else text)
    if spec.kind == "none":
        return np.zeros(2), spec.canonical
    if spec.kind == "constant":
        return np.array([spec.params["wx"], spec.params["wy"]], dtype=float), spec.canonical
    raise ReferenceCommandError(
        f"--wind '{spec.text}': the offline optimum needs a known constant wind, not "
        f"'{spec.kind}' (use e.g. 'constant:2,2'; for a random-constant wind pass the drawn "
        f"value as constant:wx,wy)"
    )


def run_reference(args: argparse.Namespace) -> int:
    """Handler of ``mtepp reference``; returns the exit status."""
    report = sys.stderr if args.json == STDOUT else sys.stdout
    outputs = [
        None if args.json is None else Output("--json", args.json, stdout=True, example="ref.json"),
        None
        if args.trajectory is None
        else Output("--trajectory", args.trajectory, appended_suffix=".npz", example="ref.npz"),
    ]
    check_outputs(outputs, inputs={"the scenario FILE": args.file})  # OutputError: exit 2
    try:
        scenario = load_scenario(args.file)
        wind, wind_text = wind_from_spec(args.wind if args.wind is not None else scenario.wind)
        result = solve_reference(
            scenario.problem,
            wind=wind,
            accounting=args.accounting,
            nodes=args.nodes,
            starts=args.starts,
            rng=args.seed,
        )
    except (ReferenceUnavailable, ReferenceError, ReferenceCommandError, DisturbanceError) as exc:
        print(f"mtepp reference: error: {exc}", file=sys.stderr)
        return USAGE_ERROR
    summary = {"scenario": str(args.file), "wind_spec": wind_text, **result.to_dict()}
    _print_summary(scenario.problem.robot_names, summary, stream=report)
    if args.json:
        write_json(args.json, summary)
    if args.trajectory:
        result.save_trajectory(args.trajectory)
    return 0 if result.converged else 1


def _print_summary(names: tuple[str, ...], summary: dict, *, stream: TextIO) -> None:
    def say(text: str) -> None:
        print(text, file=stream)

    say(
        f"{summary['scenario']}: offline optimum, {summary['accounting']} accounting, "
        f"wind {summary['wind_spec']}"
    )
    say(f"  J = {summary['J']:.3f}   energy = {summary['energy']:.3f}")
    if "T" in summary:
        say(f"  T = {summary['T']:.2f} s")
    else:
        times = ", ".join(f"{n} {t:.2f} s" for n, t in zip(names, summary["arrival_times"]))
        say(f"  arrival: {times}")
    grid = summary["grid"]
    if summary["min_separation"] is not None:
        say(
            f"  min separation {summary['min_separation']:.3f} m (exact, between nodes "
            f"included; worst dip {grid['worst_between_node_dip_m']:.3f} m)"
        )
    say(f"  max |u| {summary['max_abs_u']:.3f}")
    say(
        f"  {'converged' if summary['converged'] else 'NOT converged: ' + summary['message']}, "
        f"best of {summary['starts']} starts reached by {summary['best_hits']}, "
        f"{grid['intervals']} intervals, {summary['solve_time_s']:.1f} s"
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``reference`` to the ``mtepp`` command line."""
    parser = subparsers.add_parser(
        "reference",
        help="offline optimum with the wind known (needs the 'reference' extra)",
        description="Solve Problem 1 (eq. 3) offline with CasADi/IPOPT, the wind known: the "
        "lower bound every controller is measured against.",
        epilog=DISTURBANCE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("file", metavar="FILE")
    parser.add_argument(
        "--wind", metavar="SPEC", help="constant wind (default: the scenario's mtepp_wind)"
    )
    parser.add_argument("--accounting", default="team", choices=("team", "per-robot"))
    parser.add_argument(
        "--nodes", type=whole_number(1), default=120, help="shooting intervals (120)"
    )
    parser.add_argument(
        "--starts", type=whole_number(1), default=64, help="most multi-start guesses (64)"
    )
    parser.add_argument("--seed", type=seed, default=0, help="seed of sampled starts")
    parser.add_argument(
        "--json", metavar="OUT", help="write the summary as JSON ('-': standard output)"
    )
    parser.add_argument("--trajectory", metavar="OUT.npz", help="write the optimal trajectory")
    parser.set_defaults(handler=run_reference)

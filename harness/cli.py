"""``mtepp``: the command line.

``mtepp validate FILE`` checks a scenario; ``mtepp run FILE`` runs one episode and reports it.
Every failure the user can fix is one line on stderr and exit status 2; nothing prints a
traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
from pathlib import Path

from harness.arguments import positive_number, whole_number
from harness.baselines import PeerUnavailable
from harness.controllers import (
    CONTROLLERS,
    ControllerOptions,
    UnknownControllerError,
    make_controller,
)
from harness.disturbance import DISTURBANCE_HELP, DisturbanceError, parse_disturbance
from harness.runner import ControllerError, EpisodeResult, RunSettings, run_episode
from harness.scenario import ScenarioError, check_control_period, check_scenario, load_scenario
from harness.world import COUPLINGS, CouplingError
from mtepp.problem import ProblemError

__all__ = ["main"]

USAGE_ERROR = 2

COMMAND_MODULES: tuple[str, ...] = (
    "harness.reference_command",
    "harness.replay",
    "harness.montecarlo",
    "harness.gates",
)
"""Modules that add a subcommand: each has ``register(subparsers) -> None``."""


class UsageError(Exception):
    """A problem the user can fix; printed as one line, exit status 2."""


def _validate(args: argparse.Namespace) -> int:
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


def _format_time(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def format_result(result: EpisodeResult) -> str:
    """The short table ``mtepp run`` prints."""
    data = result.to_dict()
    lines = [
        f"scenario {data['scenario']}  controller {data['controller']}  "
        f"wind {data['disturbance']['spec']} ({data['disturbance']['coupling']})",
        f"{'robot':<12}{'arrived':>8}{'T (s)':>10}",
    ]
    for name, arrived, t in zip(data["robots"], data["arrived"], data["arrival_times"]):
        lines.append(f"{name:<12}{'yes' if arrived else 'NO':>8}{_format_time(t):>10}")

    def number(value: object, fmt: str = ".2f") -> str:
        return "-" if value is None else format(value, fmt)

    lines += [
        f"J_team {number(data['J_team'])}   J_per_robot {number(data['J_per_robot'])}   "
        f"V {number(data['V'])}   |J-V|/J team {number(data['gap_team'], '.1%')}, "
        f"per robot {number(data['gap_per_robot'], '.1%')}",
        f"min separation {number(data['min_separation'])} m (safety distance "
        f"{data['safety_distance']:g} m, worst margin {number(data['worst_margin'])} m)   "
        f"violations {data['violations']}",
        f"max |u| {data['max_abs_u']:.3f} (bound {data['input_bound']:g})   "
        f"wall time {data['wall_time_s']:.2f} s",
    ]
    learner = data["learner"]
    if learner and learner.get("mode") not in (None, "none"):
        shown = ("mode", "time_cost", "converged", "iterations", "weight_change", "basis_size")
        fields = [f"{key} {_short(learner[key])}" for key in shown if key in learner]
        lines.append("learner: " + ", ".join(fields))
        if learner.get("reason"):
            lines.append(f"  {learner['reason']}")
    return "\n".join(lines)


def _short(value: object) -> str:
    return format(value, ".4g") if isinstance(value, float) else str(value)


def _json_default(value: object) -> object:
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _clean(value: object) -> object:
    """Non-finite floats become null so the JSON is standard."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def write_json(path: str | Path, payload: dict) -> None:
    """Write ``payload`` as standard JSON (``NaN``/``inf`` as null)."""
    text = json.dumps(_clean(payload), indent=2, default=_json_default, allow_nan=False)
    Path(path).write_text(text + "\n")


def _writable(path: str | None, flag: str) -> None:
    if path is None:
        return
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: folder {parent} does not exist (create it first)")


def _run(args: argparse.Namespace) -> int:
    for flag in ("json", "trajectory", "video", "mcap"):
        _writable(getattr(args, flag), f"--{flag}")
    scenario = load_scenario(args.file)
    spec = parse_disturbance(args.wind) if args.wind else None
    options = ControllerOptions(
        episodes=args.episodes, safety_filter=args.safety_filter, time_cost=args.time_cost
    )
    controller = make_controller(args.controller, options)
    check_control_period(scenario, controller.control_period, args.controller)
    logger = None
    if args.mcap:
        from harness.log import McapLogger

        logger = McapLogger(args.mcap, scenario, command=["mtepp", *sys.argv[1:]])
    result = None
    try:
        result = run_episode(
            scenario,
            controller,
            disturbance=spec,
            settings=RunSettings(duration=args.duration, coupling=args.coupling),
            rng=args.seed,
            episodic=args.episodes is not None,
            observers=[logger] if logger else (),
        )
    finally:
        if logger is not None:
            logger.close(result)  # a valid file even when the run was interrupted
    print(format_result(result))
    if args.json:
        write_json(args.json, result.to_dict())
    if args.trajectory:
        result.trajectory.save(args.trajectory)
    if args.plots:
        from harness.plots import write_run_plots

        for path in write_run_plots(scenario, result, args.plots):
            print(f"wrote {path}")
    if args.video or args.frames:
        from harness.render import render_run

        render_run(
            scenario, result, video=args.video, frames_dir=args.frames, speed=args.video_speed
        )
        print(f"wrote {args.video or args.frames}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``mtepp`` argument parser."""
    parser = argparse.ArgumentParser(
        prog="mtepp",
        description="Minimum time-energy path planning for robot teams (IRL) and its MuJoCo "
        "validation harness.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    validate = commands.add_parser(
        "validate",
        help="check scenario files",
        description="Check MJCF scenarios; exit 2 on errors.",
    )
    validate.add_argument("files", nargs="+", metavar="FILE")
    validate.set_defaults(handler=_validate)

    run = commands.add_parser(
        "run",
        help="run one episode",
        description="Run one episode of a controller on a scenario and report it.",
        epilog=DISTURBANCE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("file", metavar="FILE")
    run.add_argument(
        "--controller",
        default="irl",
        choices=sorted(CONTROLLERS),
        help="irl: the learning planner (default); pd, cbf, orca: baselines and peers",
    )
    run.add_argument(
        "--wind", metavar="SPEC", help="disturbance (default: the scenario's mtepp_wind)"
    )
    run.add_argument("--coupling", default="current", choices=COUPLINGS)
    run.add_argument("--duration", type=positive_number, default=80.0, metavar="SECONDS")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument(
        "--episodes",
        type=whole_number(1),
        metavar="K",
        help="learn over K simulated episodes first (episodic mode)",
    )
    run.add_argument(
        "--safety-filter",
        action="store_true",
        help="filter inputs through the explicit safety layer (reported)",
    )
    run.add_argument(
        "--time-cost",
        choices=("per-robot", "team"),
        help="time term the learner optimises: per-robot sum_i tanh(|e_i|^2) (default) or the "
        "paper's team-stacked tanh(|e|^2) (irl only)",
    )
    run.add_argument("--json", metavar="OUT", help="write the result as JSON")
    run.add_argument("--trajectory", metavar="OUT.npz", help="write the sampled trajectory")
    run.add_argument("--video", metavar="OUT.mp4", help="render the run offscreen (.mp4 or .gif)")
    run.add_argument("--frames", metavar="DIR", help="render the run as PNG frames")
    run.add_argument(
        "--video-speed",
        type=positive_number,
        default=4.0,
        metavar="X",
        help="simulated seconds per video second (default 4: an 80 s run is a 20 s video)",
    )
    run.add_argument("--plots", metavar="DIR", help="write plots like the paper's Fig. 3")
    run.add_argument("--mcap", metavar="OUT.mcap", help="log the run for Foxglove")
    run.set_defaults(handler=_run)

    for module in COMMAND_MODULES:
        importlib.import_module(module).register(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mtepp`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except ScenarioError as exc:
        for finding in exc.findings:
            if finding.severity == "error":
                print(f"{exc.path}: {finding}", file=sys.stderr)
        return USAGE_ERROR
    except (
        UsageError,
        DisturbanceError,
        ProblemError,
        CouplingError,
        UnknownControllerError,
        PeerUnavailable,
    ) as exc:
        print(f"mtepp: error: {exc}", file=sys.stderr)
        return USAGE_ERROR
    except ControllerError as exc:
        print(f"mtepp: controller failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("mtepp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

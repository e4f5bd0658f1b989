"""``mtepp run FILE``: one episode of a controller on a scenario, reported and saved.

Every output (``--json``, ``--trajectory``, ``--video``, ``--frames``, ``--plots``, ``--mcap``)
is checked before the scenario is simulated (:func:`harness.cli.outputs.check_outputs`), and so are
the render backend and the plotting library when they are asked for; the run's table is printed
before any file is written, and a file that still fails to write does not stop the others.

``--json -`` writes the JSON to standard output; the human table and the ``wrote ...`` lines
then go to standard error, so standard output is exactly one JSON document. Progress lines
(long simulations, renders) always go to standard error.

Importing this module is cheap: the simulator, the learner and the renderer are imported when
the command runs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from harness.cli.arguments import (
    MAX_DURATION,
    duration,
    fault_spec,
    positive_number,
    seed,
    whole_number,
)
from harness.cli.outputs import STDOUT, Output, OutputError, check_outputs
from harness.cli.progress import SimulationProgress, render_progress
from harness.cli.results import format_result, write_json
from harness.controllers import CONTROLLERS, controller_name
from harness.faults import FAULT_HELP
from harness.wind import DISTURBANCE_HELP

if TYPE_CHECKING:
    pass

__all__ = ["COUPLING_CHOICES", "MAX_VIDEO_FRAMES", "register"]

COUPLING_CHOICES = ("current", "force")
"""``harness.world.COUPLINGS``, spelled out so ``mtepp run --help`` needs no MuJoCo (a test
keeps the two equal)."""

VIDEO_FPS = 30
"""Frames per second of ``--video`` / ``--frames`` (``render_run``'s default)."""

MAX_VIDEO_FRAMES = 108_000
"""Most frames a render may have (an hour of video at 30 fps); more is refused before the run."""


def _outputs(args: argparse.Namespace) -> list[Output | None]:
    video_suffixes: tuple[str, ...] = ()
    if args.video is not None:
        from harness.view.render import VIDEO_SUFFIXES

        video_suffixes = VIDEO_SUFFIXES

    def given(flag: str, path: str | None, **kind: object) -> Output | None:
        return None if path is None else Output(flag, path, **kind)

    return [
        given("--json", args.json, stdout=True, example="run.json"),
        given("--trajectory", args.trajectory, appended_suffix=".npz", example="run.npz"),
        given("--video", args.video, suffixes=video_suffixes, example="run.mp4"),
        given("--frames", args.frames, folder=True),
        given("--plots", args.plots, folder=True),
        given("--mcap", args.mcap, example="run.mcap"),
    ]


def _check_before_running(args: argparse.Namespace) -> None:
    """Everything that could fail after the run, checked before it."""
    check_outputs(_outputs(args), inputs={"the scenario FILE": args.file})
    if args.video or args.frames:
        frames = args.duration * VIDEO_FPS / args.video_speed
        if frames > MAX_VIDEO_FRAMES:
            raise OutputError(
                f"--video-speed {args.video_speed:g}: a {args.duration:g} s run would be "
                f"{frames:.0f} frames (at most {MAX_VIDEO_FRAMES}); raise --video-speed"
            )
        from harness.view.backend import gl_backend

        gl_backend()  # RenderError naming what to install, before minutes of simulation
    if args.plots:
        try:
            import harness.view.plots  # noqa: F401  (matplotlib)
        except ImportError as exc:
            raise OutputError(f"--plots needs matplotlib (pip install matplotlib): {exc}") from None


def _write(what: str, write: Callable[[], object], failures: list[str]) -> None:
    """Write one output; a failure is reported and the other outputs are still written."""
    try:
        write()
    except OSError as exc:
        failures.append(what)
        print(f"mtepp: error: could not write {what}: {exc}", file=sys.stderr)


def run_command(args: argparse.Namespace) -> int:
    """Handler of ``mtepp run``; returns the exit status."""
    report = sys.stderr if args.json == STDOUT else sys.stdout
    _check_before_running(args)

    from harness.controllers import ControllerOptions, make_controller
    from harness.faults import check_fault_robots, parse_faults
    from harness.runner import RunSettings, run_episode
    from harness.scenario import check_control_period, load_scenario
    from harness.wind import parse_disturbance

    scenario = load_scenario(args.file)
    spec = parse_disturbance(args.wind) if args.wind else None
    faults = parse_faults(args.fault)
    check_fault_robots(faults, scenario.problem.robot_names, scenario.name)  # before the run
    options = ControllerOptions(
        episodes=args.episodes,
        safety_filter=args.safety_filter,
        time_cost=args.time_cost,
        stop_barrier=args.stop_barrier,
    )
    controller = make_controller(args.controller, options)
    check_control_period(scenario, controller.control_period, args.controller)
    settings = RunSettings(duration=args.duration, coupling=args.coupling)
    progress = SimulationProgress(
        f"{Path(args.file).name} with {args.controller}", args.duration, stream=sys.stderr
    )
    if args.episodes is not None:
        progress.reported = True  # learning first takes a while: say so now, and when done
        progress.say(
            f"learning over {args.episodes} episode(s), then simulating {args.duration:g} s of "
            f"{progress.label}"
        )
    logger = None
    if args.mcap:
        from harness.log.writer import McapLogger

        logger = McapLogger(args.mcap, scenario, command=["mtepp", *sys.argv[1:]])
    observers = [progress] if logger is None else [logger, progress]
    result = None
    try:
        result = run_episode(
            scenario,
            controller,
            disturbance=spec,
            faults=faults,
            settings=settings,
            rng=args.seed,
            episodic=args.episodes is not None,
            observers=observers,
        )
    finally:
        if logger is not None:
            logger.close(result)  # a valid file even when the run was interrupted
    progress.finish()
    print(format_result(result), file=report, flush=True)
    failures: list[str] = []
    if logger is not None:
        print(f"wrote {args.mcap}", file=report)
    if args.json:
        _write(f"--json {args.json}", lambda: write_json(args.json, result.to_dict()), failures)
    if args.trajectory:
        _write(
            f"--trajectory {args.trajectory}",
            lambda: result.trajectory.save(args.trajectory),
            failures,
        )
    if args.plots:
        from harness.view.plots import write_run_plots

        def plots() -> None:
            for path in write_run_plots(scenario, result, args.plots):
                print(f"wrote {path}", file=report)

        _write(f"--plots {args.plots}", plots, failures)
    if args.video or args.frames:
        from harness.view.render import render_run

        target = " and ".join(p for p in (args.video, args.frames) if p)
        _write(
            target,
            lambda: render_run(
                scenario,
                result,
                video=args.video,
                frames_dir=args.frames,
                fps=VIDEO_FPS,
                speed=args.video_speed,
                progress=render_progress(target, stream=sys.stderr),
            ),
            failures,
        )
        if target not in failures:
            print(f"wrote {target}", file=report)
    return 1 if failures else 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``mtepp run`` to the command line."""
    run = subparsers.add_parser(
        "run",
        help="run one episode",
        description="Run one episode of a controller on a scenario and report it.\n"
        "Every output path is checked before the run. --json - writes the JSON to standard\n"
        "output (the table then goes to standard error); progress goes to standard error.",
        epilog=f"{DISTURBANCE_HELP}\n\n{FAULT_HELP}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("file", metavar="FILE")
    run.add_argument(
        "--controller",
        default="irl",
        type=controller_name,
        metavar="NAME",
        help=f"{', '.join(sorted(CONTROLLERS))} or package.module:factory (irl: the learning "
        "planner, default; pd, cbf, orca: baselines and peers; a factory takes "
        "ControllerOptions and returns a controller)",
    )
    run.add_argument(
        "--wind", metavar="SPEC", help="disturbance (default: the scenario's mtepp_wind)"
    )
    run.add_argument(
        "--fault",
        type=fault_spec,
        action="append",
        default=[],
        metavar="SPEC",
        help="a fault of the sensors, the link or the motors, hidden from the controller "
        "(repeat for several; e.g. noise:position=0.5,velocity=0.1, latency:2, "
        "degrade:strength=0.7, stop:start=10,end=40)",
    )
    run.add_argument("--coupling", default="current", choices=COUPLING_CHOICES)
    run.add_argument(
        "--duration",
        type=duration,
        default=80.0,
        metavar="SECONDS",
        help=f"simulated seconds, at most {MAX_DURATION:g} (default 80)",
    )
    run.add_argument("--seed", type=seed, default=0, metavar="N", help="0 <= N < 2**63 (default 0)")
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
        "--stop-barrier",
        action="store_true",
        help="keep room to brake should a neighbour stop dead where it is (irl only; costs "
        "time in crowded crossings, docs/faults.md)",
    )
    run.add_argument(
        "--time-cost",
        choices=("per-robot", "team"),
        help="time term the learner optimises: per-robot sum_i tanh(|e_i|^2) (default) or the "
        "paper's team-stacked tanh(|e|^2) (irl only)",
    )
    run.add_argument(
        "--json", metavar="OUT", help="write the result as JSON ('-': standard output)"
    )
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
    run.set_defaults(handler=run_command)

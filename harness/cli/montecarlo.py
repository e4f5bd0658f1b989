"""``mtepp montecarlo``: the command that runs a suite (:func:`harness.suite.run_suite`).

Exit status: 0 the suite ran (gate it with ``mtepp check``), 1 every run raised an error, 2 bad
input, a folder that holds another suite, or a folder in use.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from harness.cli.arguments import duration, fault_spec, positive_number, seed, whole_number
from harness.faults import FAULT_HELP
from harness.suite.config import (
    DEFAULT_BATCH,
    DEFAULT_CONTROLLER,
    SuiteConfig,
    SuiteError,
)
from harness.suite.results import read_results
from harness.suite.run_suite import run_suite
from harness.suite.statistics import format_summary
from harness.wind import DISTURBANCE_HELP
from harness.world import COUPLINGS

__all__ = ["register"]


def _suite_plotter() -> Callable[[Sequence[Mapping[str, object]], Path], list[Path]]:
    """:func:`harness.view.suite_plots.write_suite_plots`, or a :class:`SuiteError` saying what to
    install.
    """
    try:
        from harness.view.suite_plots import write_suite_plots
    except ImportError as exc:
        raise SuiteError(f"--plots needs matplotlib (pip install matplotlib): {exc}") from None
    return write_suite_plots


def _render_and_report(
    args: argparse.Namespace, config: SuiteConfig, out: Path, summary: dict
) -> None:
    from harness.report.pages import write_report
    from harness.report.rerun import choose_runs, render_runs

    if args.render:
        chosen = choose_runs(
            read_results(out / "results.jsonl"), args.render, limit=args.render_limit
        )
        if not chosen:
            print(f"--render {args.render}: no run to render")
        render_runs(
            config,
            out,
            chosen,
            video_speed=args.render_speed,
            policy_cache=args.policy_cache,
            announce=lambda line: print(f"mtepp: {line}", file=sys.stderr, flush=True),
        )
    for path in write_report(out, summary):
        print(f"wrote {path}")


def _montecarlo_command(args: argparse.Namespace) -> int:
    # bad input raises (ScenarioError, SuiteError, DisturbanceError, ...): the command line's
    # one error table reports it as one line with exit status 2, before any run
    write_suite_plots = _suite_plotter() if args.plots else None  # fail before the runs
    if args.render:
        from harness.view.backend import gl_backend

        gl_backend()  # RenderError (exit 2) before the runs, not after them
        _suite_plotter()  # the rendered runs' plots need matplotlib too
    config = SuiteConfig(
        scenario=args.file,
        runs=args.runs,
        disturbance=args.disturbance,
        coupling=args.coupling,
        controller=args.controller,
        seed=args.seed,
        duration=args.duration,
        episodes=args.episodes,
        safety_filter=args.safety_filter,
        stop_barrier=args.stop_barrier,
        learn_disturbance=args.learn_disturbance,
        faults=tuple(args.fault),
    )
    out = Path(args.out or f"montecarlo-{Path(args.file).stem}-seed{args.seed}")
    summary = run_suite(
        config,
        out=out,
        workers=args.workers,
        executor=args.executor,
        progress=not args.quiet,
        retry_errors=args.retry_errors,
        relearn=args.relearn,
        policy_cache=args.policy_cache,
        batch=args.batch,
    )
    print(format_summary(summary))
    print(f"wrote {out / 'results.jsonl'} and {out / 'summary.json'}")
    if write_suite_plots is not None:
        paths = write_suite_plots(read_results(out / "results.jsonl"), out / "plots")
        for path in paths:
            print(f"wrote {path}")
        if not paths:
            print(f"no plots written: no finished run in {out / 'results.jsonl'} has data to plot")
    if args.render or args.report:
        _render_and_report(args, config, out, summary)
    if summary["completed"] == 0:
        print(
            f"mtepp: error: every run of the suite raised an error ({summary['errors']} of "
            f"{summary['runs']}; see error_runs in {out / 'summary.json'}); fix the cause, then "
            "rerun with --retry-errors",
            file=sys.stderr,
        )
        return 1
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``mtepp montecarlo`` to the CLI's subcommands."""
    parser = subparsers.add_parser(
        "montecarlo",
        help="run a Monte Carlo suite over disturbance draws",
        description="Run N episodes of a controller under N draws of a disturbance, resumable, "
        "in parallel; write DIR/results.jsonl (a line per run) and DIR/summary.json "
        "(success and collision rates with exact 95% bounds, safety margins, costs). "
        "Exit status: 0 the suite ran (check its gates with mtepp check), 1 every run "
        "raised an error, 2 bad input or a folder that holds another suite or is in use.",
        epilog=f"{DISTURBANCE_HELP}\n\n{FAULT_HELP}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("file", metavar="FILE")
    parser.add_argument("--runs", type=whole_number(1), required=True, metavar="N")
    parser.add_argument("--disturbance", required=True, metavar="SPEC")
    parser.add_argument(
        "--fault",
        type=fault_spec,
        action="append",
        default=[],
        metavar="SPEC",
        help="a fault drawn per run from its seed and recorded in each record, hidden from the "
        "controller (repeat for several; e.g. noise:position=0.5,velocity=0.1, latency:2, "
        "degrade:strength=0.7, stop:start=10,end=40)",
    )
    parser.add_argument("--coupling", default="current", choices=COUPLINGS)
    parser.add_argument(
        "--controller",
        default=DEFAULT_CONTROLLER,
        metavar="NAME",
        help=f"registered name ({DEFAULT_CONTROLLER}: the learning planner, default; pd, cbf, "
        "orca) or package.module:factory",
    )
    parser.add_argument("--seed", type=seed, default=0, metavar="S")
    parser.add_argument("--duration", type=duration, default=80.0, metavar="SECONDS")
    parser.add_argument(
        "--out", metavar="DIR", help="suite folder (default montecarlo-<scenario>-seed<S>)"
    )
    parser.add_argument(
        "--workers",
        type=whole_number(1),
        metavar="K",
        help="local processes (default: all cores; never more than the cores or the runs; "
        "1 runs in this process)",
    )
    parser.add_argument("--executor", default="local", metavar="local|dask://HOST:PORT")
    parser.add_argument(
        "--batch",
        type=whole_number(1),
        default=DEFAULT_BATCH,
        metavar="B",
        help=f"runs a worker steps together in lockstep (default {DEFAULT_BATCH}; 1: each run "
        "alone); the records are the same for every B, only the throughput changes",
    )
    parser.add_argument(
        "--episodes",
        type=whole_number(1),
        metavar="K",
        help="episodic learning over K simulated episodes (learned once, cached)",
    )
    parser.add_argument(
        "--learn-disturbance",
        metavar="SPEC",
        help="wind of the learning session (default: the scenario's mtepp_wind)",
    )
    parser.add_argument("--relearn", action="store_true", help="ignore the policy cache")
    parser.add_argument(
        "--policy-cache",
        metavar="DIR",
        help="learned-state cache (default ~/.cache/mtepp/policies)",
    )
    parser.add_argument("--safety-filter", action="store_true")
    parser.add_argument(
        "--stop-barrier",
        action="store_true",
        help="the learner keeps room to brake should a neighbour stop dead (irl only)",
    )
    parser.add_argument(
        "--retry-errors", action="store_true", help="rerun the runs recorded as errors"
    )
    parser.add_argument(
        "--quiet",
        action="store_true",
        help="no progress (a bar on a terminal; otherwise a line every 5%% of the runs or 30 s)",
    )
    parser.add_argument(
        "--render",
        choices=("worst", "failures", "all"),
        help="after the suite, run again (bit-identical, from their seeds) the run with the "
        "smallest margin and the costliest (worst), every run that crossed r_s, left a robot "
        "away or raised (failures), or every run (all), with a video, plots and an MCAP log "
        "into DIR/runs/run-<k>/, and write DIR/report.md and DIR/report.html",
    )
    parser.add_argument(
        "--render-limit",
        type=whole_number(1),
        default=5,
        metavar="N",
        help="render at most N runs, the worst first (default 5)",
    )
    parser.add_argument(
        "--render-speed",
        type=positive_number,
        default=4.0,
        metavar="X",
        help="simulated seconds per second of the rendered videos (default 4)",
    )
    parser.add_argument(
        "--report",
        action="store_true",
        help="write DIR/report.md and DIR/report.html (with --render, always)",
    )
    parser.add_argument(
        "--plots",
        action="store_true",
        help="write DIR/plots/suite_*.png: safety margins (histogram, against wind direction "
        "and speed), costs (histograms, against wind speed)",
    )
    parser.set_defaults(handler=_montecarlo_command)

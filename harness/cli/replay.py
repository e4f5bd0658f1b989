"""``mtepp replay LOG.mcap --plots DIR``: the plots of a run from its MCAP log alone.

:data:`harness.cli.COMMANDS` lists the subcommand; ``--plots`` is checked before the log is read
(:func:`harness.cli.outputs.check_outputs`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from harness.log.reader import LogError, LoggedRun, read_log
from harness.view.plots import write_trajectory_plots

__all__ = ["register", "replay"]


def replay(log: str | Path, plots: str | Path) -> list[Path]:
    """Regenerate the run plots of ``log`` into the folder ``plots``.

    A log cut short (its writer killed) is plotted up to its last flushed sample; see
    :func:`harness.log.reader.read_log`.

    Parameters
    ----------
    log : str or Path
        An MCAP file written by :class:`harness.log.writer.McapLogger`.
    plots : str or Path
        Output folder (created if missing).

    Returns
    -------
    list of Path
        The files written (the same names as ``mtepp run --plots``).
    """
    return _plot(read_log(log), plots)


def _plot(run: LoggedRun, plots: str | Path) -> list[Path]:
    summary = run.summary
    title = run.scenario_name
    if summary:
        title = f"{summary.get('scenario', title)} · {summary.get('controller', '')}"
    elif run.status == "interrupted":
        title = f"{title} (interrupted)"
    elif run.status == "truncated":
        title = f"{title} (log cut at t = {run.truncated_at:.2f} s)"
    return write_trajectory_plots(
        run.problem,
        run.trajectory,
        plots,
        summary=summary,
        learner_history=run.learner_history,
        title=title,
    )


def _replay(args: argparse.Namespace) -> int:
    from harness.cli.outputs import Output, check_outputs

    check_outputs([Output("--plots", args.plots, folder=True)], inputs={"the log": args.log})
    try:
        run = read_log(args.log)
    except LogError as exc:
        print(f"mtepp: error: {exc}", file=sys.stderr)
        return 2
    if run.status == "truncated":
        print(
            f"log {args.log}: truncated at t = {run.truncated_at:.2f} s (the file ends without "
            f"MCAP's footer: the run was killed); plotting its {len(run.trajectory.times)} "
            "samples up to there"
        )
    paths = _plot(run, args.plots)
    for path in paths:
        print(f"wrote {path}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``replay`` to the ``mtepp`` command line."""
    parser = subparsers.add_parser(
        "replay",
        help="regenerate the plots of a run from its MCAP log",
        description="Read an MCAP log written by `mtepp run --mcap` and write the same plots "
        "as `mtepp run --plots`, from the log alone.",
    )
    parser.add_argument("log", metavar="LOG.mcap")
    parser.add_argument("--plots", metavar="DIR", required=True, help="output folder")
    parser.set_defaults(handler=_replay)

"""``mtepp check``: CI gates on a suite's ``summary.json`` (:mod:`harness.suite.gates`).

Exit status: 0 every gate holds, 1 one fails, 2 a summary is missing, malformed or inconsistent,
or the baseline is another suite.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path

from harness.cli.arguments import finite_number, fraction, whole_number
from harness.suite.gates import (
    Gate,
    SummaryError,
    baseline_differences,
    bound_statement,
    evaluate_gates,
    format_gates,
    load_summary,
    runs_needed,
    success_statement,
)

__all__ = ["register"]


def _load_baseline(args: argparse.Namespace, summary: Mapping[str, object]) -> dict | None:
    if not args.baseline:
        return None
    baseline = load_summary(args.baseline, flag="--baseline")
    if int(baseline["completed"]) == 0:
        raise SummaryError(
            f"--baseline {args.baseline}: 0 completed runs, so nothing to compare against "
            "(give the summary of a suite whose runs completed)"
        )
    differences = baseline_differences(summary, baseline)
    if differences and not args.allow_different_baseline:
        raise SummaryError(
            f"--baseline {args.baseline} is another suite than {args.summary} "
            f"({'; '.join(differences)}); compare suites of the same scenario, controller and "
            "disturbance, or pass --allow-different-baseline"
        )
    return baseline


def _write_reports(args: argparse.Namespace, gates: Sequence[Gate], summary: Mapping) -> None:
    """``--junit`` and ``--summary-markdown`` (appended, as ``$GITHUB_STEP_SUMMARY`` expects)."""
    from harness.suite.ci_report import junit_xml, summary_markdown

    if args.junit:
        Path(args.junit).write_text(junit_xml(gates, summary))
    if args.summary_markdown:
        with Path(args.summary_markdown).open("a") as stream:
            stream.write(summary_markdown(gates, summary))
    if args.report:
        from harness.report.pages import write_report

        folder = Path(args.summary)
        folder = folder if folder.is_dir() else folder.parent
        for path in write_report(folder, summary, gates=gates):
            print(f"wrote {path}")


def _check_command(args: argparse.Namespace) -> int:
    from harness.cli.outputs import Output, check_outputs

    junit, markdown = args.junit, args.summary_markdown
    inputs = {"the SUMMARY": args.summary}
    if args.baseline:
        inputs["the --baseline summary"] = args.baseline
    check_outputs(  # OutputError: exit 2, before anything is read
        [
            Output("--junit", junit, suffixes=(".xml",), example="gates.xml") if junit else None,
            Output("--summary-markdown", markdown, example="summary.md") if markdown else None,
        ],
        inputs=inputs,
    )
    # a missing, malformed or incomparable summary raises SummaryError: exit 2, one line
    summary = load_summary(args.summary)
    baseline = _load_baseline(args, summary)
    gates = evaluate_gates(
        summary,
        min_margin=args.min_margin,
        max_collision_rate=args.max_collision_rate,
        min_success_rate=args.min_success_rate,
        max_goal_drift=args.max_goal_drift,
        max_errors=args.max_errors,
        allow_incomplete=args.allow_incomplete,
        baseline=baseline,
        tolerance=args.tolerance,
        margin_tolerance=args.margin_tolerance,
    )
    print(format_gates(gates))
    collisions, completed = int(summary["collisions"]), int(summary["completed"])
    print(bound_statement(collisions, completed))
    if args.min_success_rate is not None:
        print(success_statement(int(summary["successes"]), int(summary["finished"])))
    failed = [g for g in gates if not g.passed]
    if (
        args.max_collision_rate is not None
        and collisions == 0
        and any(g.name.startswith("collision") for g in failed)
    ):
        print(
            f"(showing a rate below {args.max_collision_rate:.2%} at 95% needs at least "
            f"{runs_needed(args.max_collision_rate)} collision-free runs)"
        )
    print("all gates hold" if not failed else f"{len(failed)} gate(s) failed")
    _write_reports(args, gates, summary)
    return 1 if failed else 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``mtepp check`` to the CLI's subcommands."""
    parser = subparsers.add_parser(
        "check",
        help="gate CI on a Monte Carlo summary",
        description="Check a mtepp montecarlo summary.json against thresholds: exit 0 when "
        "every gate holds, 1 when one fails (a suite without a completed run always fails), "
        "2 when a file is missing, malformed or inconsistent, or the baseline is another suite.",
    )
    parser.add_argument("summary", metavar="SUMMARY", help="DIR/summary.json (or DIR)")
    parser.add_argument(
        "--junit",
        metavar="FILE.xml",
        help="also write the verdicts as JUnit XML: one test case per gate, a failure with the "
        "measured value, the threshold and the worst run's command",
    )
    parser.add_argument(
        "--report",
        action="store_true",
        help="also write the suite folder's report.md and report.html with these gates (and "
        "the runs mtepp montecarlo --render rendered)",
    )
    parser.add_argument(
        "--summary-markdown",
        metavar="FILE",
        help="also append a Markdown summary (the gates, key numbers, the worst run's command), "
        "e.g. to $GITHUB_STEP_SUMMARY",
    )
    parser.add_argument(
        "--min-margin",
        type=finite_number,
        metavar="M",
        help="worst margin min_separation - r_s at least M metres",
    )
    parser.add_argument(
        "--max-collision-rate",
        type=fraction,
        metavar="P",
        help="95%% Clopper-Pearson upper bound on the collision rate at most P",
    )
    parser.add_argument(
        "--min-success-rate",
        type=fraction,
        metavar="P",
        help="95%% Clopper-Pearson lower bound on the success rate at least P (errors count "
        "as failures; 20 successes in 20 runs show 86.1%%)",
    )
    parser.add_argument(
        "--max-goal-drift",
        type=finite_number,
        metavar="M",
        help="no robot more than M metres from its goal after it first reached it, in any run "
        "(gusts pushing parked robots away)",
    )
    parser.add_argument(
        "--max-errors",
        type=whole_number(0),
        default=0,
        metavar="N",
        help="runs that raised allowed (default 0)",
    )
    parser.add_argument(
        "--allow-incomplete", action="store_true", help="do not fail a suite with pending runs"
    )
    parser.add_argument(
        "--baseline",
        metavar="OLD_SUMMARY",
        help="flag regressions of the worst margin and success rate against a summary of the "
        "same suite (same scenario files, controller, disturbance, coupling, duration, "
        "learning; the seed and runs may differ)",
    )
    parser.add_argument(
        "--allow-different-baseline",
        action="store_true",
        help="compare with a --baseline of another suite anyway",
    )
    parser.add_argument(
        "--tolerance",
        type=fraction,
        default=0.05,
        metavar="T",
        help="allowed drop vs baseline: success rate by T, worst margin by "
        "T x |baseline margin| (default 0.05)",
    )
    parser.add_argument(
        "--margin-tolerance",
        type=finite_number,
        metavar="M",
        help="allowed drop of the worst margin vs baseline, metres (overrides T)",
    )
    parser.set_defaults(handler=_check_command)

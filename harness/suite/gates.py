"""CI gates on Monte Carlo suites: ``mtepp check DIR/summary.json``.

:func:`~harness.suite.statistics.summarise` (re-exported here with the other statistics of
:mod:`harness.suite.statistics`) turns the records of a suite (:mod:`harness.suite`)
into the statistics of ``summary.json``; ``mtepp check`` gates a CI job on them:

===========================  ====================================================================
gate                         holds when
===========================  ====================================================================
``completed runs``           at least one run completed (always checked)
``errors``                   at most ``--max-errors`` runs raised (default 0)
``complete``                 every requested run finished (skip with ``--allow-incomplete``)
``--min-margin M``           ``worst_margin = min over runs of (min_separation - r_s) >= M`` (m);
                             with obstacles also ``worst_obstacle_margin = min over runs of
                             (min_obstacle_clearance - r_s) >= M``
``--max-collision-rate P``   the exact one-sided 95 % Clopper-Pearson *upper bound* on the
                             collision rate is ``<= P`` (not the observed rate: zero collisions
                             in 50 runs only shows a rate below 5.8 %); a collision is a run
                             with a pair or a robot-obstacle violation
``--min-success-rate P``     the exact one-sided 95 % Clopper-Pearson *lower bound* on the
                             success rate is ``>= P`` (errors count as failures; 20 successes in
                             20 runs only show a rate above 86.1 %)
``--max-goal-drift M``       no robot farther than ``M`` m from its goal after it first reached
                             it (within 1 m below 0.1 m/s), in any run (``worst_goal_drift``;
                             holds when no robot reached its goal: the success gate covers that)
``--baseline OLD``           worst margin (and worst obstacle margin, when both have one)
                             ``>= OLD - T |OLD|`` (or ``OLD - --margin-tolerance``)
                             and observed success rate ``>= OLD - T``, ``T = --tolerance``
                             (default 0.05); ``OLD`` must be a summary of the same suite
                             (:data:`COMPARED_SETTINGS`) unless ``--allow-different-baseline``
===========================  ====================================================================

The gates never trust a stored rate or bound: :func:`validate_summary` checks every field's
type and range and that the stored bounds are the ones the counts give, and the gates
recompute the bounds from the counts.

Exit status: 0 every gate holds, 1 one fails (a suite without a completed run always fails),
2 a summary is missing, malformed or inconsistent, or the baseline is another suite (or has no
completed run).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from harness.suite.statistics import (
    CONFIDENCE,
    bound_statement,
    collision_upper_bound,
    format_summary,
    runs_needed,
    success_lower_bound,
    success_statement,
    summarise,
)
from harness.suite.summary_file import (
    COMPARED_SETTINGS,
    SummaryError,
    baseline_differences,
    load_summary,
    validate_summary,
)

__all__ = [
    "COMPARED_SETTINGS",
    "CONFIDENCE",
    "Gate",
    "SummaryError",
    "baseline_differences",
    "bound_statement",
    "collision_upper_bound",
    "evaluate_gates",
    "format_gates",
    "format_summary",
    "load_summary",
    "runs_needed",
    "success_lower_bound",
    "success_statement",
    "summarise",
    "validate_summary",
]


@dataclass(frozen=True)
class Gate:
    """One gate's verdict: ``name``, the ``threshold`` and ``measured`` value as text."""

    name: str
    threshold: str
    measured: str
    passed: bool


def _fmt(value: object, fmt: str) -> str:
    return "n/a" if value is None else format(value, fmt)


def evaluate_gates(
    summary: Mapping[str, object],
    *,
    min_margin: float | None = None,
    max_collision_rate: float | None = None,
    min_success_rate: float | None = None,
    max_goal_drift: float | None = None,
    max_errors: int = 0,
    allow_incomplete: bool = False,
    baseline: Mapping[str, object] | None = None,
    tolerance: float = 0.05,
    margin_tolerance: float | None = None,
) -> list[Gate]:
    """The verdict of every requested gate (module table), from the summary's counts (the
    bounds are recomputed, never read); a measurement that is missing fails its gate. A suite
    without a completed run always fails (gate ``completed runs``).

    Raises
    ------
    SummaryError
        ``summary`` or ``baseline`` fails :func:`validate_summary`.
    """
    validate_summary(summary)
    if baseline is not None:
        validate_summary(baseline, source="--baseline")
    completed, finished = int(summary["completed"]), int(summary["finished"])
    collisions, successes = int(summary["collisions"]), int(summary["successes"])
    gates = [
        Gate("completed runs", ">= 1", str(completed), completed >= 1),
        Gate(
            "errors",
            f"<= {max_errors}",
            str(summary["errors"]),
            int(summary["errors"]) <= max_errors,
        ),
    ]
    if not allow_incomplete:
        gates.append(
            Gate(
                "complete",
                f"{summary['runs']} runs",
                f"{finished} finished",
                finished >= int(summary["runs"]),
            )
        )
    margin = summary["worst_margin"]
    if min_margin is not None:
        gates.append(
            Gate(
                "worst margin (m)",
                f">= {min_margin:g}",
                _fmt(margin, ".3f"),
                margin is not None and margin >= min_margin,
            )
        )
    obstacle_margin = summary.get("worst_obstacle_margin")
    if min_margin is not None and obstacle_margin is not None:
        gates.append(
            Gate(
                "worst obstacle margin (m)",
                f">= {min_margin:g}",
                _fmt(obstacle_margin, ".3f"),
                obstacle_margin >= min_margin,
            )
        )
    if max_collision_rate is not None:
        upper = collision_upper_bound(collisions, completed)
        gates.append(
            Gate(
                "collision rate, 95% upper bound",
                f"<= {max_collision_rate:.2%}",
                f"{upper:.2%} ({collisions}/{completed} runs)",
                completed > 0 and upper <= max_collision_rate,
            )
        )
    if min_success_rate is not None:
        lower = success_lower_bound(successes, finished)
        gates.append(
            Gate(
                "success rate, 95% lower bound",
                f">= {min_success_rate:.2%}",
                f"{lower:.2%} ({successes}/{finished} runs)",
                finished > 0 and lower >= min_success_rate,
            )
        )
    if max_goal_drift is not None:
        drift = summary.get("worst_goal_drift")
        gates.append(
            Gate(
                "worst goal drift after arrival (m)",
                f"<= {max_goal_drift:g}",
                _fmt(drift, ".3f") if "worst_goal_drift" in summary else "not in the summary",
                "worst_goal_drift" in summary and (drift is None or drift <= max_goal_drift),
            )
        )
    if baseline is not None:
        gates += _baseline_gates(summary, baseline, tolerance, margin_tolerance)
    return gates


def _baseline_gates(
    summary: Mapping[str, object],
    baseline: Mapping[str, object],
    tolerance: float,
    margin_tolerance: float | None,
) -> list[Gate]:
    margin, old_margin = summary["worst_margin"], baseline["worst_margin"]
    finished, old_finished = int(summary["finished"]), int(baseline["finished"])
    success = int(summary["successes"]) / finished if finished else None
    old_success = int(baseline["successes"]) / old_finished if old_finished else None
    gates = []
    if old_margin is None:  # no robot pair in the baseline's scenario (or no completed run)
        gates.append(
            Gate(
                "worst margin vs baseline (m)",
                "baseline has none (no robot pair)",
                _fmt(margin, ".3f"),
                margin is None,
            )
        )
    else:
        allowed = margin_tolerance if margin_tolerance is not None else tolerance * abs(old_margin)
        floor = old_margin - allowed
        gates.append(
            Gate(
                "worst margin vs baseline (m)",
                f">= {floor:.3f} (baseline {old_margin:.3f})",
                _fmt(margin, ".3f"),
                margin is not None and margin >= floor,
            )
        )
    new_obstacle, old_obstacle = (
        summary.get("worst_obstacle_margin"),
        baseline.get("worst_obstacle_margin"),
    )
    if old_obstacle is not None:
        allowed = (
            margin_tolerance if margin_tolerance is not None else tolerance * abs(old_obstacle)
        )
        floor = old_obstacle - allowed
        gates.append(
            Gate(
                "worst obstacle margin vs baseline (m)",
                f">= {floor:.3f} (baseline {old_obstacle:.3f})",
                _fmt(new_obstacle, ".3f"),
                new_obstacle is not None and new_obstacle >= floor,
            )
        )
    if old_success is None:
        gates.append(Gate("success rate vs baseline", "baseline has no finished run", "n/a", False))
    else:
        floor = old_success - tolerance
        gates.append(
            Gate(
                "success rate vs baseline",
                f">= {floor:.1%} (baseline {old_success:.1%})",
                _fmt(success, ".1%"),
                success is not None and success >= floor - 1e-12,
            )
        )
    return gates


def format_gates(gates: Sequence[Gate]) -> str:
    """A table: gate, threshold, measured, verdict."""
    rows = [("gate", "threshold", "measured", "verdict")]
    rows += [(g.name, g.threshold, g.measured, "pass" if g.passed else "FAIL") for g in gates]
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    return "\n".join(
        "  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows
    )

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

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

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


class SummaryError(ValueError):
    """A summary file is missing, is not a ``mtepp montecarlo`` summary, is inconsistent, or
    is a baseline of another suite.
    """


# --- gates --------------------------------------------------------------------------------
_COUNTS = ("runs", "finished", "completed", "errors", "successes", "collisions")
_REQUIRED = (*_COUNTS, "success_rate", "worst_margin", "collision_rate_upper95")

COMPARED_SETTINGS = (
    "scenario_sha256",
    "scenario_files",
    "disturbance",
    "coupling",
    "controller",
    "duration",
    "episodes",
    "safety_filter",
    "learn_disturbance",
)
"""The suite settings a ``--baseline`` must share with the summary it is compared with (the
seed and the number of runs may differ)."""


@dataclass(frozen=True)
class Gate:
    """One gate's verdict: ``name``, the ``threshold`` and ``measured`` value as text."""

    name: str
    threshold: str
    measured: str
    passed: bool


def _is_count(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _is_number(value: object) -> bool:
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def validate_summary(data: object, *, source: str = "summary") -> dict[str, object]:
    """Check that ``data`` is a consistent ``mtepp montecarlo`` summary; return it.

    Checked: the fields the gates read are present and of the right type (counts are whole
    numbers >= 0, rates and margins finite numbers or null), the counts agree with one
    another (``completed + errors == finished <= runs``, ``successes`` and ``collisions`` at
    most the runs they count), and the stored rate and bounds are the ones the counts give
    (an edited bound is refused). Raises :class:`SummaryError` naming the field, prefixed by
    ``source``.
    """
    hint = "the file was edited or damaged; rerun mtepp montecarlo to rewrite it"
    if not isinstance(data, dict):
        raise SummaryError(
            f"{source}: not a mtepp montecarlo summary (a JSON object expected, got "
            f"{type(data).__name__})"
        )
    missing = [key for key in _REQUIRED if key not in data]
    if missing:
        raise SummaryError(
            f"{source}: not a mtepp montecarlo summary (missing {', '.join(missing)})"
        )
    for key in _COUNTS:
        if not _is_count(data[key]):
            raise SummaryError(
                f"{source}: {key} must be a whole number >= 0, got {data[key]!r} ({hint})"
            )
    for key in ("success_rate", "worst_margin", "collision_rate_upper95", "worst_obstacle_margin"):
        if data.get(key) is not None and not _is_number(data[key]):
            raise SummaryError(
                f"{source}: {key} must be a finite number or null, got {data[key]!r} ({hint})"
            )
    runs, finished, completed = data["runs"], data["finished"], data["completed"]
    problems = []
    if runs < 1:
        problems.append(f"runs is {runs}, a suite has at least 1")
    if finished > runs:
        problems.append(f"finished {finished} > runs {runs}")
    if completed + data["errors"] != finished:
        problems.append(f"completed {completed} + errors {data['errors']} != finished {finished}")
    if data["successes"] > completed:
        problems.append(f"successes {data['successes']} > completed {completed}")
    if data["collisions"] > completed:
        problems.append(f"collisions {data['collisions']} > completed {completed}")
    if "obstacle_collisions" in data:
        if not _is_count(data["obstacle_collisions"]):
            raise SummaryError(
                f"{source}: obstacle_collisions must be a whole number >= 0, got "
                f"{data['obstacle_collisions']!r} ({hint})"
            )
        if data["obstacle_collisions"] > data["collisions"]:
            problems.append(
                f"obstacle_collisions {data['obstacle_collisions']} > collisions "
                f"{data['collisions']}"
            )
    if problems:
        raise SummaryError(f"{source}: inconsistent counts ({'; '.join(problems)}; {hint})")
    rate = data["success_rate"]
    expected_rate = data["successes"] / finished if finished else None
    if (rate is None) != (expected_rate is None) or (
        rate is not None and not _close(rate, expected_rate)
    ):
        raise SummaryError(
            f"{source}: success_rate {rate!r} is not successes / finished = "
            f"{data['successes']}/{finished} ({hint})"
        )
    checks = [
        (
            "collision_rate_upper95",
            collision_upper_bound(data["collisions"], completed),
            f"{data['collisions']} collisions in {completed} completed runs",
        ),
    ]
    if "success_rate_lower95" in data:
        checks.append(
            (
                "success_rate_lower95",
                success_lower_bound(data["successes"], finished),
                f"{data['successes']} successes in {finished} finished runs",
            )
        )
    for key, expected, counts in checks:
        stored = data[key]
        if not _is_number(stored) or not _close(float(stored), expected):
            raise SummaryError(
                f"{source}: {key} {stored!r} is not the bound its counts give ({counts} give "
                f"{expected:.6g}; {hint})"
            )
    if data.get("suite") is not None and not isinstance(data["suite"], dict):
        raise SummaryError(f"{source}: suite must be an object or null, got {data['suite']!r}")
    return data


def load_summary(path: str | Path, *, flag: str = "summary") -> dict[str, object]:
    """Read and :func:`validate_summary` a ``summary.json`` (or ``DIR``); raise
    :class:`SummaryError` naming what is wrong.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "summary.json"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise SummaryError(
            f"{flag} {path}: no such file (give DIR/summary.json written by mtepp montecarlo)"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SummaryError(f"{flag} {path}: cannot read it ({exc})") from None
    except ValueError as exc:
        raise SummaryError(
            f"{flag} {path}: not JSON ({exc}); rerun the suite to rewrite it"
        ) from None
    return validate_summary(data, source=f"{flag} {path}")


def baseline_differences(
    summary: Mapping[str, object], baseline: Mapping[str, object]
) -> list[str]:
    """The :data:`COMPARED_SETTINGS` in which two summaries' suites differ, in words; a
    summary without its ``suite`` block cannot be compared and says so.
    """
    suites = summary.get("suite"), baseline.get("suite")
    if not all(isinstance(suite, dict) for suite in suites):
        which = "the summary" if not isinstance(suites[0], dict) else "the baseline"
        return [f"{which} does not say which suite it is (no 'suite' block)"]
    new, old = suites
    differences = []
    for key in COMPARED_SETTINGS:
        default = {} if key == "scenario_files" else None
        before, after = old.get(key, default), new.get(key, default)
        if before == after:
            continue
        if key == "scenario_sha256":
            differences.append(
                f"scenario {old.get('scenario')!r} (sha256 {str(before)[:12]}) vs "
                f"{new.get('scenario')!r} (sha256 {str(after)[:12]})"
            )
        elif key == "scenario_files":
            changed = sorted(
                name for name in set(before) | set(after) if before.get(name) != after.get(name)
            )
            differences.append(f"included files differ ({', '.join(changed)})")
        else:
            differences.append(f"{key} {before!r} vs {after!r}")
    return differences


def _fmt(value: object, fmt: str) -> str:
    return "n/a" if value is None else format(value, fmt)


def evaluate_gates(
    summary: Mapping[str, object],
    *,
    min_margin: float | None = None,
    max_collision_rate: float | None = None,
    min_success_rate: float | None = None,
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

"""A suite's ``summary.json`` as the gates read it: :func:`load_summary` and
:func:`validate_summary` (every field's type and range, the counts consistent, the stored bounds
the ones the counts give), and :func:`baseline_differences` (is a baseline the same suite?).
:mod:`harness.suite.gates` gates on what they return.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

from harness.suite.statistics import collision_upper_bound, success_lower_bound

__all__ = [
    "COMPARED_SETTINGS",
    "SummaryError",
    "baseline_differences",
    "load_summary",
    "validate_summary",
]


class SummaryError(ValueError):
    """A summary file is missing, is not a ``mtepp montecarlo`` summary, is inconsistent, or
    is a baseline of another suite.
    """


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
    "stop_barrier",
)
"""The suite settings a ``--baseline`` must share with the summary it is compared with (the
seed and the number of runs may differ)."""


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
    for key in (
        "success_rate",
        "worst_margin",
        "collision_rate_upper95",
        "worst_obstacle_margin",
        "worst_goal_drift",
    ):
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

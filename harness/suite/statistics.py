"""Monte Carlo suite statistics: what ``summary.json`` holds (:mod:`harness.suite`).

:func:`summarise` turns a suite's records into the statistics of ``summary.json``, with exact
one-sided Clopper-Pearson 95 % bounds: :func:`collision_upper_bound` on the collision rate and
:func:`success_lower_bound` on the success rate, and their statements
(:func:`bound_statement`, :func:`success_statement`); :func:`format_summary` is the report
``mtepp montecarlo`` prints and :func:`runs_needed` how many collision-free runs a bound needs.
:mod:`harness.suite.gates` (``mtepp check``) gates CI on these statistics and re-exports them.

The collision bound: after ``k`` collisions in ``n`` runs, :func:`collision_upper_bound` is the
largest rate ``p`` with ``P(Binomial(n, p) <= k) >= 0.05``; a rate above it would make so few
collisions a less-than-5 % event. With ``k = 0`` it is ``1 - 0.05^(1/n) ~ 3/n``, so showing a
rate below ``P`` needs at least ``ln(0.05) / ln(1 - P)`` collision-free runs (299 for 1 %).
The success bound is its mirror image: the smallest rate with ``P(Binomial(n, p) >= s) >=
0.05`` after ``s`` successes, ``0.05^(1/n)`` when every run succeeded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

__all__ = [
    "CONFIDENCE",
    "bound_statement",
    "collision_upper_bound",
    "format_summary",
    "runs_needed",
    "success_lower_bound",
    "success_statement",
    "summarise",
]

CONFIDENCE = 0.95
"""Confidence level of the collision-rate and success-rate bounds (one-sided)."""


def collision_upper_bound(collisions: int, runs: int, confidence: float = CONFIDENCE) -> float:
    """Exact one-sided Clopper-Pearson upper bound on a rate after ``collisions`` in ``runs``.

    Computed by ``scipy.stats.binomtest(k, n, alternative="less")`` and its exact
    ``proportion_ci``; 1.0 when ``runs == 0``.
    """
    if runs == 0:
        return 1.0
    from scipy.stats import binomtest  # here: every suite worker imports this module

    test = binomtest(int(collisions), int(runs), alternative="less")
    return float(test.proportion_ci(confidence_level=confidence, method="exact").high)


def success_lower_bound(successes: int, runs: int, confidence: float = CONFIDENCE) -> float:
    """Exact one-sided Clopper-Pearson lower bound on a rate after ``successes`` in ``runs``.

    Computed by ``scipy.stats.binomtest(k, n, alternative="greater")`` and its exact
    ``proportion_ci``; 0.0 when ``runs == 0``. With ``k = n`` it is ``0.05^(1/n)``.
    """
    if runs == 0:
        return 0.0
    from scipy.stats import binomtest  # here: every suite worker imports this module

    test = binomtest(int(successes), int(runs), alternative="greater")
    return float(test.proportion_ci(confidence_level=confidence, method="exact").low)


def _percent(value: float) -> str:
    return f"{value:.1%}" if value >= 0.001 or value == 0 else f"{value:.3%}"


def bound_statement(collisions: int, runs: int, confidence: float = CONFIDENCE) -> str:
    """The collision bound as a sentence.

    For example ``"0 collisions in 300 runs: rate below 1.0% with 95% confidence"``.
    """
    noun = "collision" if collisions == 1 else "collisions"
    if runs == 0:
        return "no completed runs: nothing is known about the collision rate"
    upper = collision_upper_bound(collisions, runs, confidence)
    observed = "" if collisions == 0 else f" (observed {_percent(collisions / runs)})"
    return (
        f"{collisions} {noun} in {runs} runs: rate below {_percent(upper)} with "
        f"{confidence:.0%} confidence{observed}"
    )


def success_statement(successes: int, runs: int, confidence: float = CONFIDENCE) -> str:
    """The success bound as a sentence.

    For example ``"20 successes in 20 runs: rate above 86.1% with 95% confidence"``.
    """
    if runs == 0:
        return "no finished runs: nothing is known about the success rate"
    noun = "success" if successes == 1 else "successes"
    lower = success_lower_bound(successes, runs, confidence)
    return (
        f"{successes} {noun} in {runs} runs: rate above {_percent(lower)} with "
        f"{confidence:.0%} confidence (observed {_percent(successes / runs)})"
    )


def _stats(values: Sequence[float]) -> dict[str, object]:
    array = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if not array.size:
        return {"n": 0, "mean": None, "std": None, "min": None, "median": None, "max": None}
    return {
        "n": int(array.size),
        "mean": float(array.mean()),
        "std": float(array.std(ddof=1)) if array.size > 1 else 0.0,
        "min": float(array.min()),
        "median": float(np.median(array)),
        "max": float(array.max()),
    }


def summarise(
    records: Sequence[Mapping[str, object]],
    *,
    runs: int,
    suite: Mapping[str, object] | None = None,
    wall_time_s: float | None = None,
) -> dict[str, object]:
    """The statistics of ``summary.json`` over the records of runs ``0`` to ``runs - 1``.

    Definitions: a run *succeeds* when every robot arrived and ``r_s`` was never crossed;
    ``success_rate`` counts error runs as failures (successes / finished runs). A *collision*
    is a run with a safety violation: a pair closer than ``r_s`` (``min_separation <
    safety_distance``) or a robot closer than ``r_s`` to an obstacle (``obstacle_violations``;
    ``obstacle_collisions`` counts those runs alone); its rate and the
    exact one-sided Clopper-Pearson 95 % upper bound are over completed (non-error) runs.
    ``success_rate_lower95`` is the exact one-sided Clopper-Pearson 95 % lower bound on the
    success rate (successes / finished runs).
    ``margin`` is ``min_separation - safety_distance`` per run; ``worst_margin`` is the
    smallest; ``worst_obstacle_margin`` is the smallest ``min_obstacle_clearance -
    safety_distance`` (None when no run has obstacles). The learner's convergence rate
    counts runs whose ``learner`` block reports ``converged``. ``all_settled_rate`` counts
    completed runs in which every robot settled (the arrival rule for time-varying winds:
    reached its goal, then never more than 2 m away); ``worst_goal_drift`` is the farthest any
    robot was from its goal after reaching it, over the runs.
    """
    latest: dict[int, Mapping[str, object]] = {}
    for record in records:
        if 0 <= int(record["run"]) < runs:
            latest.setdefault(int(record["run"]), record)
    done = [latest[k] for k in sorted(latest)]
    ok = [r for r in done if r.get("status") == "ok"]
    errors = [r for r in done if r.get("status") != "ok"]
    successes = sum(bool(r.get("success")) for r in ok)
    hit = [r for r in ok if int(r.get("obstacle_violations") or 0) > 0]
    collided = [
        r for r in ok if int(r.get("violations") or 0) > 0 or int(r.get("obstacle_violations") or 0)
    ]
    obstacle_margins = [
        (float(r["min_obstacle_clearance"]) - float(r["safety_distance"]), r)
        for r in ok
        if r.get("min_obstacle_clearance") is not None and r.get("safety_distance") is not None
    ]
    worst_obstacle = (
        min(obstacle_margins, key=lambda item: (item[0], item[1]["run"]))
        if obstacle_margins
        else None
    )
    margins = [(r["worst_margin"], r) for r in ok if r.get("worst_margin") is not None]
    margin_values = np.array([m for m, _ in margins], dtype=float)
    worst = min(margins, key=lambda item: (item[0], item[1]["run"])) if margins else None
    quantiles = (
        {f"q{round(q * 100):02d}": float(np.quantile(margin_values, q)) for q in (0.01, 0.05, 0.5)}
        if margins
        else {"q01": None, "q05": None, "q50": None}
    )
    team_arrival = [max(r["arrival_times"]) for r in ok if r.get("all_arrived")]
    drifts = [
        (float(r["worst_goal_drift"]), r) for r in ok if r.get("worst_goal_drift") is not None
    ]
    worst_drift = max(drifts, key=lambda item: (item[0], -item[1]["run"])) if drifts else None
    robots = list(ok[0]["robots"]) if ok else []
    per_robot = {
        name: _stats([r["arrival_times"][i] for r in ok if r["arrival_times"][i] is not None])
        for i, name in enumerate(robots)
    }
    learners = [r["learner"] for r in ok if isinstance(r.get("learner"), dict)]
    reported = [bool(b["converged"]) for b in learners if "converged" in b]
    finished = len(done)
    upper = collision_upper_bound(len(collided), len(ok))
    run_times = [float(r["wall_time_s"]) for r in ok if r.get("wall_time_s") is not None]
    cpu_times = [float(r["cpu_time_s"]) for r in ok if r.get("cpu_time_s") is not None]
    return {
        "suite": dict(suite) if suite is not None else None,
        "runs": runs,
        "finished": finished,
        "completed": len(ok),
        "errors": len(errors),
        "pending": runs - finished,
        "complete": finished == runs,
        "successes": successes,
        "success_rate": successes / finished if finished else None,
        "success_rate_lower95": success_lower_bound(successes, finished),
        "success_bound": {
            "confidence": CONFIDENCE,
            "method": "exact Clopper-Pearson, one-sided lower bound",
            "statement": success_statement(successes, finished),
        },
        "all_arrived_rate": (sum(bool(r.get("all_arrived")) for r in ok) / len(ok)) if ok else None,
        "all_settled_rate": (sum(bool(r.get("all_settled")) for r in ok) / len(ok)) if ok else None,
        "worst_goal_drift": worst_drift[0] if worst_drift else None,
        "worst_goal_drift_run": (
            {
                "run": int(worst_drift[1]["run"]),
                "seed": worst_drift[1]["seed"],
                "goal_drift": worst_drift[0],
                "reproduce": worst_drift[1].get("reproduce"),
            }
            if worst_drift
            else None
        ),
        "collisions": len(collided),
        "collision_rate": len(collided) / len(ok) if ok else None,
        "collision_rate_upper95": upper,
        "collision_bound": {
            "confidence": CONFIDENCE,
            "method": "exact Clopper-Pearson, one-sided upper bound",
            "statement": bound_statement(len(collided), len(ok)),
        },
        "collision_runs": [int(r["run"]) for r in collided][:20],
        "obstacle_collisions": len(hit),
        "worst_obstacle_margin": worst_obstacle[0] if worst_obstacle else None,
        "worst_obstacle_run": (
            {
                "run": int(worst_obstacle[1]["run"]),
                "seed": worst_obstacle[1]["seed"],
                "margin": worst_obstacle[0],
                "worst_obstacle": worst_obstacle[1].get("worst_obstacle"),
                "reproduce": worst_obstacle[1].get("reproduce"),
            }
            if worst_obstacle
            else None
        ),
        "worst_margin": worst[0] if worst else None,
        "margin_quantiles": quantiles,
        "margin": _stats(margin_values.tolist()),
        "worst_run": (
            {
                "run": int(worst[1]["run"]),
                "seed": worst[1]["seed"],
                "margin": worst[0],
                "worst_pair": worst[1].get("worst_pair"),
                "disturbance": worst[1].get("disturbance"),
                "reproduce": worst[1].get("reproduce"),
            }
            if worst
            else None
        ),
        "J_team": _stats([r.get("J_team") for r in ok]),
        "J_per_robot": _stats([r.get("J_per_robot") for r in ok]),
        "arrival_time": _stats(team_arrival),
        "arrival_time_per_robot": per_robot,
        "learner": {
            "reported": len(reported),
            "converged": sum(reported),
            "convergence_rate": sum(reported) / len(reported) if reported else None,
        },
        "error_runs": [{"run": int(r["run"]), "error": r.get("error")} for r in errors][:20],
        "wall_time_s": wall_time_s,
        "run_wall_time_s": {
            "total": float(sum(run_times)),
            "mean": float(np.mean(run_times)) if run_times else None,
        },
        "run_cpu_time_s": {
            "total": float(sum(cpu_times)),
            "mean": float(np.mean(cpu_times)) if cpu_times else None,
            "runs": len(cpu_times),
        },
    }


def _number(value: object, fmt: str = ".2f") -> str:
    return "-" if value is None else format(value, fmt)


def format_summary(summary: Mapping[str, object]) -> str:
    """The report ``mtepp montecarlo`` prints."""
    quantiles = summary["margin_quantiles"]
    lines = [
        f"runs {summary['finished']}/{summary['runs']} finished: {summary['completed']} "
        f"completed, {summary['errors']} error(s)"
        + ("" if summary["complete"] else f", {summary['pending']} pending"),
        f"success rate {_number(summary['success_rate'], '.1%')} ({summary['successes']} runs: "
        "every robot arrived, r_s never crossed; errors count as failures); 95% lower bound "
        f"{_number(summary.get('success_rate_lower95'), '.1%')} (exact one-sided "
        "Clopper-Pearson)",
        summary["collision_bound"]["statement"] + " (exact one-sided Clopper-Pearson)",
        f"worst margin {_number(summary['worst_margin'])} m (min separation - r_s); "
        f"quantiles 1% {_number(quantiles['q01'])}, 5% {_number(quantiles['q05'])}, "
        f"50% {_number(quantiles['q50'])} m",
    ]
    worst = summary.get("worst_run")
    if worst:
        lines.append(f"worst run {worst['run']}: {worst['reproduce']}")
    if summary.get("worst_obstacle_margin") is not None:
        near = summary["worst_obstacle_run"]
        lines.append(
            f"obstacles: {summary['obstacle_collisions']} run(s) with a robot closer than r_s to "
            f"an obstacle; worst obstacle margin {_number(summary['worst_obstacle_margin'])} m "
            f"(min clearance - r_s, run {near['run']}: {near['reproduce']})"
        )
    for name in ("J_team", "J_per_robot", "arrival_time"):
        stats = summary[name]
        lines.append(
            f"{name:<12} mean {_number(stats['mean'])}  std {_number(stats['std'])}  "
            f"min {_number(stats['min'])}  median {_number(stats['median'])}  "
            f"max {_number(stats['max'])}  (n {stats['n']})"
        )
    learner = summary["learner"]
    if learner["reported"]:
        lines.append(
            f"learner converged in {learner['converged']}/{learner['reported']} runs "
            f"({_number(learner['convergence_rate'], '.1%')})"
        )
    for error in summary["error_runs"][:5]:
        lines.append(f"run {error['run']} failed: {error['error']}")
    cpu = summary.get("run_cpu_time_s") or {}
    cpu_text = f", {_number(cpu.get('total'), '.1f')} s of CPU time" if cpu.get("runs") else ""
    lines.append(
        f"wall time {_number(summary['wall_time_s'], '.1f')} s (runs: "
        f"{_number(summary['run_wall_time_s']['total'], '.1f')} s of wall time{cpu_text}, "
        "summed over runs)"
    )
    return "\n".join(lines)


def runs_needed(rate: float, confidence: float = CONFIDENCE) -> int:
    """Collision-free runs needed for the upper bound to fall below ``rate``."""
    return math.ceil(math.log(1 - confidence) / math.log(1 - rate)) if 0 < rate < 1 else 1

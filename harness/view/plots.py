"""Plots of one run (the paper's Fig. 3), as PNG files.

:func:`write_run_plots` takes a scenario and its :class:`~harness.runner.EpisodeResult`;
:func:`write_trajectory_plots` does the same from arrays alone (a
:class:`~harness.runner.Trajectory`-like object and the :class:`~mtepp.problem.TeamProblem`),
which is what ``mtepp replay`` calls on a log. Files written:

=========================  ===============================================================
``states_<robot>.png``     Fig. 3(a)/(b): positions and velocities of one robot against time
``trajectories.png``       Fig. 3(c): paths in the plane, starts, goals, ``r_s / 2`` circles at
                           the closest approach (they touch when a pair is exactly ``r_s`` apart)
``inputs.png``             Fig. 3(d): control inputs of every robot with the bounds ``+-U_M``
``separations.png``        separation of every pair against time, ``r_s`` drawn
``learner.png``            the learner's weight change per iteration (when it reports a history)
=========================  ===============================================================

The plots of a Monte Carlo suite are in :mod:`harness.view.suite_plots`; the robots' colours in
:mod:`harness.view.colors`.

Matplotlib runs on the Agg backend: no display is needed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.markers import MarkerStyle
from matplotlib.patches import Circle, Polygon
from matplotlib.transforms import Affine2D

from harness.view.colors import robot_color
from harness.view.figures import as_number, save_figure
from mtepp.problem import TeamProblem

if TYPE_CHECKING:
    from harness.runner import EpisodeResult, Trajectory
    from harness.scenario import Scenario

__all__ = ["write_run_plots", "write_trajectory_plots"]


def _arrival_times(summary: dict | None, n_robots: int) -> list[float | None]:
    times = (summary or {}).get("arrival_times") or [None] * n_robots
    return [None if t is None else float(t) for t in times]


def write_run_plots(scenario: Scenario, result: EpisodeResult, out_dir: str | Path) -> list[Path]:
    """Write the plots of one run (the paper's Fig. 3 and more) as PNGs.

    Parameters
    ----------
    scenario : Scenario
    result : EpisodeResult
    out_dir : str or Path
        Created if missing.

    Returns
    -------
    list of Path
        The files written.
    """
    history = result.learner.get("history") if isinstance(result.learner, dict) else None
    return write_trajectory_plots(
        scenario.problem,
        result.trajectory,
        out_dir,
        summary=result.to_dict(),
        learner_history=history if isinstance(history, list) else None,
        title=f"{result.scenario} · {result.controller}",
    )


def write_trajectory_plots(
    problem: TeamProblem,
    trajectory: Trajectory,
    out_dir: str | Path,
    *,
    summary: dict | None = None,
    learner_history: Sequence[dict] | None = None,
    title: str = "",
) -> list[Path]:
    """Write the run plots from arrays alone (what ``mtepp replay`` calls).

    Parameters
    ----------
    problem : TeamProblem
    trajectory : Trajectory-like
        ``times (K + 1,)``, ``positions, velocities, ground_velocities (K + 1, n_robots, 2)``,
        ``inputs (K, n_robots, 2)``, ``separations (K + 1, n_pairs)``.
    out_dir : str or Path
    summary : dict, optional
        The JSON of ``mtepp run --json``: arrival times, the worst pair and time are read from it.
    learner_history : sequence of dict, optional
        One dict per iteration (``iteration``, ``weight_change``, ``accepted``, ``cost``).
    title : str
        Prefix of every figure title.

    Returns
    -------
    list of Path
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    times = np.asarray(trajectory.times)
    if times.size == 0:
        raise ValueError("trajectory has no samples; nothing to plot")
    prefix = f"{title} · " if title else ""
    paths = [_states(problem, trajectory, out, summary, prefix, k) for k in range(problem.n_robots)]
    paths.append(_plane(problem, trajectory, out, summary, prefix))
    paths.append(_inputs(problem, trajectory, out, prefix))
    if problem.pairs.size:
        paths.append(_separations(problem, trajectory, out, prefix))
    if learner_history:
        paths.append(_learner(list(learner_history), out, prefix))
    return paths


def _states(problem, trajectory, out, summary, prefix, k) -> Path:
    name = problem.robot_names[k]
    t = trajectory.times
    figure, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.2))
    for axis, style in ((0, "-"), (1, "--")):
        label = "xy"[axis]
        top.plot(
            t, trajectory.positions[:, k, axis], style, color="k", lw=1.6, label=f"{label}{k + 1}"
        )
        top.axhline(
            problem.goals[k, axis], color="0.5", ls=style, lw=0.8, label=f"goal {label}{k + 1}f"
        )
        bottom.plot(
            t,
            trajectory.velocities[:, k, axis],
            style,
            color="k",
            lw=1.6,
            label=f"v{k + 1}{label} (own)",
        )
        bottom.plot(
            t,
            trajectory.ground_velocities[:, k, axis],
            style,
            color=robot_color(k),
            lw=1.0,
            alpha=0.8,
            label=f"d{label}{k + 1}/dt (over ground)",
        )
    arrival = _arrival_times(summary, problem.n_robots)[k]
    for axis in (top, bottom):
        if arrival is not None:
            axis.axvline(arrival, color=robot_color(k), ls=":", lw=1.2)
        axis.grid(alpha=0.3)
        axis.legend(loc="best", fontsize=8, ncol=2)
    top.set_ylabel("position (m)")
    bottom.set_ylabel("velocity (m/s)")
    bottom.set_xlabel("time (s)")
    arrived = f", arrived at {arrival:.1f} s" if arrival is not None else ", not arrived"
    top.set_title(f"{prefix}states of {name}{arrived}", fontsize=10)
    figure.tight_layout()
    return save_figure(figure, out / f"states_{name}.png")


def _closest_approach(problem, trajectory, summary) -> tuple[float, tuple[int, int] | None]:
    """Time and pair of the closest approach: the monitor's (physics steps) if the summary has
    it, else the sampled minimum.
    """
    names = list(problem.robot_names)
    if summary and summary.get("worst_time") is not None and summary.get("worst_pair"):
        pair = tuple(names.index(n) for n in summary["worst_pair"])
        return float(summary["worst_time"]), pair  # type: ignore[return-value]
    if not problem.pairs.size or not trajectory.separations.size:
        return float(trajectory.times[-1]), None
    sample, pair = np.unravel_index(np.argmin(trajectory.separations), trajectory.separations.shape)
    i, j = problem.pairs[pair]
    return float(trajectory.times[sample]), (int(i), int(j))


def _positions_at(trajectory, time: float) -> np.ndarray:
    t = trajectory.times
    positions = trajectory.positions
    return np.stack(
        [
            np.stack([np.interp(time, t, positions[:, k, a]) for a in range(2)])
            for k in range(positions.shape[1])
        ]
    )


def _plane(problem, trajectory, out, summary, prefix) -> Path:
    figure, axis = plt.subplots(figsize=(7, 6.2))
    closest_time, pair = _closest_approach(problem, trajectory, summary)
    at = _positions_at(trajectory, closest_time)
    radius = 0.5 * problem.safety_distance + problem.robot_radius
    for obstacle in problem.obstacles:  # the map: each obstacle's cross-section, filled
        axis.add_patch(Polygon(obstacle.outline(96), closed=True, color="0.45", alpha=0.7, lw=0))
    if problem.obstacles:
        axis.fill([], [], color="0.45", alpha=0.7, label=f"obstacles ({len(problem.obstacles)})")
    for k, name in enumerate(problem.robot_names):
        color = robot_color(k)
        path = trajectory.positions[:, k]
        axis.plot(path[:, 0], path[:, 1], color=color, lw=1.8, label=name)
        axis.plot(*problem.starts[k], "o", color=color, ms=8, mfc="white", mew=2)
        axis.plot(*problem.goals[k], "*", color=color, ms=14, mec="k", mew=0.6)
        axis.plot(*at[k], "o", color=color, ms=5)
        bold = pair is not None and k in pair
        axis.add_patch(
            Circle(
                at[k],
                radius[k],
                fill=False,
                color=color,
                lw=1.8 if bold else 0.8,
                ls="-" if bold else "--",
            )
        )
    if pair is not None:
        i, j = pair
        gap = np.linalg.norm(at[i] - at[j]) - problem.robot_radius[i] - problem.robot_radius[j]
        axis.plot(*zip(at[i], at[j]), color="k", lw=0.8, ls=":")
        middle = 0.5 * (at[i] + at[j])
        axis.annotate(
            f"{gap:.1f} m at t = {closest_time:.1f} s",
            middle,
            fontsize=8,
            xytext=(6, 6),
            textcoords="offset points",
        )
    wind = np.asarray(trajectory.wind)[0].mean(axis=0)
    speed = float(np.hypot(*wind))
    if speed > 1e-9:  # a legend entry whose marker points along the wind
        heading = math.degrees(math.atan2(wind[1], wind[0]))
        arrow = MarkerStyle(r"$\rightarrow$", transform=Affine2D().rotate_deg(heading))
        axis.plot(
            [],
            [],
            ls="none",
            marker=arrow,
            ms=14,
            color="0.3",
            label=f"wind at t = 0: ({wind[0]:.1f}, {wind[1]:.1f}) m/s",
        )
    axis.plot([], [], "o", color="0.3", mfc="white", mew=2, label="start")
    axis.plot([], [], "*", color="0.3", ms=12, label="goal")
    axis.plot(
        [],
        [],
        "--",
        color="0.3",
        lw=0.8,
        label=f"r_s / 2 = {0.5 * problem.safety_distance:g} m at closest approach",
    )
    axis.set_aspect("equal", adjustable="datalim")
    axis.set_xlabel("x (m)")
    axis.set_ylabel("y (m)")
    axis.grid(alpha=0.3)
    axis.legend(loc="best", fontsize=8)
    axis.set_title(f"{prefix}trajectories (circles touch at separation r_s)", fontsize=10)
    figure.tight_layout()
    return save_figure(figure, out / "trajectories.png")


def _inputs(problem, trajectory, out, prefix) -> Path:
    n = problem.n_robots
    figure, axes = plt.subplots(n, 1, sharex=True, figsize=(7, 1.9 * n + 1.0), squeeze=False)
    inputs = np.asarray(trajectory.inputs)
    t = trajectory.times[: inputs.shape[0] + 1]
    for k, axis in enumerate(axes[:, 0]):
        for a, style in ((0, "-"), (1, "--")):
            if inputs.shape[0]:
                values = np.append(inputs[:, k, a], inputs[-1, k, a])
                axis.step(
                    t,
                    values,
                    style,
                    where="post",
                    color=robot_color(k),
                    lw=1.3,
                    label=f"u{k + 1}{'xy'[a]}",
                )
        bound = float(np.max(problem.input_bound[k]))
        for sign in (1, -1):
            axis.axhline(sign * bound, color="k", ls=":", lw=1.0)
        axis.set_ylim(-1.15 * bound, 1.15 * bound)
        axis.set_ylabel(f"{problem.robot_names[k]}\ninput (m/s²)", fontsize=9)
        axis.grid(alpha=0.3)
        axis.legend(loc="upper right", fontsize=8, ncol=2)
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].set_title(f"{prefix}control inputs (dotted: bounds ±U_M)", fontsize=10)
    figure.tight_layout()
    return save_figure(figure, out / "inputs.png")


def _separations(problem, trajectory, out, prefix) -> Path:
    figure, axis = plt.subplots(figsize=(7, 4))
    t = trajectory.times
    names = problem.robot_names
    for column, (i, j) in enumerate(problem.pairs):
        axis.plot(t, trajectory.separations[:, column], lw=1.5, label=f"{names[i]} – {names[j]}")
    r_s = problem.safety_distance
    axis.axhline(r_s, color="red", ls="--", lw=1.2, label=f"r_s = {r_s:g} m")
    axis.axhspan(0, r_s, color="red", alpha=0.07)
    axis.set_ylim(bottom=0)
    axis.set_xlabel("time (s)")
    axis.set_ylabel("separation (m)")
    axis.grid(alpha=0.3)
    axis.legend(loc="best", fontsize=8)
    smallest = float(np.min(trajectory.separations))
    axis.set_title(f"{prefix}pair separations (sampled minimum {smallest:.1f} m)", fontsize=10)
    figure.tight_layout()
    return save_figure(figure, out / "separations.png")


def _learner(history: list[dict], out, prefix) -> Path:
    iterations = np.array([as_number(h.get("iteration", k)) for k, h in enumerate(history)])
    change = np.array([as_number(h.get("weight_change")) for h in history])
    accepted = [h.get("accepted") for h in history]
    cost = np.array([as_number(h.get("cost")) for h in history])
    figure, axis = plt.subplots(figsize=(7, 4))
    if np.any(np.isfinite(change)):
        axis.plot(iterations, change, "-", color="k", lw=1.0)
        for flag, marker, label in (
            (True, "o", "accepted"),
            (False, "x", "rejected"),
            (None, ".", ""),
        ):
            mask = np.array([a is flag for a in accepted]) & np.isfinite(change)
            if mask.any():
                axis.plot(
                    iterations[mask], change[mask], marker, color="k", ms=6, label=label or None
                )
        if np.all(change[np.isfinite(change)] > 0):
            axis.set_yscale("log")
    axis.set_xlabel("iteration")
    axis.set_ylabel("weight change |w_j+1 − w_j|")
    axis.grid(alpha=0.3)
    if np.any(np.isfinite(cost)):
        right = axis.twinx()
        right.plot(iterations, cost, "s-", color=robot_color(1), ms=3, lw=1.0, label="cost")
        right.set_ylabel("cost (rollout J)", color=robot_color(1))
    if axis.get_legend_handles_labels()[0]:
        axis.legend(loc="upper right", fontsize=8)
    axis.set_title(f"{prefix}learner iterations", fontsize=10)
    figure.tight_layout()
    return save_figure(figure, out / "learner.png")

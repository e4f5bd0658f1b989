"""Plots of a Monte Carlo suite, as PNG files.

:func:`write_suite_plots` takes the records of a Monte Carlo suite (``results.jsonl``); it is
what ``mtepp montecarlo --plots`` calls, into ``DIR/plots/``. Files written:

=============================  ===========================================================
``suite_margin.png``           histogram of the safety margin ``min_separation - r_s``
``suite_margin_vs_wind.png``   the margin against the wind direction, coloured by wind
                               speed, failures ringed in red, the worst run annotated
``suite_cost.png``             histograms of ``J_per_robot`` and ``J_team``
``suite_cost_vs_wind.png``     J against the wind speed, failures marked ×
=============================  ===========================================================

Matplotlib runs on the Agg backend: no display is needed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from harness.view.colors import robot_color
from harness.view.figures import as_number, save_figure

__all__ = ["write_suite_plots"]


def _finite(values: Sequence[object]) -> np.ndarray:
    array = np.array([as_number(v) for v in values], dtype=float)
    return array[np.isfinite(array)]


def _margin(record: Mapping[str, object]) -> float:
    """The run's safety margin ``min_separation - safety_distance`` (m); NaN without pairs."""
    if record.get("worst_margin") is not None:
        return as_number(record["worst_margin"])
    if record.get("min_separation") is None or record.get("safety_distance") is None:
        return math.nan
    return as_number(record["min_separation"]) - as_number(record["safety_distance"])


def _wind(record: Mapping[str, object]) -> tuple[float, float]:
    """Speed (m/s) and direction (degrees in ``[0, 360)`` from +x, the way the wind blows) of the
    run's drawn wind; ``(nan, nan)`` when its disturbance reports no ``wx``, ``wy``.
    """
    wind = record.get("disturbance")
    if not isinstance(wind, Mapping) or "wx" not in wind or "wy" not in wind:
        return math.nan, math.nan
    wx, wy = as_number(wind["wx"]), as_number(wind["wy"])
    speed = as_number(wind["speed"]) if "speed" in wind else math.hypot(wx, wy)
    radians = as_number(wind["direction"]) if "direction" in wind else math.atan2(wy, wx)
    return speed, math.degrees(radians) % 360.0


def _failed(record: Mapping[str, object]) -> bool:
    return record.get("success", True) is False


def _bins(size: int) -> int:
    return min(30, max(5, size // 3))


def _errors_note(errors: int) -> str:
    return f"; {errors} error run(s) not shown" if errors else ""


def write_suite_plots(results: Sequence[Mapping[str, object]], out_dir: str | Path) -> list[Path]:
    """Write the plots of a Monte Carlo suite (what ``mtepp montecarlo --plots`` calls).

    Parameters
    ----------
    results : sequence of dict
        One ``mtepp run --json`` dict per run, as in ``results.jsonl``: ``worst_margin`` (or
        ``min_separation`` and ``safety_distance``), ``J_team``, ``J_per_robot``, ``success``,
        ``disturbance`` with ``wx``, ``wy`` (and ``speed``, ``direction`` in rad when drawn).
        Records whose ``status`` is not ``"ok"`` (runs that raised) are left out of every plot
        and counted in the titles.
    out_dir : str or Path
        Created if missing.

    Returns
    -------
    list of Path
        The files written, of ``suite_margin.png`` (histogram of the margin
        ``min_separation - r_s``), ``suite_margin_vs_wind.png`` (the margin against the wind
        direction, coloured by wind speed, failures ringed), ``suite_cost.png`` (histograms of J)
        and ``suite_cost_vs_wind.png`` (J against the wind speed, failures marked); a plot
        without data (no pairs, no drawn wind, no finished run) is not written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = [r for r in results if r.get("status", "ok") == "ok"]
    errors = len(results) - len(runs)
    plots = (
        _suite_margin(runs, errors, out),
        _suite_margin_vs_wind(runs, errors, out),
        _suite_cost(runs, len(results), out),
        _suite_cost_vs_wind(runs, errors, out),
    )
    return [path for path in plots if path is not None]


def _suite_margin(runs, errors, out) -> Path | None:
    margins = _finite([_margin(r) for r in runs])
    if not margins.size:
        return None
    figure, axis = plt.subplots(figsize=(6.5, 4))
    axis.hist(margins, bins=_bins(margins.size), color=robot_color(1), edgecolor="white")
    axis.axvline(0, color="red", ls="--", lw=1.2, label="r_s crossed below 0")
    unsafe = int(np.sum(margins < 0))
    axis.set_xlabel("safety margin: min separation − r_s (m)")
    axis.set_ylabel("runs")
    axis.legend(fontsize=8)
    axis.set_title(
        f"safety margin over {margins.size} runs: worst {margins.min():.2f} m, "
        f"{unsafe} below 0{_errors_note(errors)}",
        fontsize=10,
    )
    axis.grid(alpha=0.3)
    figure.tight_layout()
    return save_figure(figure, out / "suite_margin.png")


def _suite_margin_vs_wind(runs, errors, out) -> Path | None:
    rows = [(_margin(r), *_wind(r), _failed(r), r.get("run")) for r in runs]
    rows = [row for row in rows if all(math.isfinite(v) for v in row[:3])]
    if not rows:
        return None
    margins, speeds, directions = (np.array([row[k] for row in rows]) for k in range(3))
    failed = np.array([row[3] for row in rows], dtype=bool)
    figure, axis = plt.subplots(figsize=(7.5, 4.2))
    axis.axhspan(min(0.0, margins.min()) - 1.0, 0, color="red", alpha=0.07)
    axis.axhline(0, color="red", ls="--", lw=1.2, label="r_s crossed below 0")
    points = axis.scatter(directions, margins, c=speeds, s=22, cmap="viridis", zorder=3)
    figure.colorbar(points, ax=axis, label="wind speed |W| (m/s)")
    if failed.any():
        axis.scatter(
            directions[failed],
            margins[failed],
            s=80,
            facecolors="none",
            edgecolors="red",
            linewidths=1.5,
            zorder=4,
            label="failure (not arrived or r_s crossed)",
        )
    worst = int(np.argmin(margins))
    run = rows[worst][4]
    axis.annotate(
        f"worst {margins[worst]:.2f} m" + (f" (run {run})" if run is not None else ""),
        (directions[worst], margins[worst]),
        fontsize=8,
        xytext=(-8 if directions[worst] > 180 else 8, -12),
        textcoords="offset points",
        ha="right" if directions[worst] > 180 else "left",
    )
    axis.set_xlim(0, 360)
    axis.set_xticks(range(0, 361, 45))
    axis.set_ylim(bottom=min(0.0, margins.min()) - 0.05 * max(1.0, np.ptp(margins)))
    axis.set_xlabel("wind direction (degrees from +x, the way the wind blows)")
    axis.set_ylabel("safety margin: min separation − r_s (m)")
    axis.legend(loc="best", fontsize=8)
    axis.grid(alpha=0.3)
    axis.set_title(
        f"safety margin against the wind ({len(rows)} runs, {int(failed.sum())} failed"
        f"{_errors_note(errors)})",
        fontsize=10,
    )
    figure.tight_layout()
    return save_figure(figure, out / "suite_margin_vs_wind.png")


def _suite_cost(runs, n, out) -> Path | None:
    costs = {key: _finite([r.get(key) for r in runs]) for key in ("J_per_robot", "J_team")}
    costs = {key: value for key, value in costs.items() if value.size}
    if not costs:
        return None
    figure, axes = plt.subplots(1, len(costs), figsize=(5.5 * len(costs), 4), squeeze=False)
    for axis, (key, values) in zip(axes[0], costs.items()):
        axis.hist(values, bins=_bins(values.size), color=robot_color(2), edgecolor="white")
        axis.set_xlabel(f"{key.replace('_', ' ')} (s + energy)")
        axis.set_ylabel("runs")
        axis.set_title(
            f"{key}: median {np.median(values):.1f} over {values.size} of {n}", fontsize=10
        )
        axis.grid(alpha=0.3)
    figure.tight_layout()
    return save_figure(figure, out / "suite_cost.png")


def _suite_cost_vs_wind(runs, errors, out) -> Path | None:
    keys = [key for key in ("J_per_robot", "J_team") if _finite([r.get(key) for r in runs]).size]
    if not keys:
        return None
    key = keys[0]
    rows = [(_wind(r)[0], as_number(r.get(key)), _failed(r)) for r in runs]
    rows = [row for row in rows if math.isfinite(row[0]) and math.isfinite(row[1])]
    if not rows:
        return None
    speeds, js = (np.array([row[k] for row in rows]) for k in range(2))
    failed = np.array([row[2] for row in rows], dtype=bool)
    figure, axis = plt.subplots(figsize=(6.5, 4))
    axis.scatter(speeds[~failed], js[~failed], s=18, color=robot_color(1), label="success")
    if failed.any():
        axis.scatter(
            speeds[failed],
            js[failed],
            s=24,
            marker="x",
            color="red",
            label="failure (not arrived or r_s crossed)",
        )
    axis.set_xlabel("wind speed |W| (m/s)")
    axis.set_ylabel(f"{key.replace('_', ' ')}")
    axis.legend(fontsize=8)
    axis.grid(alpha=0.3)
    axis.set_title(
        f"{key} against wind speed ({len(rows)} runs{_errors_note(errors)})", fontsize=10
    )
    figure.tight_layout()
    return save_figure(figure, out / "suite_cost_vs_wind.png")

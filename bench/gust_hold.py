"""How far gusts can push a robot that holds its goal, with the wind known exactly.

    python bench/gust_hold.py --suite DIR [DIR ...] [--park-gain 1.0] [--park-damping 1 2.5]
    python bench/gust_hold.py --sigma 0.5 1 --tau 5 --runs 40 --hold 250 [--park-damping 1 2.5]

A robot of eq. 1 (``dL/dt = V + W``, ``dV/dt = B_s U``, ``|U| <= U_M`` per axis) sitting at its
goal under Ornstein-Uhlenbeck gusts must cancel every change of the wind with its bounded input.
This script replays gusts (the harness's own :class:`harness.wind.fields.GustWind`, stepped at the
physics step, inputs held over the control period) for two goal-holding laws that **read the
true wind** (no estimate, no lag): the learner's parking PD
``B_s U = U_M tanh(-(omega^2 e + 2 zeta omega g) / U_M)`` with ``g = V + W`` exact
(``IRLConfig.park_gain``, ``park_damping``; ``--park-damping`` takes several ratios), and a
near time-optimal law that tracks the braking curve ``g* = -sign(e) sqrt(2 a |e|)`` with
``a = U_M / 2`` (``U = U_M tanh(4 (g* - g) / U_M)``).
Neither is a proof of what no law can do; both show what the input bound leaves.

``--suite DIR`` takes finished ``mtepp montecarlo`` folders run under a ``gust`` disturbance:
each run's gust is replayed from its record's seed, each robot starts holding at its recorded
``reached_times`` (at rest on its goal), and the table puts the learner's measured
``goal_drift`` (the largest distance from its goal after reaching it) next to the two laws'
over the same gust and the same interval. Without ``--suite``, ``--runs`` gusts with seeds
``0 .. runs-1`` are held for ``--hold`` seconds from rest.

Prints one Markdown row per suite (or per ``--sigma``): runs, the share of runs in which some
robot was more than ``--band`` metres (default 2) from its goal after reaching it, and the
median and worst of the per-run worst distance, for the learner (suites only) and each law.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.wind.fields import GustWind  # noqa: E402
from mtepp.irl.config import IRLConfig  # noqa: E402

PHYSICS_STEP = 0.01  # s, the shipped scenarios' MuJoCo timestep
INPUT_BOUND = 1.0  # m/s^2, U_M with B_s = 1 (the shipped robots: unit mass, gear 1)


class GustHoldError(ValueError):
    """A suite folder this script cannot read (no records, not a gust disturbance)."""


def gust_series(gust: dict, duration: float, step: float) -> np.ndarray:
    """The wind at every physics step of ``[0, duration]``, ``(K + 1, 2)``, as the harness steps
    it (:class:`GustWind`, advanced once per step).
    """
    wind = GustWind(
        sigma=gust["sigma"], tau=gust["tau"], wx=gust["wx"], wy=gust["wy"], seed=gust["seed"]
    )
    steps = int(round(duration / step))
    out = np.empty((steps + 1, 2))
    t = 0.0
    for k in range(steps + 1):
        out[k] = wind.velocity(t, np.zeros((1, 2)))[0]
        if k < steps:
            wind.advance(t, step)
            t = wind.time
    return out


def park_law(omega: float, damping: float = 1.0):
    """The learner's parking PD on the exact ground velocity (gain ``omega``, damping ratio)."""

    def law(e: np.ndarray, g: np.ndarray) -> np.ndarray:
        return INPUT_BOUND * np.tanh(-(omega**2 * e + 2 * damping * omega * g) / INPUT_BOUND)

    return law


def braking_law(e: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Track the braking curve ``g* = -sign(e) sqrt(2 a |e|)``, ``a = U_M / 2``."""
    target = -np.sign(e) * np.sqrt(INPUT_BOUND * np.abs(e))
    return INPUT_BOUND * np.tanh(4.0 * (target - g) / INPUT_BOUND)


def hold(winds: np.ndarray, starts: np.ndarray, law, *, step: float, period: float) -> np.ndarray:
    """The largest distance from the goal of robots that start at rest on it.

    Parameters
    ----------
    winds : (R, K + 1, 2) array
        Each robot's wind at every physics step.
    starts : (R,) int array
        The physics step at which each robot starts holding (``V = -W`` there).
    law : callable
        ``U(e, g)`` for ``(R, 2)`` arrays, evaluated once per control period.
    """
    n_robots, n_steps = winds.shape[0], winds.shape[1] - 1
    rows = np.arange(n_robots)
    every = max(1, int(round(period / step)))
    e = np.zeros((n_robots, 2))
    v = -winds[rows, starts]
    u = np.zeros((n_robots, 2))
    worst = np.zeros(n_robots)
    for k in range(int(starts.min()), n_steps):
        active = (starts <= k)[:, None]
        w = winds[:, k]
        v = np.where(starts[:, None] == k, -w, v)
        if (k - starts.min()) % every == 0:
            u = law(e, v + w)
        e = np.where(active, e + (v + w) * step, 0.0)
        v = np.where(active, v + u * step, v)
        worst = np.maximum(worst, np.linalg.norm(e, axis=1))
    return worst


def _records(folder: Path) -> list[dict]:
    path = folder / "results.jsonl"
    if not path.is_file():
        raise GustHoldError(f"{folder}: no results.jsonl (run mtepp montecarlo into it first)")
    records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    records = [r for r in records if r.get("status", "ok") != "error"]
    if not records:
        raise GustHoldError(f"{folder}: no finished run in results.jsonl")
    kind = records[0].get("disturbance", {}).get("kind")
    if kind != "gust":
        raise GustHoldError(
            f"{folder}: the disturbance is {kind!r}, not 'gust' (run the suite with "
            "--disturbance gust:sigma=S,tau=T,wx=X,wy=Y)"
        )
    return records


def _row(name: str, runs: int, worst: dict[str, np.ndarray], band: float) -> str:
    cells = [name, str(runs)]
    for values in worst.values():
        cells.append(
            f"{np.mean(values > band):.0%} / {np.median(values):.2f} / {np.max(values):.2f}"
        )
    return "| " + " | ".join(cells) + " |"


def laws(omega: float, dampings: list[float]) -> dict:
    """The laws compared: the parking PD at each damping ratio, then the braking law."""
    out = {f"park PD zeta {zeta:g}": park_law(omega, zeta) for zeta in dampings}
    out["braking law"] = braking_law
    return out


def from_suite(folder: Path, compared: dict, period: float) -> tuple[int, dict[str, np.ndarray]]:
    """Per run: the learner's worst goal drift and each law's over the same gust."""
    records = _records(folder)
    learner, winds, starts, owner = [], [], [], []
    for i, rec in enumerate(records):
        drift = [d for d in rec["goal_drift"] if d is not None]
        learner.append(max(drift) if drift else math.inf)
        series = gust_series(rec["disturbance"], rec["duration"], PHYSICS_STEP)
        for reached in rec["reached_times"]:
            if reached is None:
                continue
            winds.append(series)
            starts.append(int(round(reached / PHYSICS_STEP)))
            owner.append(i)
    winds_a, starts_a, owner_a = np.array(winds), np.array(starts), np.array(owner)
    out = {"learner": np.array(learner)}
    for name, law in compared.items():
        per_robot = hold(winds_a, starts_a, law, step=PHYSICS_STEP, period=period)
        per_run = np.zeros(len(records))
        np.maximum.at(per_run, owner_a, per_robot)
        out[name] = per_run
    return len(records), out


def from_seeds(
    sigma: float,
    tau: float,
    mean: tuple[float, float],
    runs: int,
    duration: float,
    compared: dict,
    period: float,
) -> dict[str, np.ndarray]:
    """Each law from rest over ``runs`` gusts with seeds ``0 .. runs-1``."""
    winds = np.array(
        [
            gust_series(
                {"sigma": sigma, "tau": tau, "wx": mean[0], "wy": mean[1], "seed": seed},
                duration,
                PHYSICS_STEP,
            )
            for seed in range(runs)
        ]
    )
    starts = np.zeros(runs, dtype=int)
    return {
        name: hold(winds, starts, law, step=PHYSICS_STEP, period=period)
        for name, law in compared.items()
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[1])
    parser.add_argument("--suite", nargs="+", type=Path, default=())
    parser.add_argument("--sigma", type=float, nargs="+", default=(0.5, 1.0))
    parser.add_argument("--tau", type=float, default=5.0)
    parser.add_argument("--mean", type=float, nargs=2, default=(1.0, 1.0))
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--hold", type=float, default=250.0, help="seconds held (no --suite)")
    parser.add_argument("--band", type=float, default=2.0, help="metres (default 2)")
    parser.add_argument("--park-gain", type=float, default=IRLConfig().park_gain)
    parser.add_argument("--park-damping", type=float, nargs="+", default=[IRLConfig().park_damping])
    args = parser.parse_args(argv)
    if args.runs < 1 or args.hold <= 0 or args.band <= 0 or args.park_gain <= 0:
        parser.error("--runs, --hold, --band and --park-gain must be positive")
    if min(args.park_damping) <= 0:
        parser.error("--park-damping ratios must be positive")
    compared = laws(args.park_gain, args.park_damping)
    known = " | ".join(f"{name}, wind known" for name in compared)
    rule = "|---" * (len(compared) + 3) + "|"
    period = IRLConfig().control_period
    cells = "runs beyond the band / median / worst of each run's worst distance (m)"
    if args.suite:
        rows = []
        for folder in args.suite:
            try:
                runs, worst = from_suite(folder, compared, period)
            except GustHoldError as err:
                print(f"bench/gust_hold.py: {err}", file=sys.stderr)
                return 2
            rows.append(_row(folder.name, runs, worst, args.band))
        header = f"| suite | runs | learner | {known} |"
        print("\n".join([f"cells: {cells}", "", header, rule, *rows]))
        return 0
    print(f"cells: {cells}\n\n| gust sigma (m/s) | runs | {known} |")
    print(rule[: -len("|---|")] + "|")
    for sigma in args.sigma:
        worst = from_seeds(
            sigma, args.tau, tuple(args.mean), args.runs, args.hold, compared, period
        )
        print(_row(f"{sigma:g}", args.runs, worst, args.band))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

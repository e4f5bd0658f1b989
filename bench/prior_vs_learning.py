"""Does learning pay? The learner against its own priors where the nominal model is wrong.

Run ``python bench/prior_vs_learning.py --jobs 2`` (a few minutes). For each shipped team
layout and each condition (:data:`CONDITIONS`: the drag-force coupling, gusts, a shear and a
vortex wind, a robot whose motors deliver 60% of their declared gear), it runs the team learner
these ways, seed 0, the wind and the fault hidden from all of them:

- ``nominal frozen``: the nominal-weights prior, never learning (``learn=False``);
- ``learn from nominal``: the shipped learner (``initial_policy="nominal"``, no probing);
- ``learn from nominal, probing 0.1`` and ``learn from pd, probing 0.1``: with probing.

Arrival here is the learner's own rule, measured from the trajectory: a robot has arrived at the
first time it has stayed within 1 m of its goal for 2 s (the harness's stricter rule, ground
speed below 0.1 m/s held to the end, is broken by gust jitter even for a parked robot). ``J`` is
``sum_i (rho T_i + int_0^{T_i} U_i^T P U_i dt)`` with these ``T_i`` (``inf`` if a robot never
arrived); ``away`` is the largest distance from its goal of any robot after it arrived.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.runner import RunSettings, run_episode  # noqa: E402
from harness.scenario import load_scenario  # noqa: E402

LAYOUTS = ("paper_three_robots", "two_robot_head_on", "four_robot_crossing", "eight_robot_swap")
CONDITIONS: dict[str, tuple[str | None, str, float, tuple[str, ...]]] = {
    "force (drag)": (None, "force", 150.0, ()),
    "gust sigma 0.5": ("gust:sigma=0.5,tau=5,wx=1,wy=1", "current", 300.0, ()),
    "gust sigma 1": ("gust:sigma=1,tau=5,wx=1,wy=1", "current", 300.0, ()),
    "shear": ("shear:rate=0.02,wx=1", "current", 150.0, ()),
    "vortex": ("vortex:cx=90,cy=80,strength=600,core=20", "current", 150.0, ()),
    "weak motors": (None, "current", 150.0, ("degrade:strength=0.6,robot=1",)),
}
"""name: (wind spec or ``None`` for the scenario's, coupling, duration in s, faults
(:mod:`harness.faults`): ``weak motors`` is robot 1 delivering 60% of each command, a
``B_s`` the nominal prior gets wrong)."""
CONFIGS: dict[str, dict[str, object]] = {
    "frozen": {"initial_policy": "nominal", "learn": False},
    "learn": {"initial_policy": "nominal", "probing_amplitude": 0.0},
    "learn-probing": {"initial_policy": "nominal", "probing_amplitude": 0.1},
    "pd-probing": {"initial_policy": "pd", "probing_amplitude": 0.1},
}
"""name: the team learner's settings (``--configs``; the first two give the table's ratio)."""
LABELS = {
    "frozen": "nominal prior frozen",
    "learn": "learning from it (default)",
    "learn-probing": "the same, probing 0.1",
    "pd-probing": "learning from the PD prior, probing 0.1",
}
HOLD = 2.0
RADIUS = 1.0


def arrivals(times: np.ndarray, distance: np.ndarray) -> tuple[list[int | None], float]:
    """Index of each robot's arrival (within ``RADIUS`` for ``HOLD`` s) and the largest distance
    of an arrived robot from its goal afterwards. ``distance`` is ``(K + 1, n_robots)``."""
    out: list[int | None] = []
    away = 0.0
    for i in range(distance.shape[1]):
        since = None
        found = None
        for k, t in enumerate(times):
            if distance[k, i] < RADIUS:
                since = t if since is None else since
                if t - since >= HOLD - 1e-9:
                    found = k
                    break
            else:
                since = None
        out.append(found)
        if found is not None:
            away = max(away, float(distance[found:, i].max()))
    return out, away


def _run(task: tuple[str, str, str]) -> dict:
    from mtepp.irl.team import TeamIRLController

    layout, condition, config = task
    wind, coupling, duration, faults = CONDITIONS[condition]
    scenario = load_scenario(str(ROOT / "models" / f"{layout}.xml"))
    problem = scenario.problem
    result = run_episode(
        scenario,
        TeamIRLController(**CONFIGS[config]),
        disturbance=wind,
        settings=RunSettings(duration=duration, coupling=coupling),
        rng=0,
        faults=faults,
    )
    tr = result.trajectory
    distance = np.linalg.norm(tr.positions - problem.goals, axis=2)
    index, away = arrivals(tr.times, distance)
    h = np.diff(tr.times)
    power = np.sum(problem.energy_weight * tr.inputs**2, axis=2) * h[:, None]
    j = 0.0
    for i, k in enumerate(index):
        j = math.inf if k is None else j + problem.rho * tr.times[k] + power[:k, i].sum()
    return {
        "layout": layout,
        "condition": condition,
        "config": config,
        "J": j,
        "arrived": sum(k is not None for k in index),
        "n": problem.n_robots,
        "violations": len(result.safety.violations),
        "away": away,
        "max_abs_u": result.max_abs_u,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--layouts", default=",".join(LAYOUTS))
    parser.add_argument("--conditions", default=",".join(CONDITIONS))
    parser.add_argument("--configs", default=",".join(CONFIGS))
    parser.add_argument("--json", default=None, help="write every run here")
    args = parser.parse_args(argv)
    layouts = args.layouts.split(",")
    conditions = args.conditions.split(",")
    names = args.configs.split(",")
    for what, given, known in (
        ("--layouts", layouts, LAYOUTS),
        ("--conditions", conditions, CONDITIONS),
        ("--configs", names, CONFIGS),
    ):
        unknown = [g for g in given if g not in known]
        if unknown:
            parser.error(f"{what}: unknown {', '.join(unknown)}; choose from {', '.join(known)}")
    if len(names) < 2:
        parser.error("--configs: give at least two (the table divides the second by the first)")
    tasks = [(lay, c, k) for c in conditions for lay in layouts for k in names]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        runs = list(pool.map(_run, tasks))
    if args.json:
        Path(args.json).write_text(json.dumps(runs, indent=1))
    print(
        "| condition | layout | "
        + " | ".join(LABELS[n] for n in names)
        + f" | {names[1]} / {names[0]} |"
    )
    print("|---|---|" + "---|" * (len(names) + 1))
    by = {(r["layout"], r["condition"], r["config"]): r for r in runs}
    for c in conditions:
        for lay in layouts:
            cells = []
            for n in names:
                r = by[(lay, c, n)]
                cells.append(
                    f"{r['J']:.1f} ({r['arrived']}/{r['n']}, {r['violations']}, {r['away']:.2f})"
                )
            learned = by.get((lay, c, names[1]), {}).get("J", math.nan)
            prior = by.get((lay, c, names[0]), {}).get("J", math.nan)
            ratio = learned / prior if math.isfinite(prior) and prior else math.nan
            print(f"| {c} | {lay} | " + " | ".join(cells) + f" | {ratio:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

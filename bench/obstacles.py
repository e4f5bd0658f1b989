"""The obstacle scenarios by controller: home, pair and obstacle violations, clearance, cost.

Run ``python bench/obstacles.py`` (one run of each controller on each scenario, its own wind,
seed 0, 200 s) or ``python bench/obstacles.py --suite RUNS`` (RUNS seeds each under a random
constant wind, ``--wind``, default ``random-constant:max_speed=1``). ``--controllers`` picks
from ``orca``, ``cbf``, ``irl`` (the learner as shipped: its plan around the map, the wall
barrier and the bottleneck rule, no obstacle value), ``irl-plan`` (the learner with the plan
only: ``TeamConfig(wall_barrier=None, bottleneck=None)``, as shipped before the other two) and
``irl-map`` (the shipped learner plus the obstacle argument of :mod:`mtepp.irl.obstacle_term`
subtracted inside phi next to the pair argument: the setting ``TeamConfig.obstacle_term``, off
in the shipped irl). Prints a Markdown table (docs/obstacles.md); a suite also names the seeds
that were not a success on stderr, after a line per run.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.runner import RunSettings, run_episode  # noqa: E402
from harness.scenario import load_scenario  # noqa: E402

SCENARIOS = ("doorway_swap", "corridor_head_on", "cluttered_field")
CONTROLLERS = ("orca", "cbf", "irl", "irl-plan", "irl-map")


def make(name: str):
    """A fresh controller by bench name."""
    if name == "orca":
        from harness.controllers.orca import ORCAController

        return ORCAController()
    if name == "cbf":
        from harness.controllers.cbf import CBFController

        return CBFController()
    from mtepp.irl.team import TeamConfig, TeamIRLController

    if name == "irl":
        return TeamIRLController(team=TeamConfig(time_accounting="per-robot"))
    if name == "irl-plan":
        controller = TeamIRLController(
            team=TeamConfig(time_accounting="per-robot", wall_barrier=None, bottleneck=None)
        )
        controller.name = "irl-plan"
        return controller
    if name != "irl-map":
        raise SystemExit(f"bench/obstacles.py: unknown controller {name!r} (one of {CONTROLLERS})")
    from mtepp.irl.obstacle_term import ObstacleTerm

    controller = TeamIRLController(
        team=TeamConfig(time_accounting="per-robot", obstacle_term=ObstacleTerm())
    )
    controller.name = "irl-map"
    return controller


def measure(scenario, name: str, *, wind: str | None, seed: int, duration: float) -> dict:
    """One run: every robot home, violations, clearances, J_per_robot, wall time."""
    started = time.perf_counter()
    result = run_episode(
        scenario, make(name), disturbance=wind, settings=RunSettings(duration=duration), rng=seed
    )
    safety = result.safety
    return {
        "home": sum(result.arrived),
        "robots": len(result.arrived),
        "pair": len(safety.violations),
        "obstacle": len(safety.obstacle_violations),
        "separation": safety.min_separation,
        "clearance": safety.min_obstacle_clearance,
        "j": result.j_per_robot,
        "wall": time.perf_counter() - started,
    }


def _number(value: float | None, digits: int = 1) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", type=int, default=0, metavar="RUNS")
    parser.add_argument(
        "--first-seed", type=int, default=0, help="a suite's seeds start here (split a suite)"
    )
    parser.add_argument("--wind", default="random-constant:max_speed=1")
    parser.add_argument("--duration", type=float, default=200.0)
    parser.add_argument("--controllers", default="orca,cbf,irl,irl-map")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    args = parser.parse_args(argv)
    names = [c for c in args.controllers.split(",") if c]
    for name in names:
        if name not in CONTROLLERS:
            parser.error(f"--controllers: unknown {name!r} (one of {', '.join(CONTROLLERS)})")
    if args.suite < 0:
        parser.error(f"--suite must be >= 0 runs; got {args.suite}")
    if args.first_seed < 0:
        parser.error(f"--first-seed must be >= 0; got {args.first_seed}")
    single = args.suite == 0
    if single:
        print(
            "| scenario | controller | home | pair viol. | obstacle viol. | min sep. (m) "
            "| min clearance (m) | J_per_robot |"
        )
        print("|---|---|---|---|---|---|---|---|")
    else:
        last = args.first_seed + args.suite - 1
        print(
            f"{args.suite} runs each (seeds {args.first_seed}-{last}), wind {args.wind}, "
            f"{args.duration:g} s"
        )
        print(
            "| scenario | controller | runs all home | runs with pair viol. "
            "| runs with obstacle viol. | worst min clearance (m) | mean J_per_robot |"
        )
        print("|---|---|---|---|---|---|---|")
    for scenario_name in [s for s in args.scenarios.split(",") if s]:
        scenario = load_scenario(ROOT / "models" / f"{scenario_name}.xml")
        for name in names:
            if single:
                row = measure(scenario, name, wind=None, seed=0, duration=args.duration)
                print(
                    f"| {scenario_name} | {name} | {row['home']}/{row['robots']} | {row['pair']} "
                    f"| {row['obstacle']} | {_number(row['separation'])} "
                    f"| {_number(row['clearance'])} | {_number(row['j'])} |",
                    flush=True,
                )
                continue
            rows = []
            for seed in range(args.first_seed, args.first_seed + args.suite):
                row = measure(scenario, name, wind=args.wind, seed=seed, duration=args.duration)
                rows.append(row)
                print(  # progress, one line per run
                    f"  {scenario_name} {name} seed {seed}: home {row['home']}/{row['robots']}, "
                    f"pair {row['pair']}, obstacle {row['obstacle']}, "
                    f"clearance {_number(row['clearance'])} m, J {_number(row['j'])}, "
                    f"{row['wall']:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
            costs = [r["j"] for r in rows if r["j"] is not None]
            failed = [
                seed
                for seed, r in enumerate(rows, start=args.first_seed)
                if r["home"] < r["robots"] or r["pair"] or r["obstacle"]
            ]
            if failed:
                print(f"  {scenario_name} {name}: seeds not a success: {failed}", file=sys.stderr)
            print(
                f"| {scenario_name} | {name} "
                f"| {sum(r['home'] == r['robots'] for r in rows)}/{len(rows)} "
                f"| {sum(r['pair'] > 0 for r in rows)} | {sum(r['obstacle'] > 0 for r in rows)} "
                f"| {_number(min(r['clearance'] for r in rows))} "
                f"| {_number(float(np.mean(costs)) if costs else None)} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

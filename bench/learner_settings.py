"""Two learner settings measured against what they trade: the wind estimate under sensor noise,
and the parked robots' hold gain under gusts.

    python bench/learner_settings.py wind-estimate [--runs 10]
        [--values difference:0.1 difference:1 kalman]
    python bench/learner_settings.py park-gain [--runs 4] [--values 0.5 0.7 1 2 4]

``wind-estimate``: the four-robot crossing under the combined faults of ``bench/faults.py``
(position noise 0.5 m, velocity noise 0.1 m/s, latency 2 periods, one robot at 70 %), a random
constant wind up to 2 m/s, 80 s, runs ``k = 0 .. runs-1`` with seed ``k``, for each wind
estimate: ``difference:TAU`` is ``IRLConfig(wind_estimate="difference",
wind_time_constant=TAU)``, ``kalman`` the Kalman filter with its defaults and ``kalman:DRIFT``
with ``wind_drift=DRIFT``: runs that crossed ``r_s``, runs with every robot home, the worst
margin. ``park-gain``: the four-robot crossing under gusts (``sigma = 1``, ``tau = 5`` s,
mean (1, 1) m/s), 300 s, the same seeds, for each ``IRLConfig.park_gain``: the worst
``goal_drift`` (farthest from its goal after reaching it) of each run. Prints Markdown.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from harness.runner import RunSettings, run_episode
from harness.scenario import load_scenario
from mtepp.irl.team import TeamIRLController

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "models" / "four_robot_crossing.xml"
COMBINED = ("noise:position=0.5,velocity=0.1", "latency:2", "degrade:strength=0.7")
GUST = "gust:sigma=1,tau=5,wx=1,wy=1"


def _wind_settings(value: str) -> dict[str, object]:
    """``difference:TAU``, ``kalman`` or ``kalman:DRIFT`` as ``IRLConfig`` fields."""
    kind, _, number = value.partition(":")
    if kind == "difference" and number:
        return {"wind_estimate": "difference", "wind_time_constant": float(number)}
    if kind == "kalman":
        return {"wind_estimate": "kalman", **({"wind_drift": float(number)} if number else {})}
    raise ValueError(
        f"wind-estimate --values {value!r}: expected difference:TAU, kalman or kalman:DRIFT "
        "(e.g. difference:0.1 kalman)"
    )


def wind_estimate(values: list[str], runs: int) -> None:
    """One row per wind estimate: violating runs, runs all home, the worst margin."""
    scenario = load_scenario(SCENARIO)
    settings = {value: _wind_settings(value) for value in values}
    print("| wind estimate | runs crossing r_s | runs all home | worst margin (m) |")
    print("|---|---|---|---|")
    for value in values:
        records = [
            run_episode(
                scenario,
                TeamIRLController(**settings[value]),
                disturbance="random-constant:max_speed=2",
                faults=COMBINED,
                rng=k,
            ).to_dict()
            for k in range(runs)
        ]
        violating = sum(r["violations"] > 0 for r in records)
        home = sum(bool(r["all_arrived"]) for r in records)
        worst = min(r["worst_margin"] for r in records)
        print(f"| `{value}` | {violating}/{runs} | {home}/{runs} | {worst:.1f} |", flush=True)


def park_gain(values: list[float], runs: int) -> None:
    """One row per gain: each run's worst goal drift after arrival."""
    scenario = load_scenario(SCENARIO)
    print("| park_gain (rad/s) | worst goal drift per run (m) |")
    print("|---|---|")
    for value in values:
        drifts = [
            run_episode(
                scenario,
                TeamIRLController(park_gain=value),
                disturbance=GUST,
                settings=RunSettings(duration=300),
                rng=k,
            ).to_dict()["worst_goal_drift"]
            for k in range(runs)
        ]
        shown = ", ".join("-" if d is None else f"{d:.2f}" for d in drifts)
        print(f"| {value:g} | {shown} |", flush=True)


def main() -> None:
    """The command line (module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiment", choices=("wind-estimate", "park-gain"))
    parser.add_argument("--runs", type=int, default=None, help="seeds 0..runs-1")
    parser.add_argument("--values", nargs="+", default=None)
    args = parser.parse_args()
    if args.experiment == "wind-estimate":
        try:
            for value in args.values or ():
                _wind_settings(value)
        except ValueError as error:
            parser.error(str(error))
        wind_estimate(args.values or ["difference:0.1", "difference:1", "kalman"], args.runs or 10)
    else:
        try:
            gains = [float(v) for v in args.values] if args.values else [0.5, 0.7, 1.0, 2.0, 4.0]
        except ValueError:
            parser.error(f"park-gain --values must be numbers (rad/s); got {args.values}")
        park_gain(gains, args.runs or 4)


if __name__ == "__main__":
    main()

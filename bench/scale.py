"""How the harness and the controllers scale with the team size: antipodal swaps on a circle.

    python bench/scale.py [--sizes 3 8 16 32 64 128] [--controllers irl orca pd]
                          [--duration 120] [--timeout 300] [--markdown] [--config JSON]

For each ``N`` the scenario is :func:`harness.scenario.generate.circle_swap_scenario` with
radius 150 m and ``r_s = min(30, 0.34 x spacing)`` rounded to 0.5 m, where the spacing of
adjacent starts is ``300 sin(pi / N)`` m (``N = 8`` is ``models/eight_robot_swap.xml``'s
geometry; ``N = 64`` is ``models/circle_64_swap.xml``, ``r_s = 5`` m), wind (2, 2) m/s, seed 0.

Every run is its own process (``--timeout`` seconds of wall time, then it is killed and
reported as such, so a slow controller does not hang the table). The CPU column is the run's
``time.process_time()`` around :func:`harness.runner.run_episode` divided by the simulated
duration (start-up and the scenario's loading excluded); ``per period`` is that CPU divided by
the number of control periods. Then, for each controller, the exponent ``p`` of a least-squares
fit ``CPU per period ~ N^p`` over the runs from ``N = 8`` up that finished (``N log N`` over
8-128 is ``p = 1.31``). ``--controllers harness`` adds a controller that holds zero inputs at no
cost: its row is the harness's own per-period work. ``--config '{"FIELD": VALUE}'`` adds the team
learner with those ``IRLConfig`` fields (``"pair": {...}`` for ``PairTerm`` fields) as a
controller ``irl+CONFIG``, as ``bench/random_scenarios.py`` does. Shared machines skew times: the
load average is printed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

RADIUS = 150.0
WIND = (2.0, 2.0)
N_LOG_N = math.log(128 * math.log(128) / (8 * math.log(8))) / math.log(16)


def safety_distance(n_robots: int) -> float:
    """``r_s`` for ``n_robots`` on the bench's circle (m)."""
    spacing = 2 * RADIUS * math.sin(math.pi / n_robots)
    return min(30.0, round(0.34 * spacing * 2) / 2)


def scenario_text(n_robots: int) -> str:
    """The bench's circle swap for ``n_robots``, as MJCF text."""
    from harness.scenario.generate import circle_swap_scenario

    return circle_swap_scenario(
        n_robots=n_robots, radius=RADIUS, safety_distance=safety_distance(n_robots), wind=WIND
    )


class HarnessOnly:
    """``--controllers harness``: zero inputs at no cost, so the run's CPU is the harness's own
    per-period work (physics, integrated costs, safety watch, arrivals, samples)."""

    name = "harness"

    def reset(self, problem, *, rng, simulator=None):
        from mtepp.cost import RunningCost
        from mtepp.interface import EpisodeSetup

        self.zeros = problem.starts * 0.0
        return EpisodeSetup(0.05, RunningCost.from_problem(problem))

    def act(self, observation):
        return self.zeros

    def summary(self):
        from mtepp.interface import ControllerReport

        return ControllerReport(mode="none")


def config_learner(config: dict) -> object:
    """The team learner with the ``--config`` settings (``bench/random_scenarios.py``'s
    ``learner_with``)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from random_scenarios import learner_with

    return learner_with(**config)()


def one_run(path: str, controller: str, duration: float) -> dict[str, object]:
    """Run one episode in this process; what the table shows, as plain data."""
    import numpy as np

    from harness.controllers import make_controller
    from harness.runner import RunSettings, run_episode
    from harness.scenario import load_scenario

    scenario = load_scenario(path)
    if controller.startswith("irl+"):  # --config: the team learner with those settings
        built = config_learner(json.loads(controller[4:]))
    else:
        built = HarnessOnly() if controller == "harness" else make_controller(controller)
    cpu = time.process_time()
    result = run_episode(scenario, built, rng=0, settings=RunSettings(duration=duration))
    cpu = time.process_time() - cpu
    n = scenario.problem.n_robots
    return {
        "cpu_s": cpu,
        "periods": len(result.trajectory.inputs),
        "arrived": int(sum(result.arrived)),
        "n_robots": n,
        "min_separation": float(result.safety.min_separation),
        "safety_distance": float(scenario.problem.safety_distance),
        "violations": len(result.safety.violations),
        "j_per_robot": None if result.j_per_robot is None else float(result.j_per_robot) / n,
        "finite": bool(np.isfinite(result.j_team)),
    }


def run_in_child(path: Path, controller: str, duration: float, timeout: float) -> dict:
    """:func:`one_run` in a fresh interpreter, killed after ``timeout`` s of wall time."""
    argv = [sys.executable, __file__, "--one", str(path), controller, str(duration)]
    started = time.perf_counter()
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"status": f"timeout > {timeout:g} s"}
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines() or [f"exit status {done.returncode}"]
        return {"status": f"error: {lines[-1][:80]}"}
    run = json.loads(done.stdout)
    if "error" in run:
        return {"status": f"error: {run['error']}"}
    return {"status": "ok", "wall_s": time.perf_counter() - started, **run}


def fit_exponent(sizes: list[int], per_period: list[float]) -> float | None:
    """Least-squares slope of ``log(per_period)`` against ``log(N)`` (``None`` below 2 points)."""
    if len(sizes) < 2:
        return None
    xs = [math.log(n) for n in sizes]
    ys = [math.log(c) for c in per_period]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx


def row(n: int, controller: str, run: dict, duration: float) -> list[str]:
    """One line of the table."""
    if run["status"] != "ok":
        return [str(n), f"{safety_distance(n):g}", controller, run["status"], "", "", "", "", ""]
    j = run["j_per_robot"]
    return [
        str(n),
        f"{run['safety_distance']:g}",
        controller,
        f"{run['cpu_s'] / duration:.3f}",
        f"{1e3 * run['cpu_s'] / run['periods']:.2f}",
        f"{run['arrived']}/{run['n_robots']}",
        f"{run['min_separation']:.2f}",
        str(run["violations"]),
        "-" if j is None else f"{j:.1f}",
    ]


HEADER = [
    "N",
    "r_s (m)",
    "controller",
    "CPU s per sim s",
    "CPU ms per period",
    "arrived",
    "min sep (m)",
    "violations",
    "J per robot",
]


def main() -> None:
    if len(sys.argv) == 5 and sys.argv[1] == "--one":  # the child process of run_in_child
        try:
            print(json.dumps(one_run(sys.argv[2], sys.argv[3], float(sys.argv[4]))))
        except Exception as exc:  # one line for the table (a bug still has its message)
            print(json.dumps({"error": f"{type(exc).__name__}: {exc}"}))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[3, 8, 16, 32, 64, 128])
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=["irl", "orca", "pd"],
        help="controller names (and 'harness'); '' for none, e.g. with --config alone",
    )
    parser.add_argument("--duration", type=float, default=120.0)
    parser.add_argument("--timeout", type=float, default=300.0, help="wall seconds per run")
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument(
        "--config",
        default=None,
        help="JSON of IRLConfig fields (and 'pair': PairTerm fields): adds a controller "
        "'irl+CONFIG', as in bench/random_scenarios.py, e.g. '{\"prior_ridge\": 0.03}'",
    )
    args = parser.parse_args()
    if any(n < 2 for n in args.sizes):
        parser.error("--sizes: every team size must be at least 2")
    if args.config is not None:
        try:
            config = json.loads(args.config)
            if not isinstance(config, dict):
                raise ValueError(f"expected a JSON object of settings, got {config!r}")
            config_learner(config)  # bad settings fail here, once, with their own message
        except (ValueError, TypeError) as error:
            parser.error(f"--config {args.config!r}: {error}")
        args.controllers = [*args.controllers, "irl+" + json.dumps(config)]
    args.controllers = [c for c in args.controllers if c]
    if not args.controllers:
        parser.error("--controllers: nothing to run (name a controller, or add --config)")

    print(
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
        f"{args.duration:g} s per run, timeout {args.timeout:g} s",
        flush=True,
    )
    results: dict[tuple[int, str], dict] = {}
    lines = []
    with tempfile.TemporaryDirectory() as folder:
        for n in args.sizes:
            path = Path(folder) / f"circle_{n}_swap.xml"
            path.write_text(scenario_text(n))
            for controller in args.controllers:
                run = run_in_child(path, controller, args.duration, args.timeout)
                results[n, controller] = run
                lines.append(row(n, controller, run, args.duration))
                print("  ".join(lines[-1]), file=sys.stderr if args.markdown else sys.stdout)
    if args.markdown:
        print("| " + " | ".join(HEADER) + " |")
        print("|" + "---|" * len(HEADER))
        for line in lines:
            print("| " + " | ".join(cell or " " for cell in line) + " |")
    print()
    for controller in args.controllers:
        done = [
            (n, results[n, controller])
            for n in args.sizes
            if n >= 8 and results[n, controller]["status"] == "ok"
        ]
        exponent = fit_exponent([n for n, _ in done], [r["cpu_s"] / r["periods"] for _, r in done])
        sizes = ", ".join(str(n) for n, _ in done) or "none"
        text = "-" if exponent is None else f"{exponent:.2f}"
        print(
            f"{controller}: CPU per control period ~ N^{text} over N = {sizes} "
            f"(N log N over 8-128: N^{N_LOG_N:.2f})"
        )


if __name__ == "__main__":
    main()

"""Throughput of Monte Carlo suites against the physics limit.

    python bench/montecarlo.py [--runs 40] [--workers K] [--controller pd] [--duration 80]

Prints runs per second and simulated robot-seconds per wall-second for (1) bare
``mujoco.mj_step`` of the same model in this process, the physics limit of one core;
(2) bare batched stepping, ``mujoco.rollout.rollout`` of ``--runs`` open-loop runs of the same
model in this process (``K`` threads); (3) one :func:`run_episode` in this process; (4) a suite
through :func:`run_suite` with ``K`` workers; and the learning time (an episodic suite learns
once, see ``--episodes``) apart from the per-run time, with the projected wall time of 1000
runs. The machine's load average is printed: shared machines skew wall times.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import mujoco.rollout
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.controllers import make_controller  # noqa: E402
from harness.runner import RunSettings, run_episode  # noqa: E402
from harness.scenario import load_scenario  # noqa: E402
from harness.suite import SuiteConfig, run_suite  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "models/paper_three_robots.xml"))
    parser.add_argument("--disturbance", default="random-constant:max_speed=2")
    parser.add_argument("--controller", default="pd")
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--duration", type=float, default=80.0)
    parser.add_argument("--episodes", type=int, default=None)
    args = parser.parse_args()

    scenario = load_scenario(args.scenario)
    n_robots = scenario.problem.n_robots
    model, data = scenario.model, mujoco.MjData(scenario.model)
    steps = int(round(args.duration / model.opt.timestep))
    print(
        f"scenario {scenario.name}: {n_robots} robots, timestep {model.opt.timestep:g} s, "
        f"{steps} steps per {args.duration:g} s run; load average "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )

    started, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    physics, physics_cpu = time.perf_counter() - started, time.process_time() - cpu
    limit = n_robots * args.duration / physics
    print(
        f"bare mj_step:      {physics:7.3f} s per run (CPU {physics_cpu:.3f} s)   "
        f"{1 / physics:8.2f} runs/s {limit:8.0f} robot-s/s  (physics limit)"
    )

    workers = args.workers or len(os.sched_getaffinity(0))
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    mujoco.mj_resetData(model, data)
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    initial = np.tile(state, (args.runs, 1))
    control = np.zeros((args.runs, steps, model.nu))
    threads = [mujoco.MjData(model) for _ in range(workers)]
    started = time.perf_counter()
    mujoco.rollout.rollout(model, threads, initial, control)
    batched = time.perf_counter() - started
    print(
        f"mujoco.rollout:    {batched / args.runs:7.3f} s per run ({args.runs} runs, {workers} "
        f"threads)   {args.runs / batched:8.2f} runs/s "
        f"{n_robots * args.duration * args.runs / batched:8.0f} robot-s/s  (batched limit)"
    )

    settings = RunSettings(duration=args.duration)
    options = SuiteConfig(
        scenario=args.scenario, runs=1, disturbance=args.disturbance, episodes=args.episodes
    ).options
    # an episodic suite learns once and every run reuses the policy: time the reuses
    times, cpus, state = [], [], None
    while len(times) < 3:
        controller = make_controller(args.controller, options)
        if state is not None:
            controller.load_state(state)
        started, cpu = time.perf_counter(), time.process_time()
        run_episode(
            scenario,
            controller,
            disturbance=args.disturbance,
            rng=len(times),
            settings=settings,
            episodic=args.episodes is not None,
        )
        if args.episodes is not None and state is None and hasattr(controller, "export_state"):
            state = controller.export_state()
            continue
        times.append(time.perf_counter() - started)
        cpus.append(time.process_time() - cpu)
    one, one_cpu = min(times), min(cpus)
    rate = n_robots * args.duration / one
    label = "one run (reused)" if state is not None else "one run_episode"
    print(
        f"{label}:  {one:7.3f} s per run (CPU {one_cpu:.3f} s)   {1 / one:8.2f} runs/s "
        f"{rate:8.0f} robot-s/s  ({rate / limit:.1%} of the physics limit; by CPU "
        f"{physics_cpu / one_cpu:.1%})"
    )

    config = SuiteConfig(
        scenario=args.scenario,
        runs=args.runs,
        disturbance=args.disturbance,
        controller=args.controller,
        duration=args.duration,
        episodes=args.episodes,
    )
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        summary = run_suite(
            config,
            out=Path(folder) / "suite",
            workers=args.workers,
            policy_cache=Path(folder) / "cache",
        )
        wall = time.perf_counter() - started
    learning = (summary["suite"].get("learning") or {}).get("learning_wall_time_s", 0.0) or 0.0
    per_run = (wall - learning) / args.runs
    rate = n_robots * args.duration / per_run
    print(
        f"suite of {args.runs} runs, {workers} workers: {wall:.1f} s wall "
        f"(learning {learning:.1f} s, then {per_run:.3f} s per run)   {1 / per_run:.2f} runs/s "
        f"{rate:.0f} robot-s/s  ({rate / limit:.1%} of one core's physics limit, "
        f"{batched / args.runs / per_run:.1%} of mujoco.rollout's runs/s)"
    )
    print(
        f"projected 1000 runs: {learning + 1000 * per_run:.0f} s at this load; idle machine "
        f"~{learning + 1000 * one_cpu / workers:.0f} s (1000 x CPU per run / {workers} workers); "
        f"errors {summary['errors']}"
    )


if __name__ == "__main__":
    main()

"""Throughput of Monte Carlo suites, unbatched and in lockstep batches, against the physics.

    python bench/montecarlo.py [--runs 16] [--batches 1,8,16] [--workers K]
                               [--controller irl] [--duration 80] [--episodes K]

Prints runs per second (and simulated robot-seconds per wall-second) for:

1. bare ``mujoco.mj_step`` of the same model in this process: one core's physics limit;
2. bare batched stepping of ``--runs`` open-loop runs of the same model: ``mujoco.batch.Batch``
   (one thread, and ``K`` threads) and ``mujoco.rollout.rollout`` (``K`` threads);
3. one :func:`run_episode` in this process (unbatched);
4. for each ``B`` of ``--batches``: the ``--runs`` runs of the suite (the same seeds as
   ``mtepp montecarlo --seed 0``) through :func:`harness.suite.runs.execute_batch` in batches
   of ``B`` in this process (``B = 1`` is the unbatched path, ``run_episode`` per run), wall
   and CPU time per run;
5. the suite through :func:`run_suite` with ``K`` workers and the largest ``B``, and the
   projected wall time of 1000 runs.

The default is the paper scenario with online learning in every run (``--controller irl``);
``--episodes K`` learns once and reuses the policy. The machine's load average is printed:
shared machines skew wall times (the CPU times are steadier).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import mujoco.batch
import mujoco.rollout
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.controllers import make_controller  # noqa: E402
from harness.runner import RunSettings, run_episode  # noqa: E402
from harness.scenario import load_scenario  # noqa: E402
from harness.suite import SuiteConfig, run_suite  # noqa: E402
from harness.suite.run_suite import suite_tasks  # noqa: E402
from harness.suite.runs import execute_batch  # noqa: E402


def _batches(text: str) -> list[int]:
    values = [int(v) for v in text.split(",") if v.strip()]
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"expected batch sizes >= 1 like 1,8,32; got {text!r}")
    return values


def _line(label: str, per_run: float, n_robots: int, duration: float, extra: str = "") -> None:
    rate = n_robots * duration / per_run
    print(
        f"{label:34s} {per_run:7.3f} s per run {1 / per_run:8.2f} runs/s "
        f"{rate:8.0f} robot-s/s{extra}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "models/paper_three_robots.xml"))
    parser.add_argument("--disturbance", default="random-constant:max_speed=2")
    parser.add_argument("--controller", default="irl")
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--batches", type=_batches, default=[1, 8, 16])
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--duration", type=float, default=80.0)
    parser.add_argument("--episodes", type=int, default=None)
    parser.add_argument("--no-suite", action="store_true", help="skip the run_suite line")
    args = parser.parse_args()

    scenario = load_scenario(args.scenario)
    n_robots = scenario.problem.n_robots
    model, data = scenario.model, mujoco.MjData(scenario.model)
    steps = int(round(args.duration / model.opt.timestep))
    workers = args.workers or len(os.sched_getaffinity(0))
    print(
        f"scenario {scenario.name}: {n_robots} robots, timestep {model.opt.timestep:g} s, "
        f"{steps} steps per {args.duration:g} s run; controller {args.controller}"
        f"{'' if args.episodes is None else f' (episodic, {args.episodes} episodes)'}; "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )

    # -- the physics alone ---------------------------------------------------------------
    started, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    physics, physics_cpu = time.perf_counter() - started, time.process_time() - cpu
    _line(
        "bare mj_step (physics limit)",
        physics,
        n_robots,
        args.duration,
        f"  (CPU {physics_cpu:.3f} s per run)",
    )

    for threads in sorted({1, workers}):
        batch = mujoco.batch.Batch(model, args.runs, nthread=threads)
        started = time.perf_counter()
        batch.rollout(steps, record=("qpos",))
        wall = time.perf_counter() - started
        _line(
            f"mujoco.batch, {threads} thread{'s' if threads > 1 else ''}",
            wall / args.runs,
            n_robots,
            args.duration,
            f"  ({args.runs} runs)",
        )

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    mujoco.mj_resetData(model, data)
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    initial = np.tile(state, (args.runs, 1))
    control = np.zeros((args.runs, steps, model.nu))
    datas = [mujoco.MjData(model) for _ in range(workers)]
    started = time.perf_counter()
    mujoco.rollout.rollout(model, datas, initial, control)
    rolled = time.perf_counter() - started
    _line(
        f"mujoco.rollout, {workers} threads",
        rolled / args.runs,
        n_robots,
        args.duration,
        f"  ({args.runs} runs)",
    )

    # -- one run, unbatched --------------------------------------------------------------
    settings = RunSettings(duration=args.duration)
    options = SuiteConfig(
        scenario=args.scenario, runs=1, disturbance=args.disturbance, episodes=args.episodes
    ).options
    times, cpus, state_ = [], [], None
    while len(times) < 2:  # an episodic suite learns once and every run reuses the policy
        controller = make_controller(args.controller, options)
        if state_ is not None:
            controller.load_state(state_)
        started, cpu = time.perf_counter(), time.process_time()
        run_episode(
            scenario,
            controller,
            disturbance=args.disturbance,
            rng=len(times),
            settings=settings,
            episodic=args.episodes is not None and state_ is None,
        )
        if args.episodes is not None and state_ is None and hasattr(controller, "export_state"):
            state_ = controller.export_state()
            continue
        times.append(time.perf_counter() - started)
        cpus.append(time.process_time() - cpu)
    _line(
        "one run_episode",
        min(times),
        n_robots,
        args.duration,
        f"  (CPU {min(cpus):.3f} s; physics {physics_cpu / min(cpus):.0%} of it)",
    )

    # -- the suite's runs in batches, in this process -------------------------------------
    config = SuiteConfig(
        scenario=args.scenario,
        runs=args.runs,
        disturbance=args.disturbance,
        controller=args.controller,
        duration=args.duration,
        episodes=args.episodes,
    )
    with tempfile.TemporaryDirectory() as folder:
        tasks = suite_tasks(config, range(args.runs), policy_cache=Path(folder) / "cache")
        best_cpu = np.inf
        for size in args.batches:
            size = min(size, args.runs)
            started, cpu = time.perf_counter(), time.process_time()
            errors = 0
            for k in range(0, len(tasks), size):
                records = execute_batch(tasks[k : k + size])
                errors += sum(r["status"] != "ok" for r in records)
            wall = (time.perf_counter() - started) / args.runs
            cpu_run = (time.process_time() - cpu) / args.runs
            best_cpu = min(best_cpu, cpu_run)
            _line(
                f"batch B={size} (1 process)",
                wall,
                n_robots,
                args.duration,
                f"  (CPU {cpu_run:.3f} s per run; errors {errors})",
            )
        print(
            f"1000 runs at the best batch's CPU per run on {workers} cores: "
            f"~{1000 * best_cpu / workers:.0f} s (an idle machine)"
        )
        if args.no_suite:
            print(f"load average {os.getloadavg()[0]:.1f} at the end")
            return
        size = min(max(args.batches), args.runs)
        started = time.perf_counter()
        summary = run_suite(
            config,
            out=Path(folder) / "suite",
            workers=args.workers,
            policy_cache=Path(folder) / "cache",
            batch=size,
        )
        wall = time.perf_counter() - started
    learning = (summary["suite"].get("learning") or {}).get("learning_wall_time_s", 0.0) or 0.0
    per_run = (wall - learning) / args.runs
    _line(
        f"run_suite, {workers} workers, --batch {size}",
        per_run,
        n_robots,
        args.duration,
        f"  ({wall:.1f} s wall, learning {learning:.1f} s; errors {summary['errors']}, "
        f"collisions {summary['collisions']})",
    )
    print(
        f"projected 1000 runs at this load: {learning + 1000 * per_run:.0f} s "
        f"(load average {os.getloadavg()[0]:.1f} at the end)"
    )


if __name__ == "__main__":
    main()

"""The single-robot benchmark of the IRL learner: prints one table.

For each mode (``online``: one run, no resets; ``episodic``: learning episodes in a resettable
copy of the world first) and each case (the paper's robots 1, 2, 3 alone under W = (2, 2),
and robot 1 under random constant winds up to 3 m/s), it runs the learner over seeds and
reports arrivals, J / J* (J = int (1 + u'u) dt to arrival, the true cost), arrival time,
max |u|, convergence and wall time (learning + an 80 s run).

J* is the single robot's offline optimum with the wind known, computed here in closed form:
for a fixed arrival time the axes decouple and each is a minimum-energy double integrator with
``|u| <= U_M`` (Pontryagin: ``u = clip(a + b t)``), then a scalar search over the time.

Examples
--------
python bench/single_robot.py                       # MuJoCo harness, both modes, all cases
python bench/single_robot.py --world exact         # the closed-form world (fast)
python bench/single_robot.py --mode online --cases r1 --family iso4   # an ablation row
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import fsolve, minimize_scalar

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mtepp.irl.controller import IRLConfig, IRLController, run_exact_episode  # noqa: E402
from mtepp.problem import TeamProblem  # noqa: E402

PAPER_ROBOTS = {  # start, goal
    "r1": ((185.0, 160.0), (0.0, 0.0)),
    "r2": ((0.0, 160.0), (185.0, 0.0)),
    "r3": ((90.0, 150.0), (0.0, 60.0)),
}


# ---------------------------------------------------------------------------- J* (closed form)
def _axis_energy(offset: float, ground: float, horizon: float, bound: float = 1.0) -> float:
    """Minimum of int u^2 over [0, T] taking (offset, ground) to (0, 0), |u| <= bound."""
    t_mat = np.array([[horizon**2 / 2, horizon**3 / 6], [horizon, horizon**2 / 2]])
    a, b = np.linalg.solve(t_mat, [-offset - ground * horizon, -ground])
    if max(abs(a), abs(a + b * horizon)) <= bound:
        return a**2 * horizon + a * b * horizon**2 + b**2 * horizon**3 / 3
    t = np.linspace(0.0, horizon, 4001)

    def ends(p: np.ndarray) -> list[float]:
        u = np.clip(p[0] + p[1] * t, -bound, bound)
        g = ground + np.concatenate([[0], np.cumsum((u[1:] + u[:-1]) / 2 * np.diff(t))])
        x = offset + np.concatenate([[0], np.cumsum((g[1:] + g[:-1]) / 2 * np.diff(t))])
        return [x[-1], g[-1]]

    p, _, ier, _ = fsolve(ends, [a, b], full_output=True)
    if ier != 1 or max(abs(r) for r in ends(p)) > 1e-6:
        return np.inf
    u = np.clip(p[0] + p[1] * t, -bound, bound)
    return float(np.trapezoid(u**2, t))


def optimum(start, goal, wind, bound: float = 1.0) -> tuple[float, float]:
    """``(J*, T*)`` of ``min T + int u'u dt`` for one robot, wind known, ``V(0) = 0``."""
    e0 = np.subtract(start, goal, dtype=float)
    g0 = np.asarray(wind, dtype=float)

    def cost(horizon: float) -> float:
        return horizon + sum(_axis_energy(e0[k], g0[k], horizon, bound) for k in range(2))

    grid = np.linspace(5.0, 150.0, 30)
    values = [cost(h) for h in grid]
    k = int(np.argmin(values))
    res = minimize_scalar(
        cost,
        bounds=(grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]),
        method="bounded",
        options={"xatol": 1e-5},
    )
    return float(res.fun), float(res.x)


def _optimum_job(key: tuple) -> tuple[float, float]:
    return optimum(*key)


# ---------------------------------------------------------------------------- cases
PROBES = [  # start, goal (0, 0), wind: short and long trips, head / tail / cross winds
    ((10.0, 5.0), (2.0, 2.0)),
    ((10.0, 5.0), (-3.0, 0.0)),
    ((-40.0, 60.0), (2.0, 2.0)),
    ((-40.0, 60.0), (-3.0, 0.0)),
    ((300.0, -250.0), (2.0, 2.0)),
    ((90.0, 90.0), (0.0, 3.0)),
    ((0.0, 160.0), (3.0, 0.0)),
    ((185.0, 160.0), (-2.0, -2.0)),
]


def random_winds(n: int, seed: int = 2024, max_speed: float = 3.0) -> list[tuple[float, float]]:
    """``n`` constant winds, uniform over the disc of radius ``max_speed``."""
    rng = np.random.default_rng(seed)
    speed = max_speed * np.sqrt(rng.uniform(size=n))
    angle = rng.uniform(0, 2 * np.pi, size=n)
    return [(float(s * np.cos(a)), float(s * np.sin(a))) for s, a in zip(speed, angle)]


def _scenario_xml(start, goal, wind, directory: Path) -> Path:
    template = (ROOT / "models" / "single_robot.xml").read_text()
    text = template.replace('pos="185 160 0"', f'pos="{start[0]:g} {start[1]:g} 0"')
    text = text.replace(
        'name="goal_1" type="cylinder" size="1.5 0.05" pos="0 0 0"',
        f'name="goal_1" type="cylinder" size="1.5 0.05" pos="{goal[0]:g} {goal[1]:g} 0"',
    )
    text = text.replace('data="constant:2,2"', f'data="constant:{wind[0]:.6g},{wind[1]:.6g}"')
    path = directory / f"single_{start[0]:g}_{start[1]:g}_{goal[0]:g}_{goal[1]:g}.xml"
    path.write_text(text)
    return path


class _Frozen(IRLController):
    """Ablation helper: the basis's nominal weights, no learning (a yardstick, not a learner)."""

    def reset(self, problem, *, rng=None, simulator=None):
        setup = super().reset(problem, rng=rng, simulator=None)
        for robot in self.robots:
            robot.weights = robot.basis.nominal_weights()
        self.learning = self._probing = False
        self.reason = "nominal weights, no learning"
        return setup


def one_run(job: dict) -> dict:
    cpu_started = time.process_time()
    cfg = IRLConfig(**job["config"])
    start, goal, wind = job["start"], job["goal"], job["wind"]
    controller = (_Frozen if job["variant"] == "nominal" else IRLController)(cfg)
    episodic = cfg.mode == "episodic"
    if job["world"] == "exact":
        problem = TeamProblem(starts=[start], goals=[goal])
        out = run_exact_episode(
            problem, controller, wind, duration=job["duration"], rng=job["seed"], episodic=episodic
        )
        arrival = float(out["arrival_times"][0])
        j = float(out["J"][0])
        max_u, wall, summary = out["max_abs_u"], out["wall_time_s"], out["learner"]
    else:
        from harness.runner import RunSettings, run_episode
        from harness.scenario import load_scenario

        with tempfile.TemporaryDirectory() as tmp:
            scenario = load_scenario(_scenario_xml(start, goal, wind, Path(tmp)))
        result = run_episode(
            scenario,
            controller,
            rng=job["seed"],
            episodic=episodic,
            settings=RunSettings(duration=job["duration"]),
        )
        arrival = result.arrival_times[0]
        arrival = np.nan if arrival is None else float(arrival)
        j = np.nan if result.j_per_robot is None else float(result.j_per_robot)
        max_u, wall, summary = result.max_abs_u, result.wall_time_s, result.learner
    return {
        **{k: job[k] for k in ("case", "seed", "wind")},
        "mode": cfg.mode,
        "arrival": arrival,
        "J": j,
        "J_star": job["J_star"],
        "T_star": job["T_star"],
        "ratio": j / job["J_star"] if np.isfinite(j) else np.inf,
        "max_abs_u": float(max_u),
        "wall_time_s": float(wall),
        "cpu_time_s": time.process_time() - cpu_started,
        "converged": bool(summary["converged"]),
        "reason": summary["reason"],
        "iterations": summary["iterations"],
    }


def _boolean(text: str) -> bool:
    if text.lower() in ("1", "true", "yes", "on"):
        return True
    if text.lower() in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false; got {text!r}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--world", choices=("mujoco", "exact"), default="mujoco")
    p.add_argument("--mode", choices=("online", "episodic", "both"), default="both")
    p.add_argument(
        "--cases",
        default="r1,r2,r3,winds",
        help="comma list of r1, r2, r3 (W = (2, 2)), winds (robot 1, random winds) "
        "and probes (other trips and winds, one seed each)",
    )
    p.add_argument("--seeds", type=int, default=10, help="learner seeds per paper robot")
    p.add_argument("--winds", type=int, default=20, help="random winds (one seed each)")
    p.add_argument("--duration", type=float, default=80.0)
    p.add_argument(
        "--variant",
        choices=("learn", "nominal"),
        default="learn",
        help="'nominal': the basis's nominal weights frozen (yardstick, no learning)",
    )
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--json", help="write every run to this file")
    p.add_argument("--verbose", action="store_true", help="print every run")
    for field, value in IRLConfig.__dataclass_fields__.items():
        if field == "mode":
            continue
        default = value.default
        flag = "--" + field.replace("_", "-")
        if isinstance(default, tuple):
            p.add_argument(flag, type=float, nargs=len(default), default=None)
        elif isinstance(default, bool):
            p.add_argument(flag, type=_boolean, default=None, metavar="{true,false}")
        else:
            p.add_argument(flag, type=type(default), default=None)
    args = p.parse_args(argv)
    overrides = {
        f: (tuple(v) if isinstance(v, list) else v)
        for f in IRLConfig.__dataclass_fields__
        if f != "mode" and (v := getattr(args, f)) is not None
    }
    modes = ("online", "episodic") if args.mode == "both" else (args.mode,)
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    plan = []
    for case in cases:
        if case in PAPER_ROBOTS:
            runs = [(PAPER_ROBOTS[case], (2.0, 2.0), s) for s in range(args.seeds)]
        elif case == "winds":
            runs = [(PAPER_ROBOTS["r1"], w, s) for s, w in enumerate(random_winds(args.winds))]
        elif case == "probes":
            runs = [((start, (0.0, 0.0)), w, 0) for start, w in PROBES]
        else:
            p.error(f"unknown case {case!r}; use r1, r2, r3, winds or probes")
        plan += [(case, start, goal, wind, seed) for (start, goal), wind, seed in runs]
    keys = sorted({(start, goal, wind) for _, start, goal, wind, _ in plan})
    started = time.perf_counter()
    with ProcessPoolExecutor(max(args.jobs, 1)) as pool:
        optima = dict(zip(keys, pool.map(_optimum_job, keys)))
    jobs = []
    for case, start, goal, wind, seed in plan:
        j_star, t_star = optima[(start, goal, wind)]
        for mode in modes:
            config = replace(IRLConfig(), mode=mode, **overrides)
            jobs.append(
                {
                    "case": case,
                    "seed": seed,
                    "start": start,
                    "goal": goal,
                    "wind": wind,
                    "J_star": j_star,
                    "T_star": t_star,
                    "world": args.world,
                    "duration": max(args.duration, 2 * t_star),
                    "variant": args.variant,
                    "config": config.__dict__,
                }
            )
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(one_run, jobs))
    else:
        rows = [one_run(j) for j in jobs]
    if args.verbose:
        for r in rows:
            print(
                f"{r['mode']:8s} {r['case']:5s} seed {r['seed']:2d} W=({r['wind'][0]:+.2f},"
                f"{r['wind'][1]:+.2f}) J={r['J']:.2f} J*={r['J_star']:.2f} "
                f"ratio={r['ratio']:.3f} T={r['arrival']:.2f} (T*={r['T_star']:.1f}) "
                f"wall={r['wall_time_s']:.2f}s {r['reason']}"
            )
    print(f"world={args.world} variant={args.variant} overrides={overrides or 'none'}")
    header = (
        f"{'mode':8s} {'case':6s} {'runs':>4s} {'arrived':>7s} {'med J/J*':>8s} "
        f"{'worst':>7s} {'med T':>6s} {'max|u|':>6s} {'conv':>5s} {'med wall':>8s} "
        f"{'max wall':>8s} {'med cpu':>7s}"
    )
    print(header)
    print("-" * len(header))
    for mode in modes:
        for case in cases:
            sel = [r for r in rows if r["mode"] == mode and r["case"] == case]
            ratio = np.array([r["ratio"] for r in sel])
            arrived = int(np.sum(np.isfinite(ratio)))
            walls = np.array([r["wall_time_s"] for r in sel])
            print(
                f"{mode:8s} {case:6s} {len(sel):4d} {arrived:4d}/{len(sel):<2d} "
                f"{np.median(ratio):8.3f} {np.max(ratio):7.3f} "
                f"{np.nanmedian([r['arrival'] for r in sel]):6.1f} "
                f"{max(r['max_abs_u'] for r in sel):6.3f} "
                f"{sum(r['converged'] for r in sel):5d} {np.median(walls):7.2f}s "
                f"{np.max(walls):7.2f}s "
                f"{np.median([r['cpu_time_s'] for r in sel]):6.2f}s"
            )
    print(
        f"(J* closed form per wind; wall = learning + the {args.duration:g} s run as the "
        f"harness measures it, cpu = process time of the same run incl. scenario loading; "
        f"total bench wall {time.perf_counter() - started:.1f} s)"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

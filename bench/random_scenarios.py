"""Every controller and the per-robot optimum on a fixed set of generated scenarios.

Run ``python bench/random_scenarios.py --jobs 2`` (about ten minutes on two free cores, most
of it the optima the first time; they are cached). The layouts are
``harness.scenario.generate.generate_scenario(n_robots=N, seed=S)`` for the fixed list
:data:`LAYOUTS` (24 layouts, N = 2-8, constant winds up to 3 m/s written in each file). Each
controller runs once per layout (``mtepp run FILE --controller C --duration 150 --seed 0``),
the wind hidden from it; the optimum is ``mtepp reference FILE --accounting per-robot`` with
the wind known (:func:`bench.compare.run_reference`, at most :data:`REFERENCE_STARTS` starts
and :data:`REFERENCE_BUDGET` s of solver time per layout), cached in ``optima.json`` in
``--out`` (delete it to re-solve).

The table: per controller, how many layouts had every robot home with 0 violations and
``|u| <= U_M``, the median and worst ``J_per_robot / J*`` (``inf`` if a robot never arrived),
on how many layouts it was at or below ``orca``, for a learner (``irl``, ``irl-nominal``, a
``--config`` one) with a frozen prior in the run (``irl-nominal-frozen``, ``irl-pd-frozen``) on
how many layouts it was *within 1% of the better prior* (``J <= 1.01 min J_prior``), and the
worst layout with the command that reproduces it. ``--per-layout`` adds one line per layout.

``--seeds 0,1,2`` runs every controller with each run seed (the learner's probing signal; the
wind is in the file): a layout counts as home, at or below ``orca`` or within 1% of the prior
only if it is so for every seed, the median and worst are over every run, and the worst names
its seed. The per-layout lines then give the mean ratio over the seeds and, for a learner, its
spread (the largest ratio over the smallest): what seed noise is on that layout.

``--first-seed S --layouts K`` runs ``K`` other layouts from seed ``S`` (the same cycle of N);
``--first-seed 200`` is the *held-out* set: every setting of the learner was chosen on the
fixed set, so a change is judged on both (its optima are solved once and cached next to the
fixed set's).

Controllers (:data:`VARIANTS`): ``irl`` (the shipped learner), ``irl-nominal-frozen`` (the
nominal-weights prior, no learning), ``irl-nominal`` (learning from the nominal prior),
``irl-pd-frozen`` (the PD prior with the pair term, no learning), ``irl-stop-barrier`` (the
learner with ``--stop-barrier``), ``orca``, ``pd``, ``cbf``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from harness.runner import RunSettings, run_episode  # noqa: E402
from harness.scenario import load_scenario  # noqa: E402
from harness.scenario.generate import generate_scenario  # noqa: E402

FIRST_SEED = 100
"""The seed of the first layout of the fixed set."""
LAYOUTS: tuple[tuple[int, int], ...] = tuple((2 + i % 7, FIRST_SEED + i) for i in range(24))
"""``(n_robots, seed)`` of each generated layout: N cycles 2..8."""
HELD_OUT_SEED = 200
"""The first seed of the held-out set (``--first-seed 200``): layouts no setting of the
learner was chosen on, to check that a change measured on :data:`LAYOUTS` carries over."""


def layouts(first_seed: int = FIRST_SEED, count: int = 24) -> tuple[tuple[int, int], ...]:
    """``(n_robots, seed)`` of ``count`` layouts from ``first_seed``: N cycles 2..8 as in
    :data:`LAYOUTS` (which is ``layouts()``)."""
    return tuple((2 + i % 7, first_seed + i) for i in range(count))


DURATION = 150.0
SEED = 0
"""The default run seed (``--seeds``)."""
PRIORS = ("irl-nominal-frozen", "irl-pd-frozen")
"""The frozen priors a learner is compared with ("within 1% of the better prior")."""
LEARNERS = ("irl", "irl-nominal", "irl-stop-barrier")
"""The learning variants that column is given for (and a ``--config`` one)."""
REFERENCE_STARTS = 8
REFERENCE_BUDGET = 60.0
DEFAULT_CONTROLLERS = ("irl", "irl-nominal-frozen", "irl-nominal", "orca", "pd")


def learner_with(**config: object) -> Callable[[], object]:
    """The team learner with ``IRLConfig`` fields ``config`` (``"pair"``: ``PairTerm`` fields,
    ``"time_accounting"``: the team's)."""

    def build() -> object:
        from mtepp.irl.team import PairTerm, TeamConfig, TeamIRLController

        fields = dict(config)
        pair = PairTerm(**fields.pop("pair", {}))
        accounting = fields.pop("time_accounting", "per-robot")
        return TeamIRLController(team=TeamConfig(pair=pair, time_accounting=accounting), **fields)

    return build


def _registered(name: str, **options: object) -> Callable[[], object]:
    def build() -> object:
        from harness.controllers import ControllerOptions, make_controller

        return make_controller(name, ControllerOptions(**options))

    return build


VARIANTS: dict[str, Callable[[], object]] = {
    "irl": _registered("irl"),
    "irl-stop-barrier": _registered("irl", stop_barrier=True),
    "irl-nominal-frozen": learner_with(initial_policy="nominal", learn=False),
    "irl-nominal": learner_with(initial_policy="nominal"),
    "irl-pd-frozen": learner_with(initial_policy="pd", learn=False),
    "orca": _registered("orca"),
    "pd": _registered("pd"),
    "cbf": _registered("cbf"),
}

CLI_VARIANTS = {
    "irl": "irl",
    "irl-stop-barrier": "irl --stop-barrier",
    "orca": "orca",
    "pd": "pd",
    "cbf": "cbf",
}
"""The variants ``mtepp run`` reproduces: ``name -> --controller NAME [flags]``."""


def layout_path(out: Path, n_robots: int, seed: int) -> Path:
    """Write (once) and return the layout's MJCF file in ``out``."""
    path = out / f"generated_n{n_robots}_s{seed}.xml"
    text = generate_scenario(n_robots=n_robots, seed=seed)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
    return path


def _run(task: tuple[str, str, float, dict, int]) -> dict:
    path, name, duration, extra, seed = task
    scenario = load_scenario(path)
    controller = VARIANTS[name]() if not extra else learner_with(**extra)()
    started = time.perf_counter()
    result = run_episode(scenario, controller, settings=RunSettings(duration=duration), rng=seed)
    bound = float(np.max(scenario.problem.input_bound))
    return {
        "path": path,
        "controller": name,
        "seed": seed,
        "all_arrived": all(result.arrived),
        "violations": len(result.safety.violations),
        "within_bound": result.max_abs_u <= bound + 1e-9,
        "j_per_robot": result.j_per_robot,
        "arrival_times": list(result.arrival_times),
        "min_separation": result.safety.min_separation,
        "wall_s": time.perf_counter() - started,
    }


def _optimum(path: str) -> dict:
    from compare import ReferenceSettings, constant_wind, run_reference

    scenario = load_scenario(path)
    wind = constant_wind(scenario, None)
    row = run_reference(
        scenario,
        wind,
        "per-robot",
        ReferenceSettings(starts=REFERENCE_STARTS, time_budget=REFERENCE_BUDGET),
    )
    return {"j_star": row.j_per_robot, "notes": row.notes, "wall_s": row.wall_time_s}


def optima(paths: list[str], cache: Path, jobs: int) -> dict[str, dict]:
    """The per-robot optimum of each layout, from ``cache`` or solved (and cached)."""
    known = json.loads(cache.read_text()) if cache.exists() else {}
    missing = [p for p in paths if Path(p).name not in known]
    if missing:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for path, entry in zip(missing, pool.map(_optimum, missing)):
                known[Path(path).name] = entry
                cache.write_text(json.dumps(known, indent=1, sort_keys=True))
    return {p: known[Path(p).name] for p in paths}


def _ratio(run: dict, j_star: float | None) -> float:
    if not (run["all_arrived"] and run["j_per_robot"] and j_star):
        return math.inf
    return run["j_per_robot"] / j_star


def _learns(name: str) -> bool:
    return name in LEARNERS or name.startswith("irl+")


def table(
    runs: list[dict],
    stars: dict[str, dict],
    controllers: list[str],
    *,
    duration: float,
    per_layout: bool,
) -> str:
    """The markdown table (and the per-layout lines) of ``runs`` (every controller, layout and
    seed; module docstring)."""
    by = {(r["path"], r["controller"], r.get("seed", SEED)): r for r in runs}
    paths = sorted({r["path"] for r in runs}, key=lambda p: (len(p), p))
    seeds = sorted({r.get("seed", SEED) for r in runs})
    priors = [c for c in PRIORS if c in controllers]

    def ratio(p: str, name: str, seed: int) -> float:
        return _ratio(by[(p, name, seed)], stars[p]["j_star"])

    def cost(p: str, name: str, seed: int) -> float:
        run = by[(p, name, seed)]
        return run["j_per_robot"] if run["all_arrived"] and run["j_per_robot"] else math.inf

    def within_prior(p: str, name: str, seed: int) -> bool:
        best = min(cost(p, c, seed) for c in priors)
        return cost(p, name, seed) <= 1.01 * best + 1e-9

    lines = [
        "| controller | every robot home, 0 violations, abs u <= U_M | median J/J* | worst "
        "J/J* | at or below orca | within 1% of the better prior | worst layout | "
        "reproduce the worst |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in controllers:
        ok = below = near = 0
        ratios, where = [], []
        for p in paths:
            cases = [by[(p, name, seed)] for seed in seeds]
            ok += all(
                r["all_arrived"] and r["violations"] == 0 and r["within_bound"] for r in cases
            )
            if all((p, "orca", seed) in by for seed in seeds):
                below += all(
                    ratio(p, name, seed) <= ratio(p, "orca", seed) + 1e-12 for seed in seeds
                )
            if priors and _learns(name):
                near += all(within_prior(p, name, seed) for seed in seeds)
            for seed in seeds:
                ratios.append(ratio(p, name, seed))
                where.append((p, seed))
        worst = int(np.argmax(ratios))
        path, seed = where[worst]
        stem = Path(path).stem
        shown = Path(path)
        shown = shown.relative_to(ROOT) if shown.is_relative_to(ROOT) else shown
        flags = CLI_VARIANTS.get(name)
        again = (
            f"--controllers orca --config '{name[4:]}'"
            if name.startswith("irl+")
            else f"--controllers {name}"
        )
        command = (
            f"`mtepp run {shown} --controller {flags} --duration {duration:g} --seed {seed}`"
            if flags is not None
            else f"`python bench/random_scenarios.py --only {stem} {again}"
            + (f" --seeds {seed}`" if seed != SEED else "`")
        )
        prior_cell = f"{near}/{len(paths)}" if priors and _learns(name) else "-"
        lines.append(
            f"| {name} | {ok}/{len(paths)} | {np.median(ratios):.3f} | {ratios[worst]:.3f} | "
            f"{below}/{len(paths)} | {prior_cell} | {stem}"
            + (f" (seed {seed})" if len(seeds) > 1 else "")
            + f" | {command} |"
        )
    if per_layout:
        lines += [
            "",
            "| layout | J* | " + " | ".join(controllers) + " |",
            "|---|---|" + "---|" * len(controllers),
        ]
        for p in paths:
            cells = []
            for name in controllers:
                values = [ratio(p, name, seed) for seed in seeds]
                cell = f"{np.mean(values):.3f}"
                if len(seeds) > 1 and _learns(name):
                    low = min(values)
                    cell += f" (spread {max(values) / low - 1:.1%})" if low > 0 else ""
                violations = sum(by[(p, name, seed)]["violations"] for seed in seeds)
                if violations:
                    cell += f" ({violations} viol)"
                cells.append(cell)
            j_star = stars[p]["j_star"]
            lines.append(
                f"| {Path(p).stem} | {j_star:.1f} | " + " | ".join(cells) + " |"
                if j_star
                else f"| {Path(p).stem} | - | " + " | ".join(cells) + " |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out",
        default=str(ROOT / "bench" / "out" / "random_scenarios"),
        help="folder for the layouts, optima.json and runs.json",
    )
    parser.add_argument(
        "--controllers",
        default=",".join(DEFAULT_CONTROLLERS),
        help=f"comma-separated, of {', '.join(VARIANTS)}",
    )
    parser.add_argument(
        "--config",
        default=None,
        help="JSON of IRLConfig fields (and 'pair': PairTerm fields): adds a "
        "controller 'irl+CONFIG' (Infinity for an unbounded number, e.g. "
        '\'{"pair": {"margin": 24, "horizon": Infinity}}\', the movers\' barrier of before '
        "the horizon)",
    )
    parser.add_argument(
        "--optima",
        default=str(ROOT / "bench" / "random_scenarios_optima.json"),
        help="cache of the optima (JSON, by layout file name)",
    )
    parser.add_argument("--duration", type=float, default=DURATION)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--only", default=None, help="comma-separated layout stems")
    parser.add_argument("--per-layout", action="store_true")
    parser.add_argument(
        "--first-seed",
        type=int,
        default=FIRST_SEED,
        help=f"seed of the first layout ({FIRST_SEED}: the fixed set; {HELD_OUT_SEED}: the "
        "held-out set)",
    )
    parser.add_argument("--layouts", type=int, default=24, help="how many layouts")
    parser.add_argument(
        "--seeds",
        default=str(SEED),
        help=f"comma-separated run seeds, each controller runs with each (default {SEED})",
    )
    args = parser.parse_args(argv)
    if args.first_seed < 0 or args.layouts < 1:
        parser.error(
            f"--first-seed must be >= 0 and --layouts >= 1; got {args.first_seed} and "
            f"{args.layouts}"
        )
    try:
        seeds = sorted({int(x) for x in args.seeds.split(",") if x.strip()})
        if not seeds or min(seeds) < 0:
            raise ValueError
    except ValueError:
        parser.error(
            f"--seeds must be comma-separated integers >= 0, e.g. 0,1,2; got {args.seeds!r}"
        )
    extra = {}
    if args.config:
        try:
            extra = json.loads(args.config)
            if not isinstance(extra, dict):
                raise ValueError(f"expected a JSON object of settings, got {extra!r}")
            learner_with(**extra)()  # bad settings fail here, once, with their own message
        except (ValueError, TypeError) as error:  # json, IRLConfigError, PairTermError, fields
            print(
                f"random_scenarios: --config {args.config!r}: {error} (IRLConfig fields, with "
                '"pair": {PairTerm fields}, e.g. \'{"pair": {"static_margin": 6}}\')',
                file=sys.stderr,
            )
            return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    controllers = [c for c in args.controllers.split(",") if c]
    unknown = [c for c in controllers if c not in VARIANTS]
    if unknown:
        print(
            f"random_scenarios: unknown controllers {unknown} (known: {', '.join(VARIANTS)})",
            file=sys.stderr,
        )
        return 2
    paths = [str(layout_path(out, n, s)) for n, s in layouts(args.first_seed, args.layouts)]
    if args.only:
        keep = set(args.only.split(","))
        paths = [p for p in paths if Path(p).stem in keep]
    stars = optima(paths, Path(args.optima), args.jobs)
    tasks = [(p, c, args.duration, {}, k) for p in paths for c in controllers for k in seeds]
    if args.config:
        name = "irl+" + args.config
        VARIANTS[name] = learner_with(**extra)
        controllers.append(name)
        tasks += [(p, name, args.duration, extra, k) for p in paths for k in seeds]
    if "orca" not in controllers:  # the "at or below orca" column needs it
        tasks += [(p, "orca", args.duration, {}, k) for p in paths for k in seeds]
    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        runs = list(pool.map(_run, tasks))
    (out / "runs.json").write_text(json.dumps(runs, indent=1))
    print(table(runs, stars, controllers, duration=args.duration, per_layout=args.per_layout))
    print(
        f"\n{len(paths)} layouts, {len(seeds)} seed(s), {len(tasks)} runs, "
        f"{time.perf_counter() - started:.0f} s "
        f"of runs (optima cached in {args.optima})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

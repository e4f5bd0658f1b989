"""The paper's scenario, beaten or not: prints one table.

``models/paper_three_robots.xml`` (section V: three robots, ``r_s = 30`` m, ``|u| <= 1``) under the
constant wind (2, 2) m/s in the ``current`` coupling, hidden from every controller. Rows:

==================== ==========================================================================
IRL online           :class:`mtepp.irl.team.TeamIRLController`, one run, no resets, learning while
                     moving (the paper's claim); per-robot time cost
IRL episodic         the same learner after ``--episodes`` learning episodes in a resettable
                     copy of the world (wind still hidden), then one frozen run
IRL + safety filter  IRL online with the explicit, reported ``SafetyFilter`` (``--safety-filter``)
IRL, no pair term    the per-robot learner alone (robots ignore each other): the ablation floor
PD+APF               the baseline of :mod:`mtepp.pd`
ORCA / CBF           the peers of :mod:`harness.controllers`, when their packages are installed
paper (printed)      J = 190.5, V = 196.4, T = 40 s, 315 s on a laptop (section V)
optimum              the offline optimum with the wind known, solved by
                     :func:`mtepp.optimum.reference.solve_reference` (CasADi; ``--no-reference`` or
                     a missing CasADi shows DESIGN.md's numbers instead)
==================== ==========================================================================

Columns: arrived, T_i (s), J_team = rho max T_i + int U'PU (and / J*_team = 70.47), J_per_robot =
sum_i int_0^T_i (rho + U_i'PU_i) (and / J*read_per_robot = 153.30), V (eq. 4 in the paper's form),
|J_team - V| / J_team (V is eq. 4 as printed, whose single tanh over the stacked
errors approximates the team accounting; the paper's row compares its printed J and V), min
separation (m), violations, max |u|, wall and CPU seconds
(learning plus the 80 s run; the CPU column is the honest one on a loaded machine).

A second table runs the *same* learner, untouched, on the other team scenarios of ``models/``
(four robots crossing at one point, a 2.8 m/s crosswind, two robots head-on, eight robots
swapping).

Examples
--------
python bench/paper_scenario.py                          # the table (MuJoCo harness)
python bench/paper_scenario.py --world exact            # the closed-form numpy world (fast)
python bench/paper_scenario.py --rows irl-online --pair '{"price": 0}'    # an ablation row
python bench/paper_scenario.py --no-reference           # DESIGN.md's optimum, no CasADi
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.runner import RunSettings, run_episode  # noqa: E402
from harness.scenario import load_scenario  # noqa: E402
from mtepp.cost import RunningCost, arrival_cost  # noqa: E402
from mtepp.exact_world import ExactSimulator  # noqa: E402
from mtepp.irl.team import PairTerm, SafetyFilter, TeamConfig, TeamIRLController  # noqa: E402
from mtepp.pd import PDController  # noqa: E402

PAPER = ROOT / "models" / "paper_three_robots.xml"
WIND = "constant:2,2"
J_STAR = {"per-robot": 153.30, "team": 70.47}  # DESIGN.md, offline optimum, wind known
OTHERS = ("four_robot_crossing", "crosswind_three_robots", "two_robot_head_on", "eight_robot_swap")
ROWS = ("irl-online", "irl-episodic", "irl-filter", "irl-no-pair", "pd", "orca", "cbf")


@dataclass
class Row:
    """One line of the table."""

    label: str
    arrived: str = "-"
    times: str = "-"
    j_team: float | None = None
    j_per_robot: float | None = None
    v: float | None = None
    min_sep: float | None = None
    violations: int | None = None
    max_u: float | None = None
    wall: float | None = None
    cpu: float | None = None
    note: str = ""


def _fmt(x: float | None, spec: str = ".2f") -> str:
    return "-" if x is None or not np.isfinite(x) else format(x, spec)


def _controllers(args: argparse.Namespace) -> dict[str, Callable[[], object]]:
    pair = PairTerm(**json.loads(args.pair))
    team = TeamConfig(
        pair=pair,
        time_accounting=args.time_accounting,
        per_robot_acceptance=not args.joint_acceptance,
    )
    out: dict[str, Callable[[], object]] = {
        "irl-online": lambda: TeamIRLController(team=team),
        "irl-episodic": lambda: TeamIRLController(
            team=team, mode="episodic", episodes=args.episodes
        ),
        "irl-filter": lambda: TeamIRLController(team=replace(team, safety_filter=SafetyFilter())),
        "irl-no-pair": lambda: TeamIRLController(team=replace(team, pair=replace(pair, price=0))),
        "pd": lambda: PDController(),
    }
    try:  # the peers are optional (pip install 'mtepp[peers]')
        from harness.controllers.orca import ORCAController

        out["orca"] = ORCAController
    except Exception:
        pass
    try:
        from harness.controllers.cbf import CBFController

        out["cbf"] = CBFController
    except Exception:
        pass
    return out


LABELS = {
    "irl-online": "IRL online",
    "irl-episodic": "IRL episodic",
    "irl-filter": "IRL online + safety filter",
    "irl-no-pair": "IRL, no pair term",
    "pd": "PD+APF baseline",
    "orca": "ORCA (peer)",
    "cbf": "CBF-QP (peer)",
}


def _harness_row(
    label: str, controller, path: Path, wind: str | None, seed: int, episodic: bool
) -> Row:
    scenario = load_scenario(path)
    cpu = time.process_time()
    result = run_episode(
        scenario,
        controller,
        disturbance=wind,
        settings=RunSettings(80.0),
        rng=seed,
        episodic=episodic,
    )
    cpu = time.process_time() - cpu
    d = result.to_dict()
    return _row(
        label,
        d["arrival_times"],
        d["J_team"],
        d["J_per_robot"],
        d["V"],
        d["min_separation"],
        d["violations"],
        d["max_abs_u"],
        d["wall_time_s"],
        cpu,
        d["learner"],
    )


def _exact_row(
    label: str, controller, path: Path, wind: str | None, seed: int, episodic: bool
) -> Row:
    """The same measurements in :class:`mtepp.exact_world.ExactSimulator` (constant winds only)."""
    scenario = load_scenario(path)
    problem = scenario.problem
    spec = wind or scenario.wind or "constant:0,0"
    w = np.array([float(x) for x in spec.split(":", 1)[1].split(",")])
    started, cpu = time.perf_counter(), time.process_time()
    controller.reset(
        problem,
        rng=np.random.default_rng(seed),
        simulator=ExactSimulator(problem, w) if episodic else None,
    )
    roll = ExactSimulator(problem, w).rollout(
        controller.act,
        duration=80.0,
        control_period=controller.control_period,
        running_cost=controller.running_cost,
    )
    wall, cpu = time.perf_counter() - started, time.process_time() - cpu
    ground = np.diff(roll.positions, axis=0) / np.diff(roll.times)[:, None, None]
    ok = (np.linalg.norm(roll.positions[1:] - problem.goals, axis=2) <= 1.0) & (
        np.linalg.norm(ground, axis=2) < 0.1
    )
    arrival = []
    for i in range(problem.n_robots):
        bad = np.flatnonzero(~ok[:, i])
        arrival.append(
            None if not ok[-1, i] else float(roll.times[0 if bad.size == 0 else bad[-1] + 1])
        )
    arr = np.array([np.nan if t is None else t for t in arrival])
    j_team, j_pr = arrival_cost(
        roll.times, roll.inputs, arr, rho=problem.rho, energy_weight=problem.energy_weight
    )
    pairs = problem.pairs
    sep = np.linalg.norm(roll.positions[:, pairs[:, 0]] - roll.positions[:, pairs[:, 1]], axis=2)
    sep = sep - problem.robot_radius[pairs[:, 0]] - problem.robot_radius[pairs[:, 1]]
    paper = RunningCost.from_problem(problem)
    r = paper(roll.positions[:-1], roll.inputs)
    v = float(np.sum(r) * controller.control_period)
    viol = int(
        np.sum(
            np.diff(np.concatenate([[0], (sep.min(axis=1) < problem.safety_distance).astype(int)]))
            == 1
        )
    )
    return _row(
        label,
        arrival,
        j_team,
        j_pr,
        v,
        float(sep.min()),
        viol,
        float(np.abs(roll.inputs).max()),
        wall,
        cpu,
        controller.summary().to_dict(),
    )


def _row(label, arrival, j_team, j_pr, v, min_sep, violations, max_u, wall, cpu, learner) -> Row:
    n_ok = sum(t is not None for t in arrival)
    times = "/".join("-" if t is None else f"{t:.1f}" for t in arrival)
    note = ""
    if isinstance(learner, dict) and learner.get("mode") in ("online", "episodic"):
        note = (
            f"{learner['mode']}, time cost {learner.get('time_cost')}, "
            f"{'converged' if learner.get('converged') else 'not converged'}"
        )
        flt = learner.get("safety_filter")
        if flt:
            note += f", filter changed {flt['periods_changed']} periods"
    return Row(
        label,
        f"{n_ok}/{len(arrival)}",
        times,
        j_team,
        j_pr,
        v,
        min_sep,
        violations,
        max_u,
        wall,
        cpu,
        note,
    )


def _print(rows: list[Row], title: str, markdown: bool, *, ratios: bool = True) -> None:
    head = [
        "controller",
        "arrived",
        "T_i (s)",
        "J_team",
        "/70.47",
        "J_per_robot",
        "/153.30",
        "V",
        "gap (J_team-V)/J_team",
        "min sep",
        "viol",
        "max abs u",
        "wall s",
        "cpu s",
        "notes",
    ]
    body = []
    for r in rows:
        # V (eq. 4 as printed: one team tanh) approximates the team accounting of eq. 3; the
        # paper's printed row compares its J and V as printed
        j_ref = r.j_team if r.j_team else r.j_per_robot
        gap = abs(j_ref - r.v) / j_ref if j_ref and r.v is not None else None
        body.append(
            [
                r.label,
                r.arrived,
                r.times,
                _fmt(r.j_team),
                _fmt(r.j_team / J_STAR["team"] if r.j_team and ratios else None, ".3f"),
                _fmt(r.j_per_robot),
                _fmt(
                    r.j_per_robot / J_STAR["per-robot"] if r.j_per_robot and ratios else None, ".3f"
                ),
                _fmt(r.v),
                _fmt(gap, ".3f"),
                _fmt(r.min_sep),
                _fmt(r.violations, "d"),
                _fmt(r.max_u, ".3f"),
                _fmt(r.wall, ".1f"),
                _fmt(r.cpu, ".1f"),
                r.note,
            ]
        )
    print(f"\n{title}")
    if markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        for b in body:
            print("| " + " | ".join(b) + " |")
        return
    widths = [max(len(h), *(len(b[k]) for b in body)) for k, h in enumerate(head)]
    print("  ".join(h.ljust(w) for h, w in zip(head, widths)))
    for b in body:
        print("  ".join(c.ljust(w) for c, w in zip(b, widths)))


def _reference_rows(solve: bool) -> list[Row]:
    if solve:
        try:
            from mtepp.optimum.shooting import _import_casadi

            _import_casadi()
        except Exception as error:
            print(
                f"(offline optimum not solved: {error}; DESIGN.md numbers shown)", file=sys.stderr
            )
            solve = False
    if not solve:
        return [
            Row(
                "optimum, per-robot (DESIGN.md)",
                "3/3",
                "39.7/41.8/29.7",
                None,
                153.30,
                note="offline, wind known (DESIGN.md)",
            ),
            Row(
                "optimum, team (DESIGN.md)",
                "3/3",
                "50.7 (team T)",
                70.47,
                None,
                note="offline, wind known",
            ),
        ]
    from mtepp.optimum.reference import solve_reference

    problem = load_scenario(PAPER).problem
    rows = []
    for accounting in ("per-robot", "team"):
        started = time.perf_counter()
        res = solve_reference(problem, wind=(2.0, 2.0), accounting=accounting)
        wall = time.perf_counter() - started
        if res.arrival_times is not None:
            times = "/".join(f"{t:.1f}" for t in np.ravel(res.arrival_times))
        else:
            times = f"{res.T:.1f} (team T)"
        rows.append(
            Row(
                f"optimum, {accounting} (solved)",
                "3/3",
                times,
                res.J if accounting == "team" else None,
                res.J if accounting == "per-robot" else None,
                min_sep=res.min_separation,
                max_u=res.max_abs_u,
                wall=wall,
                note=f"offline, wind known, {res.starts} starts, "
                f"{'converged' if res.converged else res.message}",
            )
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--world", choices=("harness", "exact"), default="harness")
    parser.add_argument(
        "--rows", default=",".join(ROWS), help=f"comma-separated subset of {','.join(ROWS)}"
    )
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--pair", default="{}", help="JSON overrides of mtepp.irl.team.PairTerm")
    parser.add_argument("--time-accounting", choices=("per-robot", "team"), default="per-robot")
    parser.add_argument(
        "--joint-acceptance",
        action="store_true",
        help="accept online refits only when every robot's fit passes",
    )
    parser.add_argument("--scenario", default=str(PAPER), help="scenario file (default: paper)")
    parser.add_argument(
        "--wind",
        default=None,
        help=f"disturbance spec (default: {WIND} on the paper, else the file's)",
    )
    parser.add_argument(
        "--no-reference",
        action="store_true",
        help="take the optimum from DESIGN.md instead of solving it (~20 s)",
    )
    parser.add_argument("--no-others", action="store_true", help="skip the other scenarios")
    parser.add_argument(
        "--winds",
        type=int,
        default=0,
        help="also run IRL online under this many random constant winds up to "
        "3 m/s (any direction) on the paper layout",
    )
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    runner = _harness_row if args.world == "harness" else _exact_row
    builders = _controllers(args)
    rows = []
    scenario = Path(args.scenario)
    paper = scenario.resolve() == PAPER.resolve()
    wind = args.wind or (WIND if paper else None)
    for key in args.rows.split(","):
        if key not in builders:
            print(f"(row {key!r} skipped: controller not available)", file=sys.stderr)
            continue
        rows.append(
            runner(LABELS[key], builders[key](), scenario, wind, args.seed, key == "irl-episodic")
        )
    if not paper:
        _print(
            rows,
            f"{scenario.name}, wind {wind or 'from the file'} (hidden), world "
            f"{args.world}, pair term {args.pair}",
            args.markdown,
            ratios=False,
        )
        return 0
    rows.append(
        Row(
            "paper (printed, sec. V)",
            "3/3",
            "40/40/-",
            None,
            190.5,
            196.4,
            wall=315.0,
            note="J accounting not stated; 315 s on a laptop",
        )
    )
    rows += _reference_rows(not args.no_reference)
    _print(
        rows,
        f"paper_three_robots.xml, wind {WIND} (current, hidden), world {args.world}, "
        f"r_s = 30 m, pair term {args.pair}, time cost {args.time_accounting}",
        args.markdown,
    )
    if not args.no_others and "irl-online" in builders:
        others = []
        for name in OTHERS:
            path = ROOT / "models" / f"{name}.xml"
            if path.exists():
                row = runner(
                    f"IRL online: {name}", builders["irl-online"](), path, None, args.seed, False
                )
                others.append(row)
        if others:
            _print(
                others,
                "the same learner, untouched, on the other team scenarios "
                "(each file's own wind, hidden; the J* ratios are the paper's, so left out)",
                args.markdown,
                ratios=False,
            )
    if args.winds:
        draw = np.random.default_rng(args.seed + 123)
        rows = []
        for k in range(args.winds):
            speed, angle = draw.uniform(0, 3), draw.uniform(0, 2 * np.pi)
            spec = f"constant:{speed * np.cos(angle):.3f},{speed * np.sin(angle):.3f}"
            rows.append(
                runner(
                    f"IRL online, wind {spec[9:]}", builders["irl-online"](), PAPER, spec, k, False
                )
            )
        clean = sum(r.arrived == "3/3" and r.violations == 0 for r in rows)
        _print(
            rows,
            f"random constant winds up to 3 m/s on the paper layout (hidden): {clean}/"
            f"{len(rows)} with all arrived and no violation; the J* ratios are W=(2,2)'s",
            args.markdown,
            ratios=False,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
